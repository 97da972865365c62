"""The surface arms evaluated on the simulator: the table and the figure of docs/surfaces.md
("Evaluation"; issue 22, "Measured", second bullet).

    python docs/make_surface_eval.py [--runs 50] [--jobs 2] [--worlds W,W] [--noise 1,2]
                                     [--seed 0] [--out docs/surface-eval]
                                     [--runs-out FILE.jsonl] [--from-json FILE.json]
                                     [--merge]

Every shipped world with surfaces (three-limb ``patch3_carpet``, ``patch3_mat``,
``patch3_whiteboard``, ``strip3``, ``wrongmap3`` with its ``gaits/terresoro3.toml``;
four-limb ``patch4_slippery``, ``patch4_lopsided``, ``strip4``, ``wrongmap4``,
``wrongmap4_subtle`` with ``gaits/terresoro4_surfaces.toml``), gait noise 1 and 2 (``[sim] noise_scale``), the three
arms of :mod:`agents.evaluation.surface_arms` (``aware``, ``one``, ``truth``), ``--runs``
seeded closed loops a cell (the same seeds in every cell; the defaults of
``terresoro eval`` otherwise: paper planner, threshold re-planning). Runs go to ``--jobs``
worker processes in chunks of ten; a progress line per chunk on stderr.

Writes ``OUT.md`` (the Markdown table and the targets' verdict), ``OUT.json`` (the rows,
as ``terresoro eval --json`` has them, with the surface figures) and ``OUT.png`` (success
and median cycles per world and arm); ``--runs-out``: one JSON line per run as it ends
(what the rows are made of: a look at the failures). ``--from-json OUT.json``: no runs,
only the table and the figure again. ``--merge``: the cells run (``--worlds``, ``--noise``)
replace theirs in the existing ``OUT.json`` and every other row is kept, then the table and
the figure are made from all of them (re-run a subset of worlds). Under each wrong-map world
of ``docs/surface-eval-bound.py`` the table states the bound: the fewest cycles any gait
needs on average to switch there. The same cell from the command line:
``terresoro eval --world wrongmap4 --gaits terresoro4_surfaces --surfaces all --noise 2``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.evaluation.evaluate import evaluate  # noqa: E402
from agents.evaluation.json_rows import json_safe  # noqa: E402
from agents.evaluation.surface_arms import ARMS  # noqa: E402
from agents.evaluation.surface_summary import SWITCH_TARGET  # noqa: E402
from agents.evaluation.sweep import Variant, cell_row  # noqa: E402
from common.config import Config  # noqa: E402

# world -> (robot kind, gait file): the libraries per surface each robot plans with
WORLDS = {
    "patch3_carpet": ("terresoro3", "published"),
    "patch3_mat": ("terresoro3", "published"),
    "patch3_whiteboard": ("terresoro3", "published"),
    "strip3": ("terresoro3", "published"),
    "wrongmap3": ("terresoro3", "published"),
    "patch4_slippery": ("terresoro4", "terresoro4_surfaces"),
    "patch4_lopsided": ("terresoro4", "terresoro4_surfaces"),
    "strip4": ("terresoro4", "terresoro4_surfaces"),
    "wrongmap4": ("terresoro4", "terresoro4_surfaces"),
    "wrongmap4_subtle": ("terresoro4", "terresoro4_surfaces"),
}
CHUNK = 10  # runs per job: finer progress, both cores busy to the end
OUT = ROOT / "docs/surface-eval"


def world_config(world: str) -> Config:
    """The default configuration (no config file: the figures are the defaults') with the
    world's robot and gait file."""
    if world not in WORLDS:
        raise SystemExit(f"--worlds: {world!r} is not one of {', '.join(WORLDS)}")
    cfg = Config()
    cfg.robot.kind, cfg.planner.gaits = WORLDS[world]
    return cfg


def cells(worlds, noises, arms):
    """(world, variant, config) of every cell, in table order."""
    return [
        (w, Variant("paper", "threshold", n, arm=a), world_config(w))
        for w in worlds
        for n in noises
        for a in arms
    ]


def run_chunk(job):
    """``n`` runs of one cell from seed ``seed`` (module level: runs in a worker)."""
    key, world, variant, cfg, n, seed = job
    res = evaluate(world, variant.config(cfg), n, seed=seed, arm=variant.arm)
    return key, res


def _run_record(key, r) -> dict:
    world, noise, arm = key
    fields = (
        "seed", "success", "collisions", "cycles", "replans", "surface_switches",
        "wrong_switches", "wrong_map_entry", "switch_delay", "reason", "final_distance",
    )  # fmt: skip
    return {"world": world, "noise": noise, "arm": arm} | {f: getattr(r, f) for f in fields}


@contextlib.contextmanager
def _pool(jobs: int):
    """``imap`` over ``jobs`` worker processes (in this process for one)."""
    if jobs <= 1:
        yield map
        return
    with multiprocessing.get_context("fork").Pool(jobs) as pool:
        yield pool.imap


def run_all(args) -> list[dict]:
    """Every cell's runs, in chunks on ``--jobs`` workers; the rows in table order."""
    todo = cells(args.worlds, args.noise, ARMS)
    jobs = []
    for world, variant, cfg in todo:
        key = (world, variant.noise, variant.arm)
        for s in range(args.seed, args.seed + args.runs, CHUNK):
            n = min(CHUNK, args.seed + args.runs - s)
            jobs.append((key, world, variant, cfg, n, s))
    results: dict[tuple, list] = {}
    if args.runs_out:
        Path(args.runs_out).parent.mkdir(parents=True, exist_ok=True)
    runs_out = open(args.runs_out, "w", encoding="utf-8") if args.runs_out else None
    t0 = time.perf_counter()
    done = 0
    with _pool(args.jobs) as imap:
        for key, res in imap(run_chunk, jobs):
            results.setdefault(key, []).extend(res)
            done += 1
            if runs_out is not None:
                for r in res:
                    runs_out.write(json.dumps(json_safe(_run_record(key, r))) + "\n")
                runs_out.flush()
            left = (time.perf_counter() - t0) / done * (len(jobs) - done)
            ok = sum(r.success for r in res)
            sys.stderr.write(
                f"{done}/{len(jobs)} {key[0]} noise {key[1]:g} {key[2]}: {ok}/{len(res)} "
                f"reached, {sum(r.cycles for r in res) / len(res):.0f} cycles a run "
                f"(about {left / 60:.0f} min left)\n"
            )
            sys.stderr.flush()
    if runs_out is not None:
        runs_out.close()
    rows = []
    for world, variant, cfg in todo:
        res = sorted(results[(world, variant.noise, variant.arm)], key=lambda r: r.seed)
        rows.append(cell_row(res, variant, cfg))
    return rows


def _row_key(r: dict) -> tuple:
    return (r.get("world"), float(r.get("noise", 0.0)), r.get("arm"))


def merged(old: list[dict], new: list[dict]) -> list[dict]:
    """``old`` with the cells of ``new`` in place of theirs (matched by world, noise and
    arm), new cells added; in table order (the worlds of :data:`WORLDS`, then noise, then
    arm; a world not in it last, as it came)."""
    fresh = {_row_key(r): r for r in new}
    out = [fresh.pop(_row_key(r), r) for r in old] + list(fresh.values())
    order = {w: k for k, w in enumerate(WORLDS)}
    arms = {a: k for k, a in enumerate(ARMS)}

    def rank(ir):
        i, r = ir
        w, n, a = _row_key(r)
        return (order.get(w, len(order)), i if w not in order else 0, n, arms.get(a, len(arms)))

    return [r for _, r in sorted(enumerate(out), key=rank)]


def read_rows(path: Path, flag: str) -> list[dict]:
    """The rows of an OUT.json; SystemExit naming ``flag`` and the file when unreadable."""
    try:
        rows = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise SystemExit(f"{flag} {path}: {e}") from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and "world" in r for r in rows):
        raise SystemExit(f"{flag} {path}: not a list of rows (an OUT.json of this script)")
    return rows


