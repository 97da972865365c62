"""``terresoro eval``: Monte Carlo evaluation of the closed loop, in-process."""

from __future__ import annotations

import argparse

from agents.cli.flags import config_from_args, guarded, robot_flags, robot_overrides

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``eval``."""
    p = sub.add_parser(
        "eval",
        parents=[parent],
        help="Monte Carlo evaluation of the closed loop, in-process",
        description="Run seeded closed loops in-process (sim body + the planner's supervisor, "
        "no bus, no processes) and print success rate, collisions, closest approach (the body "
        "disc's edge to the nearest obstacle, as in the demo), re-plans "
        "and gait cycles to the goal with 95% confidence intervals, closed loop beside open "
        "loop (no re-planning); or sweep planners, re-planning policies and gait noise "
        "(--planner paper,risk --replan threshold,surprise --noise 0.5,1,2,3).",
    )
    p.add_argument("--world", action="append", help="world(s) to evaluate (default world1)")
    p.add_argument("--runs", type=int, help="runs per world and mode ([sim] eval_runs, 50)")
    p.add_argument("--seed", type=int, default=0, help="first seed (runs use seed..seed+N-1)")
    p.add_argument("--vision", action="store_true", help="render and localize frames")
    p.add_argument(
        "--open-loop", action="store_true", help="evaluate open loop only (default: both)"
    )
    p.add_argument("--closed-loop", action="store_true", help="evaluate closed loop only")
    p.add_argument("--json", action="store_true", help="print one JSON object per world/mode")
    p.add_argument(
        "--planner", metavar="paper,risk", help="planner mode(s) ([planner] mode, paper)"
    )
    p.add_argument(
        "--replan",
        metavar="threshold,interval,surprise",
        help="re-planning policies ([supervisor] replan, threshold)",
    )
    p.add_argument(
        "--noise",
        metavar="0.5,1,2,3",
        help="gait noise scales: multiply every primitive's standard deviation ([sim] noise_scale)",
    )
    p.add_argument(
        "--learn",
        metavar="off,on",
        help="plan with the gait statistics measured online ([supervisor] learn_gaits)",
    )
    p.add_argument(
        "--variants",
        metavar="paper+threshold,risk+surprise+learn",
        help="exact PLANNER+REPLAN[+learn] combinations instead of the cross product",
    )
    p.add_argument(
        "--surfaces",
        metavar="aware,one,truth",
        help="on a world with surfaces, compare what the planner knows of the floor (or 'all'): "
        "aware = a library per surface, identification on; one = the default surface's "
        "library; truth = told the true surface (the ceiling). The four-limb robot needs "
        "--gaits terresoro4_surfaces (docs/surfaces.md, Evaluation)",
    )
    p.add_argument("--jobs", type=int, default=1, help="worker processes (1)")
    p.add_argument("--plot", metavar="PNG", help="draw the figures against the noise to PNG")
    p.add_argument("--progress", action="store_true", help="a progress line per row on stderr")
    p.add_argument(
        "--from-json",
        metavar="FILE",
        nargs="+",
        help="no runs: print the table (and --plot) of rows saved from --json",
    )
    p.add_argument("--markdown", action="store_true", help="with --from-json: a Markdown table")
    robot_flags(p)
    p.add_argument(
        "--surface",
        help="floor the simulated robot runs on: its model <robot>_<surface>.json ([sim] surface)",
    )
    p.set_defaults(func=guarded(cmd_eval))


def cmd_eval(args: argparse.Namespace) -> int:
    from agents.evaluation.main import eval_main

    args.set = list(args.set or ()) + robot_overrides(args)
    if args.surface:
        args.set.append(f"sim.surface={args.surface}")
    return eval_main(args, config_from_args(args))
