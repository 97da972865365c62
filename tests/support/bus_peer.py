"""A small bus program the bus tests run as separate processes.

python tests/bus_peer.py ENDPOINT publish-poses N       # N poses, 20 ms apart
python tests/bus_peer.py ENDPOINT publish-forever       # a pose every 20 ms until killed
python tests/bus_peer.py ENDPOINT subscribe N           # print N decoded poses as JSON
python tests/bus_peer.py ENDPOINT alive NAME            # hold a liveliness token
python tests/bus_peer.py ENDPOINT plain-subscribe N     # zenoh + msgpack only
"""

import json
import sys
import time


def main() -> int:
    endpoint, mode = sys.argv[1], sys.argv[2]
    if mode == "plain-subscribe":
        # What a user's ad hoc script looks like: only zenoh and msgpack.
        import msgpack
        import zenoh

        n = int(sys.argv[3])
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        got = []
        with zenoh.open(conf) as s:
            sub = s.declare_subscriber("terresoro/r1/pose")
            print("ready", flush=True)
            for sample in sub:
                d = msgpack.unpackb(sample.payload.to_bytes())
                print(json.dumps({"x": d["x"], "seq": d["seq"]}), flush=True)
                got.append(d)
                if len(got) >= n:
                    break
        return 0

    from common.bus import Bus, BusConfig
    from common.lifecycle import install_stop_handlers
    from common.messages import Pose

    cfg = BusConfig(connect=[endpoint], wait="--wait" in sys.argv)
    if mode == "alive":
        stop = install_stop_handlers()
        bus = Bus(cfg, agent=sys.argv[3])
        print("ready", flush=True)
        stop.wait()
        bus.close()
        print("closed", flush=True)
        return 0
    with Bus(cfg) as bus:
        if mode == "subscribe":
            n = int(sys.argv[3])
            sub = bus.subscribe("pose", queue=10000)
            print("ready", flush=True)
            for _ in range(n):
                msg = sub.get(timeout=30)
                if msg is None:
                    return 1
                print(json.dumps({"x": msg.x, "seq": msg.seq}), flush=True)
            return 0
        pub = bus.publisher("pose")
        if mode == "publish-poses":
            for i in range(int(sys.argv[3])):
                pub.put(Pose(x=float(i), y=0.0, theta=0.0))
                time.sleep(0.02)
            return 0
        if mode == "publish-forever":
            stop = install_stop_handlers()
            i = 0
            while not stop.wait(0.02):
                pub.put(Pose(x=float(i), y=0.0, theta=0.0))
                i += 1
            return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
