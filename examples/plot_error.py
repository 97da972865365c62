"""Plot a recorded run's distance to goal and position error over time, to a PNG.

Needs only ``pip install mcap msgpack matplotlib``: a terresoro log is a plain MCAP file,
one channel per key, msgpack payloads. Record one with ``terresoro record -o run.mcap``
(``terresoro demo`` writes ``runs/<world>-seed<N>/run.mcap``), then:

    python examples/plot_error.py tests/data/supervisor_run.mcap -o error.png

The supervisor's status (``terresoro/<robot>/supervisor/status``, 5 Hz) carries both:
``distance_to_goal`` from the measured pose, ``position_error`` from the plan's prediction.
"""

import argparse
import sys

import matplotlib.pyplot as plt
import msgpack
from mcap.reader import make_reader


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("log", help="the MCAP log")
    parser.add_argument("-o", "--output", default="error.png", help="the figure (error.png)")
    parser.add_argument("--robot", default="r1", help="robot id (default r1)")
    args = parser.parse_args()
    key = f"terresoro/{args.robot}/supervisor/status"
    t, distance, error, modes = [], [], [], []
    with open(args.log, "rb") as f:
        for _schema, _channel, message in make_reader(f).iter_messages(topics=[key]):
            status = msgpack.unpackb(message.data)
            t.append(message.log_time / 1e9)  # ns since the epoch: when the recorder got it
            distance.append(status.get("distance_to_goal"))  # None (a gap) while unknown
            error.append(status.get("position_error"))
            modes.append(status["mode"])
    if not t:
        print(f"no {key} in {args.log}", file=sys.stderr)
        return 1
    t = [s - t[0] for s in t]
    fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
    nan = float("nan")
    ax.plot(t, [nan if d is None else d for d in distance], label="distance to goal")
    ax.plot(t, [nan if e is None else e for e in error], label="position error (vs plan)")
    ax.set(xlabel="time since the first status (s)", ylabel="m", title=args.log)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(args.output, dpi=100)
    last = next((d for d in reversed(distance) if d is not None), None)
    end = "" if last is None else f", {last:.3f} m from the goal"
    print(f"{len(t)} statuses over {t[-1]:.1f} s, last mode {modes[-1]}{end}; wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
