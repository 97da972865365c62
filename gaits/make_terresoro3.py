"""The three-limb robot's shipped gait libraries: ``gaits/terresoro3.toml``, one
``[[library]]`` per surface.

    python gaits/make_terresoro3.py [--out FILE] [--check]

For each surface (black_mat, whiteboard, carpet: the simulator's order, so the file's first
library is the surface the simulator runs by default) it solves the gait BILP with the
default weights (``[synthesis]`` of a default config) on the shipped motion table
``agents/sim/models/terresoro3_<surface>.json`` (the 56 primitives learned from that
surface's five real Euler tours, ``docs/make_three_limb_figures.py --models-only``), exactly
as ``terresoro gaits synthesize --primitives agents/sim/models/terresoro3_<surface>.json``
does, and writes the three libraries into one file (``agents.gaits.library_file.
save_libraries``). The solver's wall time per gait is left out of the record so that the
file is the same on every run; ``--check`` compares instead of writing (exit 1 when the
shipped file is not what this script makes).

Each surface's library then gets the other surfaces' gaits it does not hold (same states
counted once) with role ``"other"``: measured on no surface, their motion and covariance
composed from this surface's learned primitives (``agents.gaits.prediction.predict_gait``,
the BILP's own prediction; ``cycles_measured = 0``, the note says so). The planner plans
with none of them (it reads the rotation and the translations only); the surface filter
(``SurfaceModels.from_libraries``) then finds every gait on every surface, so a cycle of
any gait the robot runs tells the surfaces apart.

Their covariance is the composed one, not widened (``OTHER_SCALE = 1``; the note says so).
Measured on the real runs (``python docs/make_surface_identification.py``,
``docs/surfaces.md``, Identification): a composed mean is off by more than its covariance
says (mean NEES 3.7 on gaits A and D, :mod:`agents.gaits.identify_composed`), but widening
the ``other`` gaits by it while each surface's own gaits (composed too, and what the
planner plans with, so kept) stay as they are makes the filter take the narrower own model
whatever the floor: on the spliced real runs 40.6% wrong cycles against 20.6%, 12 of 24
changes missed against 10; on the simulator's ``wrongmap3`` the switch after entering the
carpet came within 5 cycles in 14 of 20 runs against 20 of 20. ``--widen-other K`` writes
that library for experiments.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.gaits.identify_composed import COMPOSED_SCALE, composed_model  # noqa: E402
from agents.gaits.library_file import save_libraries  # noqa: E402
from agents.gaits.synthesis import Weights, synthesize  # noqa: E402
from common import toml_file  # noqa: E402
from common.gaits import LIBRARY_HEADER  # noqa: E402
from common.primitives import load_primitives  # noqa: E402

ROBOT = "terresoro3"
SURFACES = ("black_mat", "whiteboard", "carpet")
MODELS = ROOT / "agents/sim/models"
OUT = ROOT / "gaits/terresoro3.toml"
OTHER_SCALE = 1.0  # the role-'other' gaits' covariance as composed (module docstring: why)


def _widened(scale: float) -> str:
    """The note's words on the covariance of a composed gait widened by ``scale``."""
    if scale <= 1.0:
        how = "covariance as composed, not widened"
    else:
        how = f"covariance widened x{scale:g}"
    return f"; {how} (composed models misidentify: docs/surfaces.md, Identification)"


def table_path(surface: str) -> Path:
    """The shipped motion table of ``surface`` the library is synthesized from."""
    return MODELS / f"{ROBOT}_{surface}.json"


def syntheses(log=None) -> list:
    """One :class:`agents.gaits.synthesis.Synthesis` per surface, default weights."""
    out = []
    for s in SURFACES:
        if log:
            log(f"synthesizing {s} from {table_path(s).relative_to(ROOT)}")
        out.append(synthesize(load_primitives(table_path(s)), Weights(), surface=s))
    return out


def other_gaits(data: dict, log=None, scale: float = OTHER_SCALE) -> None:
    """Add to each ``[[library]]`` of ``data`` the other surfaces' gaits, role ``other``
    (module docstring), in the surfaces' order, each after the library's own gaits; their
    composed covariance times ``scale`` (:func:`agents.gaits.identify_composed.
    composed_model`; 1: as composed)."""
    libs = data["library"]
    own = {lib["surface"]: list(lib["gait"]) for lib in libs}  # before any 'other' is added
    for lib in libs:
        surface = lib["surface"]
        prim = load_primitives(table_path(surface))
        have = {tuple(g["states"]) for g in lib["gait"]}
        for other in libs:
            if other is lib:
                continue
            for g in own[other["surface"]]:
                states = tuple(g["states"])
                if states in have:
                    continue
                have.add(states)
                mean, cov = composed_model(prim, states, scale)
                label = g.get("label") or g["name"]
                lib["gait"].append(
                    {
                        "name": f"{other['surface']}_{label}",
                        "role": "other",
                        "states": list(states),
                        "period": g["period"],
                        "motion": [float(v) for v in mean],
                        "covariance": [[float(v) for v in row] for row in cov],
                        "cycles_measured": 0,
                        "note": f"{other['surface']}'s {label}, not planned with here: motion "
                        f"composed from {surface}'s learned primitives (kept to identify the "
                        f"surface){_widened(scale)}",
                    }
                )
        if log:
            log(f"{surface}: {len(lib['gait'])} gaits, the other surfaces' as role 'other'")


def _drop_seconds(data):
    """``data`` without the solver's wall times (``seconds``), which differ run to run."""
    if isinstance(data, dict):
        return {k: _drop_seconds(v) for k, v in data.items() if k != "seconds"}
    if isinstance(data, list):
        return [_drop_seconds(v) for v in data]
    return data


def library_text(log=None, scale: float = OTHER_SCALE) -> str:
    """The text of ``gaits/terresoro3.toml`` as this script makes it (``scale``: the role
    ``other`` gaits' widening, :func:`other_gaits`)."""
    results = syntheses(log)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "terresoro3.toml"
        made_by = "python gaits/make_terresoro3.py (terresoro gaits synthesize per surface)"
        save_libraries(results, p, made_by=made_by)
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    other_gaits(data, log, scale)
    data["description"] = (
        "The three-limb TerreSoRo's gaits per surface: the BILP with default weights on the "
        "56 primitives learned from each surface's real Euler tours "
        "(agents/sim/models/terresoro3_<surface>.json). Regenerate: "
        "python gaits/make_terresoro3.py"
    )
    return toml_file.dumps(_drop_seconds(data), LIBRARY_HEADER)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=OUT, help=f"file to write ({OUT.name})")
    ap.add_argument("--check", action="store_true", help="compare with --out, write nothing")
    ap.add_argument(
        "--widen-other",
        type=float,
        default=OTHER_SCALE,
        metavar="K",
        help=f"multiply the role-'other' gaits' covariance by K (shipped: {OTHER_SCALE:g}; the "
        f"composed means' measured error: {COMPOSED_SCALE:g})",
    )
    args = ap.parse_args(argv)
    if not args.widen_other > 0:
        ap.error(f"--widen-other must be > 0, got {args.widen_other}")
    text = library_text(lambda m: print(m, file=sys.stderr), args.widen_other)
    if args.check:
        same = args.out.is_file() and args.out.read_text(encoding="utf-8") == text
        print(f"{args.out}: " + ("up to date" if same else "differs from what this script makes"))
        return 0 if same else 1
    toml_file.write_text(args.out, text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
