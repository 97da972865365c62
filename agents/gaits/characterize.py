"""``terresoro gaits characterize``: measure one gait through the bus, write it to a library.

Paper, Sec. "Gait Library": each gait is run for 120 cycles and its mean locomotion, spread
and twist are taken from the tracked poses. Here the gait runs through the real chain: gait
commands (chunks of ``--chunk`` cycles) to the actuator bridge, ``gait/status`` back from
it, hub poses from the camera (or ``sim/truth`` with ``--poses truth``).

Per cycle k the pose at the cycle's end is interpolated (SE(2) geodesic) from the pose
stream at the stamp of the bridge's ``cycle`` status, and the cycle's motion is
``g_{k-1}^-1 g_k`` in the body frame of its start. The library gets their mean mu, their
covariance Sigma (ddof = 1) and the period Q: the median time between cycle ends, on the
board's clock when it reports one (``board_millis``, the emulator's clock is time-scaled
like the sim), else the wall clock times ``--speed``. Chunk boundaries are left out (the
first cycle of a chunk includes the bridge's turnaround), so 120 cycles give slightly fewer
samples; the count is written as ``cycles_measured``.
"""

from __future__ import annotations

import bisect
import math
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from common import se2
from common.gaits import Gait, GaitLibrary, load_library

__all__ = ["PoseBuffer", "CycleMeter", "measured_gait", "characterize_main"]


