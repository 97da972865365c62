"""``terresoro gaits identify RUN --models SURFACE=FILE ... [--limbs N] [--json]``: the
command's front end (:mod:`agents.gaits.identify` does the work).

Prints the surface per completed cycle and the change points; ``--json`` prints exactly
the document of :func:`agents.gaits.identify.identify`. Progress on stderr.
"""

from __future__ import annotations

import json
import sys

from agents.gaits.identify import IdentifyError, identify, load_models, parse_models
from agents.gaits.identify_runs import read_cycles
from agents.planner.surface_filter import FilterOptions

__all__ = ["identify_main", "format_identify"]


def format_identify(doc: dict) -> str:
    """A table, one line per cycle (surface, then the posterior), then the change points."""
    surfaces = list(doc["cycles"][0]["p"]) if doc["cycles"] else []
    head = f"{'cycle':>5} {'gait':<8} {'surface':<14} " + " ".join(f"{s:>12}" for s in surfaces)
    lines = [head, "-" * len(head)]
    for c in doc["cycles"]:
        ps = " ".join(f"{c['p'][s]:>12.3f}" for s in surfaces)
        lines.append(f"{c['cycle']:>5} {c['gait']:<8} {c['surface']:<14} {ps}")
    if doc["changes"]:
        lines.append(
            "changes: "
            + ", ".join(f"cycle {c['cycle']}: {c['from']} -> {c['to']}" for c in doc["changes"])
        )
    else:
        lines.append("changes: none")
    return "\n".join(lines)


def identify_main(args, robot) -> int:
    """Run the command; exit 2 with one line naming the file on bad input."""

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    try:
        specs = parse_models(args.models)
        models = load_models(specs)
        say(f"models: {', '.join(f'{s} ({p})' for s, p in specs)}")
        cycles = read_cycles(args.run, robot, getattr(args, "robot", None) or "r1", say)
        say(f"{args.run}: {len(cycles)} completed cycles")
        opts = FilterOptions(threshold=args.threshold) if args.threshold else FilterOptions()
        start = args.start
        if start is not None and start not in models.surfaces:
            raise IdentifyError(f"--start {start!r}: not one of --models' {models.surfaces}")
        if not any(models.model(s, st) for s in models.surfaces for _, st, _m in cycles):
            raise IdentifyError(
                f"{args.run}: none of its gaits "
                f"({sorted({g for g, _s, _m in cycles})}) has a model in --models"
            )
        for gait, st in sorted({(g, tuple(s)) for g, s, _m in cycles}):
            have = [s for s in models.surfaces if models.model(s, st) is not None]
            if len(have) < 2:
                say(
                    f"warning: gait {gait} ({' '.join(map(str, st))}) has a model on "
                    f"{have or 'no surface'} only: its cycles cannot tell the surfaces apart"
                )
        doc = identify(cycles, models, opts, start)
    except (IdentifyError, ValueError) as e:
        print(f"terresoro gaits identify: error: {e}", file=sys.stderr)
        return 2
    if args.json:
        sys.stdout.write(json.dumps(doc) + "\n")
    else:
        print(format_identify(doc))
    return 0
