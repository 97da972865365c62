"""The ``terresoro eval`` command: run the sweep (or read saved rows), print the table, the
verdict and the figure."""

from __future__ import annotations

import json
import sys
import time

from agents.evaluation.compare import compare
from agents.evaluation.evaluate import check_library, eval_library, sim_model
from agents.evaluation.json_rows import json_safe, load_rows
from agents.evaluation.surface_report import surface_markdown, surface_table, surface_targets
from agents.evaluation.sweep import run_cell, variants_from_args
from agents.evaluation.table import format_markdown, format_table
from common.config import Config
from common.world import load_world

__all__ = ["eval_main"]


def eval_main(args, cfg: Config) -> int:
    """The command: evaluate each world for every variant; print the table (and plot)."""
    if args.from_json:
        rows = load_rows(args.from_json)
        print(f"terresoro eval: {len(rows)} rows from {', '.join(args.from_json)}")
        print(format_markdown(rows) if args.markdown else format_table(rows))
        for line in compare(rows):
            print(line)
        if any(r.get("arm") for r in rows):
            print(surface_markdown(rows) if args.markdown else surface_table(rows))
            for line in surface_targets(rows):
                print(line)
        if args.plot:
            _plot(rows, args.plot)
            print(f"figure: {args.plot}")
        return 0
    worlds = args.world or ["world1"]
    for w in worlds:  # a bad name fails here, before any run
        load_world(w)
    # A model or library of another robot fails here, before any run.
    model = sim_model(cfg)
    library = eval_library(cfg)
    check_library(library, cfg.robot.description())
    runs = args.runs if args.runs is not None else cfg.sim.eval_runs
    if runs < 1:
        raise ValueError(f"--runs must be >= 1, got {runs}")
    jobs = max(1, int(args.jobs or 1))
    variants = variants_from_args(args, cfg)
    tasks = [(w, v, cfg, runs, args.seed, args.vision) for w in worlds for v in variants]
    tty = not args.json and sys.stderr.isatty()
    t0 = time.perf_counter()
    rows: list[dict] = []

    def note(row):
        rows.append(row)
        if args.json:
            print(json.dumps(json_safe(row), allow_nan=False), flush=True)
        if tty or args.progress:
            left = (time.perf_counter() - t0) / len(rows) * (len(tasks) - len(rows))
            sys.stderr.write(
                f"{len(rows)}/{len(tasks)} {row['world']} {row['variant']} noise "
                f"{row['noise']:g}: success {row['success']:.0%}, collided "
                f"{row['runs_with_collision']}/{row['runs']} (about {left / 60:.0f} min left)\n"
            )
            sys.stderr.flush()

    if jobs == 1:
        for t in tasks:
            note(run_cell(t))
    else:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            for row in pool.imap(run_cell, tasks):
                note(row)
    if not args.json:
        vis = "vision (rendered frames, localized)" if args.vision else "noisy truth"
        print(
            f"terresoro eval: {runs} seeded runs per row (seeds {args.seed}..."
            f"{args.seed + runs - 1}), poses from {vis}, robot {cfg.robot.description().name}, "
            f"robot model {model.name}, gaits {library.name}"
            + (f" (surface {library.surface})" if library.surface else "")
        )
        print(format_table(rows))
        for line in compare(rows):
            print(line)
        if any(r.get("arm") for r in rows):
            print()
            print(surface_table(rows))
            for line in surface_targets(rows):
                print(line)
    if args.plot:
        _plot(rows, args.plot)
        if not args.json:
            print(f"figure: {args.plot}")
    return 0


def _plot(rows: list[dict], path: str) -> None:
    """The surface arms' figure for ``--surfaces`` rows, else the sweep's against noise."""
    if any(r.get("arm") for r in rows):
        from agents.evaluation.surface_plot import plot_surface_eval

        plot_surface_eval(rows, path)
        return
    from agents.evaluation.plot import plot_sweep

    plot_sweep(rows, path)
