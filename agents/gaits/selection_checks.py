"""The checks that follow the gait BILP, shared by ``gaits synthesize`` and ``gaits
discover``: the symmetry check (:mod:`agents.gaits.symmetry`: each gait derived by rotating
T1's limb bits against the best cycle for its direction) and the predictions cross-validated
over tours (:mod:`agents.gaits.holdout`: free of the selection's optimism).

Each prints what it did through ``say`` and returns what ``--json`` holds.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from agents.gaits.synthesis import Synthesis
from common.primitives import Primitives

__all__ = ["check_symmetry", "cross_validate", "format_cross_validation"]

Say = Callable[[str], None]


def check_symmetry(prims: Primitives, result: Synthesis, say: Say, force=()) -> list[dict]:
    """T2..TN derived by symmetry against the best cycle for their direction; replaced in
    ``result`` where they fall short as predicted (or are in ``force``). Returns one JSON
    entry per derived gait (none with a broken limb: every direction is solved already)."""
    from agents.gaits.symmetry import SHORTFALL, check_rotated

    if result.broken_limb:
        say("  symmetry: not checked (a broken limb: every direction solved from the data)")
        return []
    say(f"  symmetry: each rotated gait against the best cycle for its direction (replaced "
        f"below {SHORTFALL:.0%} of its speed)")  # fmt: skip
    reps = check_rotated(prims, result, force=tuple(force))
    for rep in reps:
        say("    " + rep.line())
    return [rep.to_json() for rep in reps]


def cross_validate(
    prims: Primitives, result: Synthesis, say: Say, symmetry: bool = True, bootstrap: bool = True
):
    """The library's gaits predicted from tours the selection did not see, in place
    (:func:`agents.gaits.holdout.apply_holdout`); each fold repeats the whole selection (the
    BILP, and the symmetry check when ``symmetry``); with ``bootstrap`` the optimism taken off
    is the selection's replayed on simulated tours (:mod:`agents.gaits.selection_bootstrap`),
    the folds' reported beside it. Returns the JSON document
    ``{"tours", "gaits": {label: {...}}}``, or None (with a line saying why) when the table
    has fewer than :data:`~agents.gaits.holdout.MIN_TRIALS` tours."""
    from agents.gaits.holdout import MIN_TRIALS, apply_holdout, holdout
    from agents.gaits.symmetry import check_rotated

    trials = 0 if prims.samples is None else prims.samples.shape[0]
    if trials < MIN_TRIALS:
        say(f"  cross-validation: skipped ({trials} tours; it needs {MIN_TRIALS})")
        return None
    say(f"  cross-validation over {trials} tours: select on {trials - 1}, predict the other")
    adjust = None
    if symmetry and not result.broken_limb:
        adjust = lambda train, r: check_rotated(train, r)  # noqa: E731
    held = holdout(prims, result, adjust=adjust)
    boot = None
    if bootstrap:
        from agents.gaits.selection_bootstrap import REPLICATES, bootstrap_optimism

        say(f"  the selection replayed on {REPLICATES} sets of {trials} simulated tours "
            "(its optimism where every fold picks the same cycle)")  # fmt: skip
        boot = bootstrap_optimism(prims, result, adjust=adjust)
    for line in apply_holdout(result, held, trials, boot=boot):
        say("    " + line)
    gaits = {}
    for label in result.labels:
        g = result.by_label(label)
        entry = {"states": list(g.states), "mean": [float(v) for v in g.mean],
                 "sd": [float(math.sqrt(v)) for v in np.asarray(g.predicted_var)],
                 "in_sample": None if g.in_sample is None else [float(v) for v in g.in_sample],
                 "corrected": g.in_sample is not None}  # fmt: skip
        if label in held:
            entry.update(held[label].to_json())
        if boot is not None and label in boot:
            entry["bootstrap"] = boot[label].to_json()
        gaits[label] = entry
    return {"tours": trials, "gaits": gaits}


def format_cross_validation(doc: dict) -> str:
    """The text table of :func:`cross_validate`'s document (cm, deg per cycle)."""
    head = (f"{'label':<5} {'states':<18} {'in-sample dx, dy cm, dth deg':>30} "
            f"{'debiased':>26} {'+- 1 sd':>22}")  # fmt: skip
    title = f"predictions cross-validated over {doc['tours']} tours"
    boot = [e["bootstrap"]["folds"] for e in doc["gaits"].values() if "bootstrap" in e]
    if boot:
        title += f", the optimism taken off bootstrapped over {boot[0]} replays"
    lines = [title, head, "-" * len(head)]

    def fmt(v) -> str:
        return f"({v[0] * 100:.2f}, {v[1] * 100:.2f}, {math.degrees(v[2]):.1f})"

    for label, e in doc["gaits"].items():
        ins = fmt(e["in_sample"]) if e["in_sample"] is not None else "(kept: derived)"
        lines.append(f"{label:<5} {' '.join(map(str, e['states'])):<18} {ins:>30} "
                     f"{fmt(e['mean']):>26} {fmt(e['sd']):>22}")  # fmt: skip
    return "\n".join(lines)
