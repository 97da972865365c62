"""Commands of the planner: ``terresoro plan`` (one plan, printed) and ``terresoro planner``
(the planner + supervisor agent on the bus)."""

from __future__ import annotations

import argparse

from agents.cli.flags import guarded

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``plan`` and ``planner`` to the top-level parser."""
    p = sub.add_parser(
        "plan",
        parents=[parent],
        help="plan a gait sequence on a world and print it",
        description="Plan a gait sequence with the lattice planner (cost map, wavefront "
        "cost-to-go, greedy rotate-then-translate search with a best-first fallback) and "
        "print its steps. Start and goal default to the world file's. Exit code 0 with a "
        "plan, 1 with 'no plan' (the reason is printed), 2 on bad input.",
        epilog="example: terresoro plan --world world2 --png plan.png",
    )
    p.add_argument(
        "--world",
        help="shipped world name, world TOML file, or binary obstacle image (PNG: bright = "
        "obstacle, origin bottom-left) ([planner] world)",
    )
    p.add_argument(
        "--mm-per-px",
        type=float,
        default=None,
        help="scale of an obstacle image (default 1.06314, the reference images')",
    )
    p.add_argument("--gaits", help="shipped gait library name or TOML file ([planner] gaits)")
    p.add_argument("--start", metavar="X,Y,THETA", help="start pose in m, m, rad")
    p.add_argument("--goal", metavar="X,Y", help="goal position in m")
    p.add_argument("--radius", type=float, help="goal radius delta_goal in m")
    p.add_argument(
        "--here",
        metavar="SURFACE",
        help="the surface the robot stands on, over the map's area of one surface under the "
        "start (the map is wrong there); plans with the robot's library per surface",
    )
    p.add_argument("--json", action="store_true", help="print the plan as one JSON object")
    p.add_argument(
        "--png",
        metavar="FILE",
        help="draw cost map, expansions and plan to FILE (.png, .pdf or .svg by its extension)",
    )
    p.set_defaults(func=guarded(cmd_plan))

    p = sub.add_parser(
        "planner",
        parents=[parent],
        help="run the planner + supervisor agent",
        description="Run the planner and closed-loop supervisor: subscribes to pose, goal, "
        "world, gait/status and estop; publishes plan, gait/command, supervisor/status, "
        "estop and events. It plans when it has a world, a goal and a pose.",
    )
    p.add_argument(
        "--world", help="world to start with ([planner] world); a world message replaces it"
    )
    p.add_argument("--gaits", help="gait library ([planner] gaits)")
    p.add_argument("--goal", metavar="X,Y", help="goal to pursue from the start")
    p.add_argument(
        "--world-goal", action="store_true", help="pursue the world file's goal from the start"
    )
    p.add_argument("--duration", type=float, default=0.0, help="exit after S seconds (0: run)")
    p.set_defaults(func=guarded(cmd_planner))


def parse_numbers(text: str, n: int, what: str) -> tuple[float, ...]:
    """``"1,2,3"`` -> (1.0, 2.0, 3.0); ValueError naming ``what`` otherwise."""
    import math

    parts = [s for s in str(text).replace(" ", "").split(",") if s != ""]
    try:
        values = tuple(float(s) for s in parts)
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return values


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan once and print it."""
    import json

    from agents.cli.flags import config_from_args
    from agents.planner.planner import Planner
    from common.robot_gaits import planner_libraries, planner_library

    cfg = config_from_args(args)
    if args.png:
        from common.figures import figure_format

        figure_format(args.png)  # refuse an unknown extension before planning
    world = _load_any_world(args.world or cfg.planner.world, args.mm_per_px)
    robot = cfg.robot.description()
    gaits = args.gaits or cfg.planner.gaits
    if world.has_surfaces or args.here:
        # A floor of surfaces: every library of the robot, each step with its surface's.
        library = planner_libraries(gaits, robot)
    else:
        library = planner_library(gaits, robot, cfg.sim.surface)
    start = parse_numbers(args.start, 3, "--start") if args.start else world.start
    goal = parse_numbers(args.goal, 2, "--goal") if args.goal else world.goal
    if start is None:
        raise ValueError(f"world {world.name!r} has no start: give --start X,Y,THETA")
    if goal is None:
        raise ValueError(f"world {world.name!r} has no goal: give --goal X,Y")
    radius = args.radius if args.radius is not None else world.goal_radius
    planner = Planner(world, library, cfg.planner, record=bool(args.png), surface=cfg.sim.surface)
    plan = planner.plan(start, goal, radius, here=args.here)
    if args.png:
        from agents.planner.draw import draw_plan
        from common.figures import save_figure

        save_figure(draw_plan(planner, plan), args.png)
    if args.json:
        d = plan.to_dict()
        d["world"] = world.name
        d["gaits"] = planner.library.name
        print(json.dumps(d))
    else:
        _print_plan(world.name, planner, plan, planner.costmap_time)
        if args.png:
            print(f"figure: {args.png}")
    return 0 if plan.ok else 1