def bound_lines(rows: list[dict]) -> list[str]:
    """Per wrong-map world of ``docs/surface-eval-bound.py`` in ``rows`` and noise: the
    fewest cycles any gait needs on average to switch (the map at full weight)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bound", ROOT / "docs/surface-eval-bound.py")
    bound = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bound)
    from agents.planner.surface_filter import FilterOptions

    o, out = FilterOptions(), []
    seen = dict.fromkeys((r["world"], float(r["noise"])) for r in rows)
    for world, noise in seen:
        if world not in bound.PAIRS:
            continue
        got = list(bound.rows(world, noise, o, 0.001))
        if not got:
            continue
        name, k, n_map, _, _ = min(got, key=lambda t: t[2])
        _, before, real = bound.PAIRS[world]
        verdict = "no detector switches" if n_map > SWITCH_TARGET else "a detector can switch"
        out.append(
            f"{world} noise {noise:g}: the bound ({before} -> {real}, "
            f"docs/surface-eval-bound.py): {verdict} within {SWITCH_TARGET} cycles on average; "
            f"the best gait, {name}, brings {k:.2f} nats a cycle, {n_map:.1f} cycles"
        )
    return out


def write_outputs(rows: list[dict], out: Path) -> None:
    """OUT.json (first: the runs' figures are kept whatever follows), OUT.md and OUT.png."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(
        json.dumps(json_safe(rows), indent=1, allow_nan=False) + "\n", encoding="utf-8"
    )
    from agents.evaluation.surface_plot import plot_surface_eval
    from agents.evaluation.surface_report import surface_markdown, surface_targets

    lines = surface_targets(rows) + bound_lines(rows)
    text = surface_markdown(rows) + "\n\n" + "\n".join(f"- {v}" for v in lines)
    out.with_suffix(".md").write_text(text + "\n", encoding="utf-8")
    plot_surface_eval(rows, out.with_suffix(".png"))
    print(text)
    print(f"wrote {out.with_suffix('.md')}, {out.with_suffix('.json')}, {out.with_suffix('.png')}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=50, help="runs per cell (50)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    ap.add_argument("--worlds", default=",".join(WORLDS), help="comma list (every one)")
    ap.add_argument("--noise", default="1,2", help="gait noise scales (1,2)")
    ap.add_argument("--seed", type=int, default=0, help="first seed (0)")
    ap.add_argument("--out", type=Path, default=OUT, help="OUT.md, OUT.json, OUT.png")
    ap.add_argument("--runs-out", help="one JSON line per run (a look at the failures)")
    ap.add_argument("--from-json", type=Path, help="rows written before: no runs")
    ap.add_argument(
        "--merge", action="store_true", help="keep OUT.json's other cells, replace the ones run"
    )
    args = ap.parse_args(argv)
    if args.from_json:
        write_outputs(read_rows(args.from_json, "--from-json"), args.out)
        return 0
    old = read_rows(args.out.with_suffix(".json"), "--merge") if args.merge else []
    if args.runs < 1:
        raise SystemExit(f"--runs must be >= 1, got {args.runs}")
    args.worlds = [w.strip() for w in args.worlds.split(",") if w.strip()]
    for w in args.worlds:
        world_config(w)  # a bad name fails before any run
    try:
        args.noise = [float(v) for v in args.noise.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"--noise: numbers separated by commas, got {args.noise!r}") from None
    t0 = time.perf_counter()
    rows = run_all(args)
    sys.stderr.write(f"{len(rows)} cells in {(time.perf_counter() - t0) / 60:.1f} min\n")
    write_outputs(merged(old, rows) if args.merge else rows, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
