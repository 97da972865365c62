"""Euler tours of the state digraph and their chunking across the boards' limits."""

from __future__ import annotations

import pytest

from agents.actuator import protocol as P
from agents.actuator.sequence import chunk_sequence, legacy_fits, v1_fits
from agents.gaits.euler import euler_circuit, is_euler_circuit, tour_edges, tours


def test_tours_are_seeded_euler_circuits():
    ts = tours(5, seed=3)
    assert len(ts) == 5 and all(is_euler_circuit(t) for t in ts)
    assert all(len(t) == 241 and t[0] == t[-1] for t in ts)
    assert len({tuple(t) for t in ts}) == 5  # one circuit per repeat, all different
    assert tours(5, seed=3) == ts  # reproducible
    assert tours(5, seed=4) != ts
    assert len({t[0] for t in tours(20, seed=0)}) > 3  # the start is drawn too
    assert is_euler_circuit(euler_circuit(7, n_states=4), n_states=4)
    broken = list(ts[0])
    broken[5], broken[6] = broken[6], broken[5]
    assert not is_euler_circuit(broken)
    with pytest.raises(ValueError, match="at least 1"):
        tours(0)


@pytest.mark.parametrize("fits", [legacy_fits, v1_fits], ids=["legacy", "v1"])
def test_chunking_keeps_every_edge_once_within_the_limits(fits):
    for tour in tours(5, seed=11):
        chunks = chunk_sequence(tour, fits)
        assert [s for c in chunks for s in c] == tour  # nothing repeated, nothing dropped
        assert len(chunks) > 1
        for c in chunks:
            if fits is legacy_fits:
                assert len(P.legacy_define("J", c)) <= P.LEGACY_RX_BUFFER
            else:
                assert len(c) <= P.V1_MAX_STATES
                P.encode_v1_command(P.V1Command(P.V1_MAX_ID, "def", (7, *c)))
        # What the board executes: each chunk's own transitions, and between chunks the
        # transition from one chunk's last state into the next chunk's first.
        executed = []
        for k, c in enumerate(chunks):
            if k:
                executed.append((chunks[k - 1][-1], c[0]))
            executed += tour_edges(c)
        assert executed == tour_edges(tour)
        assert len(set(executed)) == 240
    with pytest.raises(ValueError, match="empty"):
        chunk_sequence([], fits)