def _load_any_world(name: str, mm_per_px: float | None):
    """A world file or shipped name, or an obstacle image (by its suffix)."""
    from pathlib import Path

    from agents.planner.image_world import IMAGE_SUFFIXES, world_from_image
    from common.world import MM_PER_PX, load_world

    if Path(name).suffix.lower() in IMAGE_SUFFIXES:
        return world_from_image(name, mm_per_px or MM_PER_PX)
    if mm_per_px is not None:
        raise ValueError("--mm-per-px applies to obstacle images only")
    return load_world(name)


def _print_plan(world_name, planner, plan, costmap_time) -> None:
    s = plan.start
    names = planner.library.name
    if planner.libraries is not None:
        names = "one per surface (" + ", ".join(planner.libraries.surfaces) + ")"
    print(
        f"world {world_name}, gaits {names}: start ({s[0]:.3f}, {s[1]:.3f}, "
        f"{s[2]:.3f}) -> goal ({plan.goal[0]:.3f}, {plan.goal[1]:.3f}) within "
        f"{plan.goal_radius * 1000:.0f} mm"
    )
    if not plan.ok:
        print(f"no plan: {plan.no_plan_reason}")
        return
    surfaces = plan.surfaces or [""] * len(plan.steps)
    column = f"  {'surface':<12}" if plan.surfaces else ""
    print(f"{'#':>3}  {'gait':<6} {'label':<5} {'cycles':>6}{column}  end pose (m, m, rad)")
    k = 0
    for n, ((gait, cycles), surface) in enumerate(zip(plan.steps, surfaces, strict=True), 1):
        k += cycles
        e = plan.predicted[k]
        label = planner.library_for(surface)[gait].label
        where = f"  {surface:<12}" if plan.surfaces else ""
        print(
            f"{n:>3}  {gait:<6} {label:<5} {cycles:>6}{where}  "
            f"({e[0]:.3f}, {e[1]:.3f}, {e[2]:+.3f})"
        )
    e = plan.end
    miss = ((e[0] - plan.goal[0]) ** 2 + (e[1] - plan.goal[1]) ** 2) ** 0.5
    print(
        f"{len(plan.steps)} steps, {plan.cycles} cycles, {plan.cost:.1f} s of gaits; ends "
        f"{miss * 1000:.0f} mm from the goal; {plan.search} search, {plan.expansions} "
        f"expansions, {plan.planning_time * 1000:.1f} ms (+ cost map {costmap_time * 1000:.1f} ms)"
    )


def cmd_planner(args: argparse.Namespace) -> int:
    """Run the agent until SIGINT/SIGTERM (or --duration)."""
    import logging
    import sys

    from agents.cli.flags import config_from_args
    from agents.planner.agent import PlannerAgent, PlannerOptions
    from common.agent_shell import run_agent
    from common.lifecycle import install_stop_handlers

    cfg = config_from_args(args)
    goal = parse_numbers(args.goal, 2, "--goal") if args.goal else None
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    stop = install_stop_handlers()
    options = PlannerOptions(
        world=args.world,
        gaits=args.gaits,
        goal=goal,
        world_goal=args.world_goal,
        duration=args.duration,
    )
    agent = PlannerAgent(cfg, options)

    def ready(agent: PlannerAgent) -> None:
        print(
            f"terresoro planner: world {agent.world.name}, gaits {agent.library.name}, robot "
            f"{cfg.bus.robot}; waiting for goal, pose and gait status",
            flush=True,
        )

    code = run_agent(agent, stop, on_ready=ready)
    st = agent.status()
    print(
        f"terresoro planner: stopped (mode {st['mode']}, {st['replans']} re-plans, "
        f"{st['malformed']} malformed messages dropped)",
        file=sys.stderr,
        flush=True,
    )
    return code
