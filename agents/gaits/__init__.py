"""Gait discovery's offline half, as plain functions (paper, Sec. "Gait Synthesis"): Euler
tours of the state digraph, segmentation and alignment of recorded tours, learning the edge
weights, and the gait BILP that turns them into a gait library."""
