"""A healthy host's view of the bus, for the fault tests: ``netlab_probe.py ENDPOINT TOPIC...``.

Subscribes to each topic of robot r1 with plain zenoh + msgpack and prints one line per
sample: ``S <topic> <receive time> <stamp> <extra>`` (extra: the supervisor's mode, the
gait status kind), so the test can find silences, latencies and mode changes afterwards.
``$TERRESORO_PROBE_CONFIG`` names a Zenoh JSON5 file to start from (TLS settings).
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time

import msgpack
import zenoh


def main() -> None:
    endpoints, topics = sys.argv[1].split(","), sys.argv[2:]
    extra = os.environ.get("TERRESORO_PROBE_CONFIG")  # e.g. TLS settings, as a JSON5 file
    conf = zenoh.Config.from_file(extra) if extra else zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps(endpoints))
    conf.insert_json5("connect/timeout_ms", "-1")
    conf.insert_json5("scouting/multicast/enabled", "false")
    lock = threading.Lock()
    out = sys.stdout

    def on(topic: str):
        def handler(sample: zenoh.Sample) -> None:
            now = time.time()
            try:
                m = msgpack.unpackb(sample.payload.to_bytes())
            except Exception:
                return
            extra = m.get("mode") or m.get("kind") or ""
            with lock:
                out.write(f"S {topic} {now:.4f} {m.get('stamp', 0.0):.4f} {extra}\n")
                out.flush()

        return handler

    with zenoh.open(conf) as session:
        subs = [session.declare_subscriber(f"terresoro/r1/{t}", on(t)) for t in topics]
        print("probe ready", flush=True)
        while True:
            time.sleep(1)
        del subs


if __name__ == "__main__":
    main()
