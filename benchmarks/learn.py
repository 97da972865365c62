"""Learning five Euler tours: from a recording (MCAP) and from the published raw tracking.

    python benchmarks/learn.py [--repeat 5]

- recorded: five synthetic tours (240 edges each, poses at 30 Hz, the bridge's statuses)
  written to a real MCAP file, learned with ``learn_recordings`` (read, segment, statistics,
  trial agreement); baseline: reading and decoding the same file's messages alone.
- raw: the five reference runs ``euler_tours/euler_N.npz`` (skipped when the reference data
  is absent) learned with ``learn_npz`` (state timing from the motion, the DP alignment
  against the candidate orders, three refinement passes); baseline: loading the five files.
- one tour of each robot: the four-limb ``euler_1.npz`` (240 edges, 30 frames/s) and the
  three-limb ``three_limb/euler_tours/black_mat/euler_1.npz`` (56 edges, 6 markers in any
  column order tracked frame by frame, the clock fitted to the motion), both learned alone,
  and the ratio three-limb / four-limb; then each three-limb surface's five tours.
Medians over ``--repeat`` runs, the ratio to the baseline and the load (``uptime``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.gaits.euler import tours  # noqa: E402
from agents.gaits.learn_command import learn_npz, learn_recordings  # noqa: E402
from agents.gaits.synthetic import random_edges, tour_messages  # noqa: E402
from agents.recorder.log_reader import read_messages  # noqa: E402
from agents.recorder.log_writer import LogWriter  # noqa: E402
from common.codec import decode_for_key  # noqa: E402

REFERENCE = Path(os.environ.get("TERRESORO_REFERENCE", ROOT.parent / "shared/data/reference"))


def median_time(fn, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def quiet(_text: str) -> None:
    pass


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores), median of {args.repeat} runs")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tours.mcap"
        msgs, _ = tour_messages(tours(5, seed=1), random_edges(1))
        log = LogWriter(path)
        for key, msg, when in msgs:
            log.write(key, msg.encode(), when)
        log.close()

        def decode_only():
            for m in read_messages(path):
                decode_for_key(m.key, m.payload)

        base, _ = median_time(decode_only, args.repeat)
        t, best = median_time(lambda: learn_recordings([path], say=quiet), args.repeat)
        print(f"recorded: {len(msgs)} messages, {path.stat().st_size / 1e6:.1f} MB")
        print(f"  learn five tours    {t * 1e3:8.1f} ms (fastest {best * 1e3:.1f})")
        print(f"  read + decode only  {base * 1e3:8.1f} ms   ratio {t / base:.2f}")
    files = sorted((REFERENCE / "euler_tours").glob("euler_*.npz"))
    if len(files) != 5:
        print(f"raw: skipped (no reference euler_tours at {REFERENCE})")
        return 0
    orders = REFERENCE / "euler_tours/state_orders.npz"

    def load_only():
        import numpy as np

        for f in files:
            with np.load(f) as d:
                d["all_pt"].sum()

    base, _ = median_time(load_only, args.repeat)
    t, best = median_time(lambda: learn_npz(files, orders, 2.426, say=quiet), args.repeat)
    print("raw: the five reference runs, 6 candidate orders")
    print(f"  learn five tours    {t * 1e3:8.1f} ms (fastest {best * 1e3:.1f})")
    print(f"  load the files      {base * 1e3:8.1f} ms   ratio {t / base:.1f}")
    return one_tour_each(files[0], orders, args.repeat)


def one_tour_each(four: Path, four_orders: Path, repeat: int) -> int:
    """One four-limb and one three-limb tour learned alone, and the three-limb surfaces."""
    from agents.gaits.marker_tours import learn_marker_tours
    from common.robot import load_robot

    three = REFERENCE / "three_limb/euler_tours"
    if not (three / "state_orders.npz").exists():
        print(f"three-limb: skipped (no reference three_limb at {REFERENCE})")
        return 0
    robot = load_robot("terresoro3")
    orders = three / "state_orders.npz"
    t4, _ = median_time(lambda: learn_npz([four], four_orders, 2.426, say=quiet), repeat)
    one = three / "black_mat/euler_1.npz"
    t3, _ = median_time(lambda: learn_marker_tours([one], orders, robot), repeat)
    print("one tour of each robot, learned alone")
    print(f"  four-limb {four.name:<22} {t4 * 1e3:8.1f} ms (240 edges)")
    print(
        f"  three-limb black_mat/{one.name:<12} {t3 * 1e3:8.1f} ms (56 edges)   ratio {t3 / t4:.2f}"
    )
    for s in ("black_mat", "whiteboard", "carpet"):
        files = sorted((three / s).glob("euler_*.npz"))
        t, _ = median_time(lambda f=files: learn_marker_tours(f, orders, robot), repeat)
        print(f"  three-limb {s:<10} five tours {t * 1e3:8.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
