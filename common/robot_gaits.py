"""Which gait library a robot plans with: ``[planner] gaits`` for ``[robot] kind`` on
``[sim] surface``.

The planner, ``terresoro plan``, ``eval``, ``demo`` and the view all ask
:func:`planner_library`, so that one robot plans with one library everywhere:

- ``[planner] gaits`` = ``published`` (the default) names **the robot's shipped library**:
  ``gaits/published.toml`` for the paper's four-limb robot (as always), ``gaits/<robot>.toml``
  for another robot (``gaits/terresoro3.toml``: a library per surface);
- any other name or path is that file;
- the file's robot must be the robot's (same name and state count): a four-limb library
  given to the three-limb robot, or the reverse, is refused naming both (a one-library file
  that names no robot, made before libraries knew their robot, is taken when every state
  of its gaits is one of the robot's);
- of a file with a library per surface, ``[sim] surface`` picks one (the floor the robot runs
  on, simulated or not: the simulator's motion model and the planner's library agree); with
  no surface named, the robot description's first surface if it lists any, else the file's
  first library (the shipped files list the surfaces in the simulator's order, so this is the
  surface the simulator runs by default). A file of one library serves any surface.
"""

from __future__ import annotations

from common.gaits import (
    DEFAULT_ROBOT,
    GAITS_DIR,
    GaitError,
    GaitLibraries,
    GaitLibrary,
    load_libraries,
)

__all__ = ["DEFAULT_GAITS", "planner_library", "planner_libraries", "library_name"]

DEFAULT_GAITS = "published"  # [planner] gaits' default: the robot's shipped library


def library_name(gaits: str, robot) -> str:
    """The library file (shipped name or path) ``[planner] gaits`` = ``gaits`` means for
    ``robot`` (a :class:`common.robot.Robot`); raises GaitError when the default is asked
    for a robot that ships none."""
    if (gaits or DEFAULT_GAITS) != DEFAULT_GAITS or robot.name == DEFAULT_ROBOT:
        return gaits or DEFAULT_GAITS
    if not (GAITS_DIR / f"{robot.name}.toml").is_file():
        raise GaitError(
            f"robot {robot.name!r} ships no gait library (looked for "
            f"{GAITS_DIR / f'{robot.name}.toml'}): pass one with --gaits / [planner] gaits"
        )
    return robot.name


def _fits(libs, robot) -> bool:
    """The libraries are the robot's; or a file of one library that names no robot (so it
    reads as the paper's robot's, a file made before libraries knew their robot) whose
    every state is one of the robot's."""
    first = next(iter(libs))
    if libs.robot == robot.name:
        return first.n_states == robot.n_states
    if libs.robot != DEFAULT_ROBOT or len(libs) != 1 or first.surface:
        return False
    return all(1 <= s <= robot.n_states for g in first for s in g.states)


def planner_libraries(gaits: str, robot) -> GaitLibraries:
    """Every library of the file ``gaits`` means for ``robot`` (one per surface), checked
    as :func:`planner_library` checks them: what a planner that plans across a world's
    surfaces (and a supervisor that identifies them) is given."""
    name = library_name(gaits, robot)
    libs = load_libraries(name)
    if not _fits(libs, robot):
        planner_library(gaits, robot)  # raises, naming both robots
    return libs


def planner_library(gaits: str, robot, surface: str = "") -> GaitLibrary:
    """The library ``robot`` plans with (module docstring): ``gaits`` is ``[planner] gaits``
    (or ``--gaits``), ``surface`` is ``[sim] surface``. Raises GaitError naming the file, its
    robot and the robot asked for, or the surfaces the file has."""
    name = library_name(gaits, robot)
    libs = load_libraries(name)
    first = next(iter(libs))
    if not _fits(libs, robot):
        raise GaitError(
            f"gait library {name!r} is a library of robot {libs.robot!r} ({first.n_states} "
            f"states), but the robot is {robot.name!r} ({robot.n_states} states, [robot] kind): "
            f"pass a library of robot {robot.name!r} (--gaits, [planner] gaits)"
            + (
                f", e.g. gaits/{robot.name}.toml"
                if (GAITS_DIR / f"{robot.name}.toml").is_file()
                else ""
            )
        )
    if len(libs) == 1:
        return first
    if not surface:
        listed = [s for s in (getattr(robot, "surfaces", ()) or ()) if s in libs.surfaces]
        surface = listed[0] if listed else libs.surfaces[0]
    if surface not in libs.surfaces:
        raise GaitError(
            f"gait library {name!r} has no library for surface {surface!r} ([sim] surface, "
            f"--surface); its surfaces: {', '.join(libs.surfaces)}"
        )
    return libs[surface]
