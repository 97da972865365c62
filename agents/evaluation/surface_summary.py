"""The surface arms' figures of one cell (issue 22, "Measured"), added to the
:func:`~agents.evaluation.summary.summarize` row of a ``--surfaces`` run: the collision-free
rate, the median gait cycles to the goal, the supervisor's surface switches and, where the
map is wrong, how many cycles the switch took after the hub entered the real surface."""

from __future__ import annotations

import math

import numpy as np

from agents.evaluation import intervals
from agents.evaluation.closed_loop import RunResult

__all__ = ["surface_figures", "SWITCH_TARGET"]

SWITCH_TARGET = 5  # cycles: the "switch within 5 cycles of entering the real surface"


def surface_figures(results: list[RunResult]) -> dict:
    """The cell's surface figures, each with its 95% interval where it has one:

    - ``collision_free``: runs with no collision (Wilson);
    - ``cycles_success_median``: median gait cycles over the successful runs
      (distribution-free interval, :func:`~agents.evaluation.intervals.median_interval`);
    - ``switches_mean``: switches of the confident surface per run (Student t);
      ``wrong_switches_per_100``: the switches to a surface under the hub neither at the
      start nor at the end of the cycle that made them, per 100 gait cycles of the cell;
    - ``wrong_map_entered``: runs whose hub stood where the map is wrong;
      ``switch_delays``: per such run the cycles to the switch (None: no switch);
      ``switch_delay_median`` over the runs that switched, ``switch_missed`` the others,
      ``switch_within_target`` the runs that switched within :data:`SWITCH_TARGET` cycles.
    """
    n = len(results)
    free = sum(r.collisions == 0 for r in results)
    cycles = [r.cycles for r in results if r.success]
    entered = [r for r in results if r.wrong_map_entry is not None]
    delays = [r.switch_delay for r in entered]
    got = [d for d in delays if d is not None]
    return {
        "collision_free": intervals.wilson(free, n)[0],
        "collision_free_ci": list(intervals.wilson(free, n)[1:]),
        "cycles_success_median": intervals.median_interval(cycles)[0],
        "cycles_success_median_ci": list(intervals.median_interval(cycles)[1:]),
        "switches_mean": intervals.mean_interval([r.surface_switches for r in results])[0],
        "switches_ci": list(intervals.mean_interval([r.surface_switches for r in results])[1:]),
        "switches_max": max((r.surface_switches for r in results), default=0),
        "wrong_switches_per_100": (
            100.0 * sum(r.wrong_switches for r in results) / max(1, sum(r.cycles for r in results))
        ),
        "wrong_map_entered": len(entered),
        "switch_delays": delays,
        "switch_delay_median": float(np.median(got)) if got else math.nan,
        "switch_delay_max": max(got) if got else None,
        "switch_missed": len(delays) - len(got),
        "switch_within_target": sum(d <= SWITCH_TARGET for d in got),
    }
