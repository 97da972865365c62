"""A router process and a client bus: one message arrives decoded."""

from support import wait_until

from common.bus import Bus
from common.messages import Pose


def test_pose_arrives_through_router(bus_config):
    with Bus(bus_config) as a, Bus(bus_config) as b:
        sub = b.subscribe("pose")
        pub = a.publisher("pose")
        got = []

        def poll():
            pub.put(Pose(x=0.5, y=0.25, theta=0.1))
            m = sub.get(timeout=0.05)
            if m is not None:
                got.append(m)
            return got

        wait_until(poll, timeout=10, what="a pose through the router")
        assert got[0].x == 0.5 and got[0].y == 0.25 and got[0].seq >= 0
