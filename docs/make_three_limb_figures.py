"""The three-limb robot per surface: the shipped motion models, the figures and tables of
docs/gaits.md ("The three-limb robot on three surfaces").

    python docs/make_three_limb_figures.py [--reference DIR] [--models-only]

From the reference data (``$TERRESORO_REFERENCE`` or ``../shared/data/reference``):

1. learns each surface's 56 primitives from its five Euler tours, exactly as
   ``terresoro gaits learn --limbs 3 --euler-npz three_limb/euler_tours/<surface>/euler_*.npz
   --state-orders three_limb/euler_tours/state_orders.npz -o ...`` does, and writes them as
   the simulator's three-limb motion models ``agents/sim/models/terresoro3_<surface>.json``
   (Primitives JSON, the file paths in their provenance relative to the reference folder);
2. cuts every gait run into its cycles (``gaits characterize --gait-npz``) and predicts each
   from the three tables (:mod:`agents.gaits.prediction`);
3. writes ``docs/three-limb-primitives.png`` (the 56 primitives on the three surfaces side by
   side) and ``docs/three-limb-prediction.png`` (measured against predicted per cycle), and
   prints the per-surface and prediction tables (markdown) for docs/gaits.md.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from agents.gaits.gait_cycles import gait_cycles  # noqa: E402
from agents.gaits.marker_tours import learn_marker_tours  # noqa: E402
from agents.gaits.prediction import markdown_table, prediction_table  # noqa: E402
from common.figures import new_figure, save_figure  # noqa: E402
from common.robot import load_robot  # noqa: E402

SURFACES = ("black_mat", "whiteboard", "carpet")
COLOURS = {"black_mat": "#333333", "whiteboard": "#1f77b4", "carpet": "#d62728"}
MODELS = ROOT / "agents/sim/models"


def learn_surfaces(ref: Path, robot) -> dict:
    """Each surface's table, its provenance's paths made relative to ``ref``."""
    tables = {}
    orders = ref / "three_limb/euler_tours/state_orders.npz"
    for s in SURFACES:
        files = sorted((ref / "three_limb/euler_tours" / s).glob("euler_*.npz"))
        print(f"learning {s} from {len(files)} tours", file=sys.stderr)
        prim, _ = learn_marker_tours(files, orders, robot)
        prov = prim.provenance
        prov["source"] = [str(Path(f).relative_to(ref)) for f in files]
        prov["state_orders"] = str(orders.relative_to(ref))
        prov["made_by"] = (
            f"terresoro gaits learn --limbs 3 --euler-npz three_limb/euler_tours/{s}/euler_*.npz "
            "--state-orders three_limb/euler_tours/state_orders.npz (docs/make_three_limb_figures.py)"
        )
        tables[s] = prim
    return tables


def primitives_figure(tables: dict):
    """Per axis (rows) the 56 edges' means +- one standard deviation, the three surfaces side
    by side at each edge."""
    fig = new_figure(14, 8.5)
    axes = fig.subplots(3, 1, sharex=True)
    scale = (1000.0, 1000.0, 180.0 / math.pi)
    names = ("dx (mm)", "dy (mm)", "dθ (deg)")
    m = next(iter(tables.values())).n_edges
    x = np.arange(1, m + 1)
    for k, ax in enumerate(axes):
        for off, s in zip((-0.25, 0.0, 0.25), SURFACES, strict=True):
            p = tables[s]
            sd = np.sqrt(np.clip(p.cov[:, k, k], 0, None))
            ax.errorbar(x + off, p.mean[:, k] * scale[k], yerr=sd * scale[k], fmt="o", ms=3,
                        lw=0.8, color=COLOURS[s], label=s.replace("_", " "))  # fmt: skip
        ax.axhline(0, color="0.7", lw=0.6)
        ax.set_ylabel(names[k])
        for b in range(0, m + 1, 7):
            ax.axvline(b + 0.5, color="0.9", lw=0.6, zorder=0)
    edge = next(iter(tables.values())).edge
    axes[-1].set_xticks(x[::7], [f"{edge(int(v))[0]}→{edge(int(v))[1]}" for v in x[::7]])
    axes[-1].set_xlabel("motion primitive (label 1..56; ticks at the first edge out of each state)")
    axes[0].legend(ncol=3, loc="upper right", fontsize=8)
    fig.suptitle("TerreSoRo-III: the 56 motion primitives on three surfaces (mean ± 1 sd over 5 "
                 "Euler tours; body frame, y up)")  # fmt: skip
    return fig


def prediction_figure(preds):
    """Per axis: each run's measured cycle (mean +- sd, black) and the three tables'
    predictions (the run's own surface a filled marker)."""
    runs = []
    for p in preds:
        key = (p.gait, p.run_surface)
        if key not in runs:
            runs.append(key)
    fig = new_figure(12, 8)
    axes = fig.subplots(3, 1, sharex=True)
    scale = (1000.0, 1000.0, 180.0 / math.pi)
    names = ("dx (mm/cycle)", "dy (mm/cycle)", "dθ (deg/cycle)")
    for k, ax in enumerate(axes):
        for r, key in enumerate(runs):
            ps = [p for p in preds if (p.gait, p.run_surface) == key]
            ax.errorbar(r, ps[0].measured[k] * scale[k], yerr=ps[0].measured_sd[k] * scale[k],
                        fmt="s", color="k", ms=5, capsize=3,
                        label="measured ± sd" if r == 0 else None)  # fmt: skip
            for off, p in zip((-0.2, 0.0, 0.2), sorted(ps, key=lambda q: SURFACES.index(q.table_surface)), strict=True):  # fmt: skip
                ax.plot(r + off + 0.3, p.predicted[k] * scale[k], "o" if p.own else "x",
                        color=COLOURS[p.table_surface], ms=7 if p.own else 6,
                        label=f"from {p.table_surface.replace('_', ' ')}" if r == 0 else None)  # fmt: skip
        ax.axhline(0, color="0.7", lw=0.6)
        ax.set_ylabel(names[k])
    axes[-1].set_xticks(range(len(runs)), [f"{g}\n{s.replace('_', ' ')}" for g, s in runs])
    axes[0].legend(ncol=4, fontsize=8, loc="upper left")
    fig.suptitle("Gait runs: measured per cycle against the SE(2) prediction from each surface's "
                 "primitives (o: the run's own surface, x: another)")  # fmt: skip
    return fig


def surface_rows(tables: dict) -> str:
    """The per-surface table of docs/gaits.md (markdown)."""
    lines = [
        "| surface | edges trusted | agreement dx, dy, dθ | trial agreement | outliers | untrusted samples |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for s in SURFACES:
        p = tables[s]
        r = p.provenance["agreement"]
        ax = r["axis_agreement"]
        trials = ", ".join(
            f"{Path(k).stem.split('_')[-1]}: {v:.2f}" for k, v in r["trial_agreement"].items()
        )
        held = "; ".join(
            f"{Path(t['source']).stem}: {t['untrusted']}" for t in p.trials if t.get("untrusted")
        )
        lines.append(
            f"| {s} | {r['edges_trusted']} of {r['edges']} | {ax['dx']:.2f}, {ax['dy']:.2f}, "
            f"{ax['dtheta']:.2f} | {trials} | {', '.join(r['outliers']) or 'none'} | {held or '-'} |"
        )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(os.environ.get("TERRESORO_REFERENCE", ROOT.parent / "shared/data/reference"))
    ap.add_argument("--reference", type=Path, default=default)
    ap.add_argument("--models-only", action="store_true", help="write the models only")
    args = ap.parse_args()
    ref = args.reference.resolve()
    if not (ref / "three_limb").is_dir():
        print(f"no three-limb reference data under {ref}", file=sys.stderr)
        return 2
    robot = load_robot("terresoro3")
    tables = learn_surfaces(ref, robot)
    for s, p in tables.items():
        print(f"wrote {p.save(MODELS / f'terresoro3_{s}.json')}", file=sys.stderr)
    if args.models_only:
        return 0
    runs = [gait_cycles(f, robot) for s in SURFACES
            for f in sorted((ref / "three_limb/gait_runs" / s).glob("*.npz"))]  # fmt: skip
    preds = prediction_table(runs, tables)
    print(f"wrote {save_figure(primitives_figure(tables), ROOT / 'docs/three-limb-primitives.png')}",
          file=sys.stderr)  # fmt: skip
    print(f"wrote {save_figure(prediction_figure(preds), ROOT / 'docs/three-limb-prediction.png')}",
          file=sys.stderr)  # fmt: skip
    print(surface_rows(tables))
    print()
    print(markdown_table(preds))
    own = [p.translation_error * 1000 for p in preds if p.own]
    other = [p.translation_error * 1000 for p in preds if not p.own]
    print(f"\ntranslation error per cycle, median: own surface {np.median(own):.1f} mm, "
          f"other surfaces {np.median(other):.1f} mm")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
