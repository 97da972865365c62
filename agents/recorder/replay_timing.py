"""What a replay's late messages were made of (``terresoro replay --timing-file``).

Each scheduled message has four monotonic times (``Replayer.detail``): ``due``, ``woke``
(when the sleep before it returned; 0 when it did not sleep), ``put_start`` and
``put_end``; its lateness is ``put_end - due``. A late message is put in one class, the
first that explains most of its lateness:

- ``gc``: a garbage collection ran between its wake-up and the end of its put;
- ``put``: the publish call itself took most of it (a blocking put);
- ``wake``: the sleep returned after the due time (the scheduler woke the thread late);
- ``spin``: it woke in time but the put started late (preempted while spinning, or the
  GIL held by another thread).

With the thread's schedstat (``Replayer.sched``), each of the latest late messages also
says how long the thread was on a CPU and waiting runnable for one since the put before:
lateness that is neither was spent asleep past the due time.

With the thread's voluntary switches before and after each put (``Replayer.switches``),
each says whether the thread blocked on anything besides its one timed sleep: before the
put (``blocked``: the GIL held by another thread of the process, the only other lock on
that path) or inside it (``put_blocked``). A thread that waits for the GIL sleeps on a
futex, which counts as a voluntary switch; one the kernel or the hypervisor wakes late
does not. This is how the GIL hypothesis is tested rather than assumed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["CAUSES", "explain", "write_timing_file"]

CAUSES = ("gc", "put", "wake", "spin")


def _cause(due, woke, put_start, put_end, gc_pauses) -> str:
    late = put_end - due
    begin = woke or due
    if any(s < put_end and e > begin for s, e, _g in gc_pauses):
        return "gc"
    if put_end - put_start >= 0.5 * late:
        return "put"
    if woke and woke - due >= 0.5 * late:
        return "wake"
    return "spin"


def _blocks(switches, slept, i: int) -> list[int]:
    """[blocks before the put beyond the sleep, blocks inside the put] of message ``i``."""
    if not switches or i == 0 or i >= len(switches):
        return []
    before = switches[i][0] - switches[i - 1][1] - (1 if slept[i] else 0)
    return [int(max(0, before)), int(switches[i][1] - switches[i][0])]


def _block_figures(switches, slept, late, threshold: float) -> dict:
    """How many messages (and late ones) blocked besides their sleep, before or in the put."""
    if not switches or len(switches) != len(late):
        return {}
    rows = np.array([_blocks(switches, slept, i) or [0, 0] for i in range(len(late))])
    before, in_put = rows[:, 0] > 0, rows[:, 1] > 0
    is_late = late > threshold
    return {
        "blocked": int(before.sum()),  # messages that blocked before their put (the GIL)
        "blocked_late": int((before & is_late).sum()),
        "blocked_max_late": float(late[before].max()) if before.any() else 0.0,
        "put_blocked": int(in_put.sum()),
        "put_blocked_late": int((in_put & is_late).sum()),
        # the same split for each of late_ones, in its order
        "late_blocks": [
            rows[i].tolist() for i in sorted(np.flatnonzero(is_late), key=lambda i: -late[i])[:100]
        ],
    }


def explain(detail, gc_pauses, threshold: float = 0.5e-3, sched=None, switches=None) -> dict:
    """Lateness figures and causes (seconds) of the messages later than ``threshold``.

    Returns ``count``, ``p50``, ``p99``, ``max``; ``late`` (how many past the threshold)
    and ``causes`` (how many of them each class explains); ``worst``: the latest message's
    lateness split into ``wake`` (sleep overshoot past due), ``spin`` (due or wake-up to the
    put's start), ``put`` (the call) and its class; ``put_max``, ``wake_overshoot_max``
    (the latest any sleep returned, relative to its due time), ``gc_max`` (the longest
    collection) and ``gc_count``.
    """
    if not detail:
        return {"count": 0}
    a = np.asarray(detail, dtype=float)
    due, woke, put_start, put_end = a.T
    late = put_end - due
    slept = woke > 0
    causes = dict.fromkeys(CAUSES, 0)
    for i in np.flatnonzero(late > threshold):
        causes[_cause(*a[i], gc_pauses)] += 1
    i = int(np.argmax(late))
    d, w, ps, pe = a[i]
    worst = {
        "due": float(d),  # monotonic s: CLOCK_MONOTONIC is the machine's, not the process's
        "late": float(pe - d),
        "wake": float(max(0.0, w - d)) if w else 0.0,
        "spin": float(ps - max(d, w)),
        "put": float(pe - ps),
        "cause": _cause(d, w, ps, pe, gc_pauses),
    }
    gc_len = [e - s for s, e, _g in gc_pauses]
    return {
        "count": int(a.shape[0]),
        "p50": float(np.percentile(late, 50)),
        "p99": float(np.percentile(late, 99)),
        "max": float(late.max()),
        "threshold": threshold,
        "late": int((late > threshold).sum()),
        # (due, lateness, cause) of the latest 100 past the threshold: to set beside what
        # the machine did then (benchmarks/replay_timing.py: the hypervisor's steal)
        "late_ones": [
            [float(a[i, 0]), float(late[i]), _cause(*a[i], gc_pauses), *_between(sched, i)]
            for i in sorted(np.flatnonzero(late > threshold), key=lambda i: -late[i])[:100]
        ],
        "causes": causes,
        "worst": worst,
        "put_max": float((put_end - put_start).max()),
        "put_p99": float(np.percentile(put_end - put_start, 99)),
        "wake_overshoot_max": float((woke[slept] - due[slept]).max()) if slept.any() else 0.0,
        "gc_max": float(max(gc_len, default=0.0)),
        "gc_count": len(gc_len),
        **_block_figures(switches, slept, late, threshold),
    }


def _between(sched, i: int) -> list[float]:
    """Seconds the thread spent on a CPU and waiting runnable for one between the put before
    message ``i`` and its own (``Replayer.sched``); [] without them."""
    if not sched or i == 0 or i >= len(sched):
        return []
    (c0, w0), (c1, w1) = sched[i - 1], sched[i]
    return [(c1 - c0) * 1e-9, (w1 - w0) * 1e-9]


def write_timing_file(
    path: str | Path, detail, gc_pauses, extra: dict | None = None, sched=None, switches=None
) -> dict:
    """Write :func:`explain`'s figures (and ``extra``) as JSON to ``path``; return them.
    ``sched``: the thread's schedstat after each put (``Replayer.sched``): each late message
    then says how long the thread was on a CPU and waiting for one since the previous put;
    ``switches`` (``Replayer.switches``): whether it blocked besides its sleep."""
    out = {**explain(detail, gc_pauses, sched=sched, switches=switches), **(extra or {})}
    Path(path).write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    return out
