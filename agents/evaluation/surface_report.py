"""The surface arms' table and the issue's targets (issue 22, "Measured"), from the rows of
a ``--surfaces`` evaluation (:func:`~agents.evaluation.sweep.cell_row`; rows read back from
JSON have None where a figure is NaN).

Targets, per world and noise, the ``aware`` arm against the others:

1. where ``one`` falls short (success under 95% or a run with a collision): ``aware``
   succeeds in at least 95% of the runs, none with a collision;
2. ``aware``'s median gait cycles (successful runs) within 10% of ``truth``'s (the ceiling);
3. on a world whose map is wrong: the switch to the floor's surface within
   :data:`~agents.evaluation.surface_summary.SWITCH_TARGET` cycles of the hub entering it
   (the median over the runs that entered; every run's count is shown).
"""

from __future__ import annotations

import math

from agents.evaluation.surface_summary import SWITCH_TARGET

__all__ = [
    "surface_markdown",
    "surface_table",
    "surface_targets",
    "SUCCESS_TARGET",
    "CYCLES_TARGET",
]

SUCCESS_TARGET = 0.95
CYCLES_TARGET = 1.10  # aware's median cycles at most this times truth's


def _f(v) -> float:
    return math.nan if v is None else float(v)


def _rate(r: dict, key: str) -> str:
    lo, hi = (_f(v) for v in r.get(f"{key}_ci") or (None, None))
    ci = f" [{lo:.0%}-{hi:.0%}]" if math.isfinite(lo) and math.isfinite(hi) else ""
    return f"{_f(r[key]):.0%}{ci}"


def _median(r: dict) -> str:
    m = _f(r.get("cycles_success_median"))
    if not math.isfinite(m):
        return "-"
    lo, hi = (_f(v) for v in r.get("cycles_success_median_ci") or (None, None))
    return f"{m:.0f} [{lo:.0f}-{hi:.0f}]" if math.isfinite(lo) else f"{m:.0f}"


def _switch(r: dict) -> str:
    n = r.get("wrong_map_entered") or 0
    if not n or r.get("arm") != "aware":
        return "-"
    med = _f(r.get("switch_delay_median"))
    got = n - (r.get("switch_missed") or 0)
    m = f"{med:.0f}" if math.isfinite(med) else "-"
    return (
        f"{m} ({r.get('switch_within_target', 0)}/{n} within {SWITCH_TARGET}, {got}/{n} switched)"
    )


def _wrong(r: dict) -> str:
    """Wrong switches per 100 cycles (aware only; "-" for a row made before they were
    counted)."""
    v = r.get("wrong_switches_per_100")
    return "-" if v is None or r.get("arm") != "aware" else f"{_f(v):.1f}"


def _rows(rows):
    return [r for r in rows if r.get("arm")]


