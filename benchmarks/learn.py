"""Learning five Euler tours: from a recording (MCAP) and from the published raw tracking.

    python benchmarks/learn.py [--repeat 5]

- recorded: five synthetic tours (240 edges each, poses at 30 Hz, the bridge's statuses)
  written to a real MCAP file, learned with ``learn_recordings`` (read, segment, statistics,
  trial agreement); baseline: reading and decoding the same file's messages alone.
- raw: the five reference runs ``euler_tours/euler_N.npz`` (skipped when the reference data
  is absent) learned with ``learn_npz`` (state timing from the motion, the DP alignment
  against the candidate orders, three refinement passes); baseline: loading the five files.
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
