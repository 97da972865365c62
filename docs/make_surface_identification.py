"""Surface identification measured on the real three-limb runs: the tables and the figure of
docs/surfaces.md ("Identification").

    python docs/make_surface_identification.py [--reference DIR] [--figure PNG] [--sweep]
                                               [--json FILE]

From the reference data (``$TERRESORO_REFERENCE`` or ``../shared/data/reference``), the six
gait runs of gaits A and D (``three_limb/gait_runs/<surface>/gait_{A,D}_L.npz``) are cut into
cycles and spliced across surfaces (:mod:`agents.gaits.identify_splice`: every ordered pair
of surfaces, both halves of each run, models characterized from the cycles that are not
spliced). Prints (markdown):

1. the drift fit of each run (cycle noise and drift per cycle, :mod:`agents.planner.
   surface_drift`) and how far each run's halves are apart;
2. per kind of model (drift: the filter; fixed: the baseline; composed: from the
   primitives) and pair of surfaces: changes detected, median cycles to detection, the
   delays; false switches per 100 cycles and wrong cycles on the unspliced halves;
3. how wrong a composed model is (:mod:`agents.gaits.identify_composed`): every shipped gait
   run (A and D on the three surfaces, and B, E, J, M, Q, T each on its own surface) against
   the gait composed from its surface's primitives, per axis in the cycles' spread, and the
   NEES; the widening ``k`` (the mean NEES of A and D) against the shipped constant, and the
   same mean on the six runs not used for it;
4. composed models before and after the widening, beside the characterized ones (the
   compact table of ``docs/surfaces.md``): changes missed, median delay, false switches per
   100 cycles, wrong cycles;
5. with ``--sweep``: the same for the drift filter with each setting changed (robustness:
   the defaults were not tuned on these runs).

Writes ``--figure`` (docs/surface-identification.png): the posterior of the second surface
over the cycles of six splices, the drift filter against the fixed-model baseline.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from agents.gaits.gait_cycles import gait_cycles  # noqa: E402
from agents.gaits.identify_composed import (  # noqa: E402
    COMPOSED_SCALE,
    composition_error,
    composition_scale,
    markdown_table,
)
from agents.gaits.identify_splice import (  # noqa: E402
    GAITS,
    HALF,
    SURFACES,
    load_runs,
    primitives,
    splices,
    summary,
    unspliced,
)
from agents.planner.surface_drift import fit_drift  # noqa: E402
from agents.planner.surface_filter import FilterOptions  # noqa: E402
from common.figures import new_figure, save_figure  # noqa: E402

FIGURE = ROOT / "docs/surface-identification.png"
SHOWN = [  # (gait, first, second, half) of the figure's panels
    ("A", "black_mat", "carpet", 0),
    ("A", "carpet", "black_mat", 1),
    ("D", "black_mat", "carpet", 0),
    ("D", "carpet", "black_mat", 1),
    ("A", "black_mat", "whiteboard", 0),
    ("D", "whiteboard", "black_mat", 1),
]
SWEEP = {
    "hazard": (0.005, 0.05),
    "threshold": (0.8, 0.95),
    "model_std": ((0.0005, 0.0005, 0.005), (0.002, 0.002, 0.02)),
    "floor_std": ((0.0, 0.0, 0.0), (0.0006, 0.0006, 0.006)),
    "model_cycles": (0.0, 30.0),
    "noise_scale": (False,),
    "map_trust": (False,),
}


def _mm(v) -> str:
    return " ".join(f"{x * 1000:.2f}" for x in v)


def drift_table(runs) -> str:
    lines = [
        "| gait | surface | noise (mm, mm, mrad) | drift per cycle (mm, mm, mrad) "
        "| halves apart (mm, mm, mrad) |",
        "| --- | --- | --- | --- | --- |",
    ]
    qs, gaps = [], []
    for (g, s), run in runs.items():
        f = fit_drift(run.per_cycle)
        q = np.sqrt(np.diag(f.drift))
        gap = np.abs(run.per_cycle[:HALF].mean(0) - run.per_cycle[HALF:].mean(0))
        qs.append(q)
        gaps.append(gap)
        lines.append(f"| {g} | {s} | {_mm(np.sqrt(np.diag(f.noise)))} | {_mm(q)} | {_mm(gap)} |")
    lines.append(f"| median | | | {_mm(np.median(qs, axis=0))} | {_mm(np.median(gaps, axis=0))} |")
    return "\n".join(lines)


def results_table(s: dict) -> str:
    lines = [
        "| models | pair | detected | median cycles | delays | wrong switches in splices |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for kind, v in s.items():
        for pair, r in v["pairs"].items():
            med = "-" if r["median_delay"] is None else f"{r['median_delay']:g}"
            delays = ", ".join("miss" if d is None else str(d) for d in r["delays"])
            lines.append(
                f"| {kind} | {pair} | {r['detected']}/{r['changes']} | {med} | {delays} "
                f"| {r['false_switches']} |"
            )
    lines += [
        "",
        "| models | unspliced cycles | false switches / 100 cycles | wrong cycles |",
        "| --- | --- | --- | --- |",
    ]
    for kind, v in s.items():
        lines.append(
            f"| {kind} | {v['unspliced_cycles']} | {v['false_switches_per_100']:.2f} "
            f"| {v['wrong_cycles_pct']:.1f}% |"
        )
    return "\n".join(lines)


def sweep_table(runs) -> str:
    lines = [
        "| setting | mat/carpet detected, median | mat/whiteboard detected, median "
        "| false / 100 | wrong cycles |",
        "| --- | --- | --- | --- | --- |",
    ]
    cases = [("defaults", FilterOptions())]
    for name, values in SWEEP.items():
        for v in values:
            cases.append((f"{name} = {v}", dataclasses.replace(FilterOptions(), **{name: v})))
    for label, o in cases:
        s = summary(splices(runs, o, ("drift",)), unspliced(runs, o, ("drift",)))["drift"]
        mc, mw = s["pairs"]["carpet/mat"], s["pairs"]["mat/whiteboard"]
        lines.append(
            f"| {label} | {mc['detected']}/{mc['changes']}, {mc['median_delay']} "
            f"| {mw['detected']}/{mw['changes']}, {mw['median_delay']} "
            f"| {s['false_switches_per_100']:.2f} | {s['wrong_cycles_pct']:.1f}% |"
        )
    return "\n".join(lines)


COMPACT = {  # kind -> what it stands for in docs/surfaces.md's table
    "drift": "characterized (the reference)",
    "library": "characterized, as a library holds them",
    "composed": "composed, as composed (before)",
    "widened": f"composed, every model widened x{COMPOSED_SCALE:g} (after)",
    "widened_own": f"composed, the other surfaces' widened x{COMPOSED_SCALE:g}, the own kept",
}


def compact_table(s: dict) -> str:
    """Per kind of model, over the 24 splices and the 360 unspliced cycles: changes missed,
    the median delay of the detected ones, wrong switches in splices, false switches per 100
    cycles and wrong cycles."""
    lines = [
        "| models | changes missed | median delay | wrong switches in splices "
        "| false switches / 100 cycles | wrong cycles |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for kind, label in COMPACT.items():
        v = s[kind]
        delays = [d for r in v["pairs"].values() for d in r["delays"]]
        got = [d for d in delays if d is not None]
        med = f"{np.median(got):g}" if got else "-"
        wrong = sum(r["false_switches"] for r in v["pairs"].values())
        lines.append(
            f"| `{kind}`: {label} | {len(delays) - len(got)}/{len(delays)} | {med} | {wrong} "
            f"| {v['false_switches_per_100']:.2f} | {v['wrong_cycles_pct']:.1f}% |"
        )
    return "\n".join(lines)


def composition(three: Path) -> str:
    """Every shipped gait run against its gait composed from its surface's table: the
    table, the widening measured on gaits A and D, the mean NEES of the other runs."""
    errs = []
    for f in sorted((three / "gait_runs").glob("*/gait_*_L.npz")):
        run = gait_cycles(f)
        errs.append(composition_error(run, primitives(run.surface)))
    errs.sort(key=lambda e: (e.gait not in GAITS, e.gait, e.surface))
    ad = [e for e in errs if e.gait in GAITS]
    rest = [e for e in errs if e.gait not in GAITS]
    k = composition_scale(ad)
    lines = [
        markdown_table(errs),
        "",
        f"widening k = mean NEES of gaits A and D: {k:.2f} (shipped constant "
        f"{COMPOSED_SCALE:g}); the {len(rest)} other runs, not used for k: "
        f"{np.mean([e.nees for e in rest]):.2f}; median NEES {np.median([e.nees for e in errs]):.2f}",
    ]
    return "\n".join(lines)


def figure(trials, path: Path) -> Path:
    fig = new_figure(11.0, 6.0, dpi=110)
    axes = fig.subplots(2, 3, sharey=True)
    by = {(t.kind, t.gait, t.first, t.second, t.half): t for t in trials}
    for ax, (g, a, b, h) in zip(axes.flat, SHOWN, strict=True):
        k = SURFACES.index(b)
        for kind, style in (("drift", "-"), ("fixed", "--"), ("composed", ":"), ("widened", "-.")):
            t = by[(kind, g, a, b, h)]
            ax.plot(np.arange(1, len(t.p) + 1), t.p[:, k], style, label=kind)
        t = by[("drift", g, a, b, h)]
        ax.axvline(t.change + 0.5, color="grey", lw=0.8)
        ax.axhline(FilterOptions().threshold, color="grey", lw=0.5, ls=":")
        ax.set_title(f"gait {g}: {a} then {b} (cycles {1 + HALF * h}-{HALF * (h + 1)})", fontsize=9)
        ax.set_xlabel("cycle")
    for ax in axes[:, 0]:
        ax.set_ylabel("P(second surface)")
    axes[0, 0].legend(fontsize=8, loc="center left")
    fig.suptitle(
        "Spliced real runs: characterized models drifting (drift) and fixed, models composed "
        "from primitives as composed and widened"
    )
    return save_figure(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    default = os.environ.get("TERRESORO_REFERENCE", str(ROOT.parent / "shared/data/reference"))
    ap.add_argument("--reference", type=Path, default=Path(default), help="reference folder")
    ap.add_argument("--figure", type=Path, default=FIGURE, help="figure to write")
    ap.add_argument("--sweep", action="store_true", help="also the robustness table")
    ap.add_argument("--json", type=Path, help="write the summary as JSON here")
    args = ap.parse_args(argv)
    three = args.reference / "three_limb"
    if not (three / "gait_runs").is_dir():
        print(f"error: no three_limb/gait_runs under {args.reference}", file=sys.stderr)
        return 2
    print("cutting the six gait runs into cycles ...", file=sys.stderr, flush=True)
    runs = load_runs(three)
    print(drift_table(runs) + "\n")
    print(composition(three) + "\n")
    print("splicing and filtering ...", file=sys.stderr, flush=True)
    sp, al = splices(runs), unspliced(runs)
    s = summary(sp, al)
    print(results_table(s) + "\n")
    print(compact_table(s) + "\n")
    if args.sweep:
        print("sweeping the settings ...", file=sys.stderr, flush=True)
        print(sweep_table(runs) + "\n")
    if args.json:
        args.json.write_text(json.dumps(s, indent=1) + "\n")
    print(f"wrote {figure(sp, args.figure)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