def surface_markdown(rows: list[dict]) -> str:
    """The Markdown table: one line per world, noise and arm."""
    out = [
        "| world | noise | arm | runs | success [95%] | collision-free [95%] | median cycles "
        "[95%] | re-plans | switches | wrong switches / 100 cycles | switch after entering "
        "the real surface (cycles) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in _rows(rows):
        out.append(
            f"| {r['world']} | {_f(r['noise']):g} | {r['arm']} | {r['runs']} | "
            f"{_rate(r, 'success')} | {_rate(r, 'collision_free')} | {_median(r)} | "
            f"{_f(r['replans_mean']):.1f} | {_f(r['switches_mean']):.1f} | {_wrong(r)} | "
            f"{_switch(r)} |"
        )
    return "\n".join(out)


def surface_table(rows: list[dict]) -> str:
    """The same as plain text, for ``terresoro eval --surfaces``."""
    head = (
        f"{'world':<18} {'noise':>5} {'arm':<6} {'runs':>4} {'success':>15} "
        f"{'collision-free':>15} {'median cycles':>15} {'re-plans':>8} {'switches':>8}  "
        "switch after entering"
    )
    lines = [head, "-" * len(head)]
    for r in _rows(rows):
        lines.append(
            f"{r['world']:<18} {_f(r['noise']):>5g} {r['arm']:<6} {r['runs']:>4} "
            f"{_rate(r, 'success'):>15} {_rate(r, 'collision_free'):>15} {_median(r):>15} "
            f"{_f(r['replans_mean']):>8.1f} {_f(r['switches_mean']):>8.1f}  {_switch(r)}"
        )
    return "\n".join(lines)


def surface_targets(rows: list[dict]) -> list[str]:
    """One verdict line per world, noise and target (module doc), with the figures."""
    by = {(r["world"], _f(r["noise"]), r["arm"]): r for r in _rows(rows)}
    out = []
    for world, noise in dict.fromkeys((w, n) for w, n, _ in by):
        aware, one, truth = (by.get((world, noise, a)) for a in ("aware", "one", "truth"))
        if aware is None:
            continue
        where = f"{world} noise {noise:g}"
        if one is not None:
            out.append(f"{where}: {_success_verdict(aware, one)}")
        if truth is not None:
            out.append(f"{where}: {_cycles_verdict(aware, truth)}")
        if aware.get("wrong_map_entered"):
            out.append(f"{where}: {_switch_verdict(aware)}")
    return out


def _collided(r: dict) -> int:
    return int(r["runs_with_collision"])


def _success_verdict(aware: dict, one: dict) -> str:
    short = _f(one["success"]) < SUCCESS_TARGET or _collided(one) > 0
    got = (
        f"aware {_f(aware['success']):.0%} ({_collided(aware)} collided) vs one "
        f"{_f(one['success']):.0%} ({_collided(one)} collided)"
    )
    if not short:
        return f"success: one does not fall short; {got}"
    ok = _f(aware["success"]) >= SUCCESS_TARGET and _collided(aware) == 0
    if ok:
        return f"success >= 95%, no collision where one falls short: met; {got}"
    gap = SUCCESS_TARGET - _f(aware["success"])
    n = _collided(aware)
    miss = ", ".join(
        ([f"{gap:.0%} short"] if gap > 0 else [])
        + ([f"{n} run{'s' if n > 1 else ''} collided"] if n else [])
    )
    return f"success >= 95%, no collision where one falls short: NOT met ({miss}); {got}"


def _cycles_verdict(aware: dict, truth: dict) -> str:
    a, t = _f(aware.get("cycles_success_median")), _f(truth.get("cycles_success_median"))
    if not (math.isfinite(a) and math.isfinite(t) and t > 0):
        return "median cycles within 10% of truth: n/a (no successful run to compare)"
    ratio = a / t
    verdict = "met" if ratio <= CYCLES_TARGET else f"NOT met (+{ratio - 1:.0%})"
    return f"median cycles within 10% of truth: {verdict}; aware {a:.0f} vs truth {t:.0f} (x{ratio:.2f})"


def _switch_verdict(aware: dict) -> str:
    n = aware["wrong_map_entered"]
    med = _f(aware.get("switch_delay_median"))
    within = aware.get("switch_within_target", 0)
    missed = aware.get("switch_missed", 0)
    delays = [d for d in aware.get("switch_delays") or [] if d is not None]
    spread = f", {min(delays)}-{max(delays)}" if delays else ""
    if not math.isfinite(med):
        return f"switch within {SWITCH_TARGET} cycles of entering: NOT met (no switch in {n} runs)"
    verdict = "met" if med <= SWITCH_TARGET else f"NOT met (median {med - SWITCH_TARGET:g} over)"
    return (
        f"switch within {SWITCH_TARGET} cycles of entering: {verdict}; median {med:g} cycles"
        f"{spread}, {within}/{n} runs within {SWITCH_TARGET}, {missed} never switched"
    )