class PoseBuffer:
    """Stamped poses; :meth:`at` interpolates between the two around a stamp."""

    def __init__(self, maxlen: int = 200000):
        self.stamps: list[float] = []
        self.poses: list[np.ndarray] = []
        self.maxlen = maxlen
        self._lock = threading.Lock()

    def add(self, stamp: float, pose) -> None:
        with self._lock:
            p = np.asarray(pose, dtype=float)
            if self.stamps and stamp <= self.stamps[-1]:
                if stamp == self.stamps[-1]:
                    self.poses[-1] = p
                return  # out of order: keep the stream monotonic
            self.stamps.append(float(stamp))
            self.poses.append(p)
            if len(self.stamps) > self.maxlen:
                del self.stamps[: self.maxlen // 2]
                del self.poses[: self.maxlen // 2]

    def latest_stamp(self) -> float:
        with self._lock:
            return self.stamps[-1] if self.stamps else -math.inf

    def at(self, stamp: float, max_gap: float = 1.0) -> np.ndarray | None:
        """Pose at ``stamp``, or None when no poses within ``max_gap`` s bracket it."""
        with self._lock:
            k = bisect.bisect_left(self.stamps, stamp)
            if k == 0 or k >= len(self.stamps):
                if k < len(self.stamps) and abs(self.stamps[k] - stamp) < 1e-9:
                    return self.poses[k].copy()
                return None
            t0, t1 = self.stamps[k - 1], self.stamps[k]
            if t1 - t0 > max_gap:
                return None
            a, b = self.poses[k - 1], self.poses[k]
        s = (stamp - t0) / (t1 - t0) if t1 > t0 else 0.0
        return se2.compose(a, se2.exp(se2.log(se2.between(a, b)) * s))


@dataclass
class CycleMeter:
    """Cycle-end poses and times -> per-cycle motions and the period."""

    # (chunk index, "start" | "end", clock s, pose)
    ends: list[tuple[int, str, float, np.ndarray]] = field(default_factory=list)

    def add(self, chunk: int, kind: str, clock: float, pose) -> None:
        self.ends.append((chunk, kind, clock, np.asarray(pose, dtype=float)))

    def _pairs(self):
        return [(a, b) for a, b in zip(self.ends, self.ends[1:], strict=False) if a[0] == b[0]]

    def motions(self) -> np.ndarray:
        """(n, 3) body-frame motion of every cycle (consecutive marks within a chunk)."""
        out = [se2.between(a[3], b[3]) for a, b in self._pairs()]
        return np.array(out).reshape(-1, 3)

    def period(self) -> float:
        """Median clock time between consecutive cycle ends within a chunk (s)."""
        d = [b[2] - a[2] for a, b in self._pairs() if a[1] == "end"]
        return float(np.median(d)) if d else float("nan")


def measured_gait(base: Gait, motions: np.ndarray, period: float, note: str) -> Gait:
    """``base`` with the measured mean, covariance, period and cycle count."""
    if len(motions) < 2:
        raise ValueError(f"gait {base.name}: need at least 2 measured cycles, got {len(motions)}")
    mean = motions.mean(axis=0)
    cov = np.cov(motions, rowvar=False, ddof=1)
    cov = 0.5 * (cov + cov.T)
    if not (math.isfinite(period) and period > 0):
        period = base.period
    g = Gait(
        name=base.name,
        role=base.role,
        states=base.states,
        period=float(period),
        mean=mean,
        cov=cov,
        label=base.label,
        cycles_measured=int(len(motions)),
        note=note,
    )
    g.validate()
    return g


def _bar(done: int, total: int, width: int = 30) -> str:
    n = int(round(width * done / max(total, 1)))
    return "[" + "#" * n + "." * (width - n) + f"] {done}/{total} cycles"


def characterize_main(args, cfg, stop: threading.Event | None = None) -> int:
    """The command: run the gait, measure it, write the library (1 when the run failed).
    ``stop``: a caller's stop event (``gaits discover``); by default Ctrl-C's."""
    try:
        return _characterize(args, cfg, stop)
    except RuntimeError as e:
        print(f"\nterresoro gaits characterize: {e}", file=sys.stderr)
        return 1


def _characterize(args, cfg, stop: threading.Event | None = None) -> int:
    from common.bus import Bus, BusConfig
    from common.lifecycle import install_stop_handlers

    library, base, out, record = _checked_options(args)
    stop = stop or install_stop_handlers()
    poses = PoseBuffer()
    meter = CycleMeter()
    recorder = None
    use_truth = getattr(args, "poses", "camera") == "truth"
    speed = float(getattr(args, "speed", 1.0) or 1.0)
    bus = Bus(BusConfig.from_section(cfg.bus), agent="characterize")
    try:
        if record:
            recorder = _recorder(record)
            _start_recording(recorder, bus, cfg, record)
        if use_truth:
            bus.subscribe(
                "sim/truth", lambda t: poses.add(t.stamp, (t.x, t.y, t.theta)), queue=10000
            )
        else:
            bus.subscribe("pose", lambda p: poses.add(p.stamp, (p.x, p.y, p.theta)), queue=10000)
        statuses = bus.subscribe("gait/status", queue=100000)
        cmd_pub = bus.publisher("gait/command")
        _wait_for_bridge_and_poses(bus, poses, stop)
        print(f"characterizing gait {base.name} ({base.label}) states {list(base.states)}")
        _run_cycles(args, base, cmd_pub, statuses, meter, poses, speed, stop)
        _save(library, base, meter, out, use_truth)
        return 0
    finally:
        bus.close()
        if recorder is not None:
            recorder.stop_all()


def _checked_options(args):
    """The library, the gait to measure, the file to write and the log to record (None:
    none), or a ValueError naming the bad option."""
    library: GaitLibrary = load_library(args.library)
    try:
        base = library[args.gait]
    except KeyError as e:
        raise ValueError(e.args[0]) from None
    out = args.out or library.path
    if not out:
        raise ValueError("no library file to write: give --out FILE")
    if args.cycles < 3:
        raise ValueError(f"--cycles must be at least 3, got {args.cycles}")
    if args.chunk < 2:
        raise ValueError(f"--chunk must be at least 2 cycles, got {args.chunk}")
    record = None if args.no_record else (args.record or f"runs/characterize-{base.name}.mcap")
    return library, base, out, record


def _recorder(record: str):
    """The process set that will run ``terresoro record`` into ``record``."""
    from pathlib import Path

    from common.processes import ProcessSet

    Path(record).parent.mkdir(parents=True, exist_ok=True)
    return ProcessSet(_log_dir(record))


def _start_recording(recorder, bus, cfg, record: str) -> None:
    """Start the recorder and wait (20 s at most) until it is alive on the bus."""
    from pathlib import Path

    argv = ["record", "-o", str(Path(record).resolve())]
    for ep in cfg.bus.connect:
        argv += ["--connect", ep]
    recorder.start("recorder", *argv)
    deadline = time.monotonic() + 20
    while not bus.is_alive("recorder"):
        if time.monotonic() > deadline or recorder.dead():
            raise RuntimeError(
                f"characterize: the recorder did not start:\n{recorder.children[0].tail()}"
            )
        time.sleep(0.1)
    print(f"recording the run to {record}")


def _wait_for_bridge_and_poses(bus, poses: PoseBuffer, stop: threading.Event) -> None:
    """Wait (30 s at most) for the actuator agent and the first pose."""
    deadline = time.monotonic() + 30
    while not stop.is_set() and not (bus.is_alive("actuator") and poses.stamps):
        if time.monotonic() > deadline:
            what = "the actuator agent" if not bus.is_alive("actuator") else "poses"
            raise RuntimeError(f"characterize: no {what} on the bus after 30 s")
        time.sleep(0.1)


def _run_cycles(args, base: Gait, cmd_pub, statuses, meter, poses, speed, stop) -> None:
    """Run ``args.cycles`` cycles of ``base`` in commands of ``args.chunk`` cycles, marking
    each cycle's start and end pose in ``meter`` from the bridge's statuses."""

    from common.progress import ProgressLine

    bar = ProgressLine()
    try:
        _cycles(args, base, cmd_pub, statuses, meter, poses, speed, stop, bar)
    finally:
        bar.end()


def _cycles(args, base: Gait, cmd_pub, statuses, meter, poses, speed, stop, bar) -> None:
    from common.messages import GaitCommand, GaitStatus, GaitStatusKind

    done_cycles, chunk = 0, 0
    t_start = time.monotonic()
    while done_cycles < args.cycles and not stop.is_set():
        n = min(args.chunk, args.cycles - done_cycles)
        cid = 100000 + chunk
        cmd_pub.put(
            GaitCommand(
                gait=base.name,
                states=list(base.states),
                cycles=n,
                command_id=cid,
                source="characterize",
            )
        )
        while not stop.is_set():
            if args.timeout and time.monotonic() - t_start > args.timeout:
                raise RuntimeError(f"characterize: timed out after {args.timeout:.0f} s")
            st: GaitStatus | None = statuses.get(timeout=0.2)
            if st is None or st.command_id != cid:
                continue
            if st.kind == GaitStatusKind.ERROR:
                raise RuntimeError(f"characterize: the bridge failed the command: {st.error}")
            # The first chunk starts from wherever the board was; later chunks start
            # at rest in the gait's last state, so their first cycle is a whole cycle.
            if st.kind == GaitStatusKind.ACCEPTED and chunk > 0:
                _mark(meter, poses, chunk, "start", st, speed, stop)
            elif st.kind == GaitStatusKind.CYCLE:
                _mark(meter, poses, chunk, "end", st, speed, stop)
                done_cycles += 1
                bar.show(_bar(done_cycles, args.cycles), done_cycles / max(args.cycles, 1))
            if st.done:
                break
        chunk += 1


def _save(library: GaitLibrary, base: Gait, meter, out, use_truth: bool) -> None:
    """Write the measured gait into the library file ``out`` and say what it measured."""
    motions = meter.motions()
    period = meter.period()
    gait = measured_gait(
        base,
        motions,
        period,
        note=f"measured by terresoro gaits characterize: {len(motions)} cycles, "
        f"poses from {'sim/truth' if use_truth else 'the camera'}",
    )
    library.with_gait(gait).save(out)
    sd = np.sqrt(np.diag(gait.cov))
    print(
        f"gait {gait.name}: per cycle dx {gait.mean[0] * 100:.3f} cm, dy "
        f"{gait.mean[1] * 100:.3f} cm, dtheta {gait.mean[2]:.4f} rad "
        f"(sd {sd[0] * 100:.3f} cm, {sd[1] * 100:.3f} cm, {sd[2]:.4f} rad), "
        f"period {gait.period:.3f} s, from {len(motions)} cycles; wrote {out}"
    )


def _mark(meter, poses, chunk, kind, st, speed, stop) -> None:
    # The pose stream lags the status a little: wait for a pose after the status stamp.
    deadline = time.monotonic() + 2.0
    while poses.latest_stamp() < st.stamp and time.monotonic() < deadline and not stop.is_set():
        time.sleep(0.005)
    p = poses.at(st.stamp)
    if p is None:
        return
    clock = st.board_millis / 1000.0 if st.board_millis >= 0 else st.stamp * speed
    meter.add(chunk, kind, clock, p)


def _log_dir(path: str):
    from pathlib import Path

    return Path(path).resolve().parent / "logs"
