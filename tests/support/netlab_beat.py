"""A heartbeat of the bus alone, for the fault tests: ``netlab_beat.py ENDPOINT NAME``.

Publishes ``terresoro/r1/beat/NAME`` at 20 Hz (a msgpack map with ``stamp``, ``seq`` and
``source``, reliable, congestion control BLOCK, as the project's control topics) through
the project's own Zenoh configuration (:func:`common.zenoh_session.zenoh_config`). Nothing but the
bus stands between it and a probe on another host, so a silence of the beat is the bus's
(a stalled router or link), while a silence of an agent's topic may also be the agent's
(busy re-planning, waiting for a frame) — the fault test prints and bounds both.
"""

from __future__ import annotations

import sys
import time

import msgpack
import zenoh

from common.zenoh_session import BusConfig, open_session


def main() -> None:
    endpoints, name = sys.argv[1].split(","), sys.argv[2]
    with open_session(BusConfig(connect=endpoints, wait=True, host=name)) as session:
        pub = session.declare_publisher(
            f"terresoro/r1/beat/{name}",
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
            priority=zenoh.Priority.DATA,
        )
        print("beat ready", flush=True)
        seq = 0
        while True:
            pub.put(msgpack.packb({"stamp": time.time(), "seq": seq, "source": name}))
            seq += 1
            time.sleep(0.05)


if __name__ == "__main__":
    main()
