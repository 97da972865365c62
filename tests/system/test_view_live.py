"""`terresoro view` live, through a real router with the simulator and the camera agent:
an independent client of Foxglove's WebSocket protocol (npm @foxglove/ws-protocol, under
Node) sees the advertised channels, subscribes and decodes scene, image and pose messages
with Foxglove's published schemas; goals from the client reach the bus only with
--allow-goals; garbage and unknown channels are refused while the view keeps serving; a
client that stops reading does not slow the bus."""

from __future__ import annotations

import statistics
import subprocess
import time

import pytest
from support import (
    ROOT,
    RouterProcess,
    free_port,
    port_open,
    stop_processes,
    terresoro_cmd,
    wait_until,
)
from support.foxglove_node import NODE_DIR, client_events, require_node, run_node

from adapters.foxglove.model import channel_topics
from common.bus import Bus, BusConfig, TypedPublisher
from common.messages import Plan, PlanStep, Pose

pytestmark = pytest.mark.slow


def _start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        terresoro_cmd(*args), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def _view(router: RouterProcess, port: int, *extra: str) -> subprocess.Popen:
    proc = _start("view", "--connect", router.endpoint, "--port", str(port), *extra)
    wait_until(lambda: port_open(port) or proc.poll() is not None, 30, what=f"view on {port}")
    assert proc.poll() is None, proc.stdout.read()
    return proc


class Stack:
    def __init__(self):
        self.router = RouterProcess().start()
        self.port = free_port()
        self.view = _view(self.router, self.port, "--robots", "r1,r9", "--allow-goals")
        self.bus = Bus(BusConfig(mode="client", connect=[self.router.endpoint]), agent=None)
        self.sim = _start("sim", "--connect", self.router.endpoint, "--world", "world1",
                          "--speed", "10", "--publish-world")  # fmt: skip
        self.camera = _start("camera", "--connect", self.router.endpoint, "--source", "bus")
        poses = self.bus.subscribe("pose")
        wait_until(lambda: poses.get(timeout=0.2), 60, what="a pose from the camera agent")
        poses.close()
        self.url = f"ws://127.0.0.1:{self.port}"

    def client(self, *args: str, seconds: float = 3.0) -> list[dict]:
        res = run_node("view_client.mjs", self.url, "--seconds", str(seconds), *args, timeout=60)
        assert res.returncode == 0, res.stderr
        return client_events(res.stdout)

    def close(self) -> str:
        self.bus.close()
        stop_processes([self.camera, self.sim])
        stop_processes([self.view])
        out = self.view.stdout.read()
        self.router.stop()
        return out


@pytest.fixture(scope="module")
def stack():
    require_node()
    s = Stack()
    try:
        yield s
    finally:
        out = s.close()
        assert s.view.returncode == 0, out


def _messages(events, topic):
    return [e for e in events if e["event"] == "message" and e["topic"] == topic]


def test_client_sees_channels_and_decodes_scene_image_and_pose(stack):
    plan = Plan(plan_id=7, steps=[PlanStep("G", 2)], predicted=[[0.2, 0.3, 0], [0.23, 0.3, 0], [0.26, 0.31, 0]],
                goal=[0.75, 0.3], goal_radius=0.05)  # fmt: skip
    stack.bus.publisher("plan").put(plan)
    events = stack.client(seconds=3.0)
    advertised = {c["topic"]: c for e in events if e["event"] == "advertise" for c in e["channels"]}
    for robot in ("r1", "r9"):  # both robots' channels, with Foxglove's schema names
        for topic, schema in channel_topics(robot).items():
            assert advertised[topic]["schemaName"] == schema, topic
    messages = [e for e in events if e["event"] == "message"]
    assert messages and all(e["error"] == "" for e in messages), [
        e for e in messages if e["error"]
    ][:3]

    images = _messages(events, "/r1/camera/image")
    assert images and all(e["message"]["data"]["jpeg"] for e in images)
    assert len(images) <= 3 * 5 + 2  # bounded at 5 images a second
    assert _messages(events, "/r1/camera/annotations")
    pose = _messages(events, "/r1/pose")[-1]["message"]
    assert pose["frame_id"] == "world"
    assert (
        abs(pose["pose"]["position"]["x"] - 0.2) < 0.01
        and abs(pose["pose"]["position"]["y"] - 0.3) < 0.01
    )
    tf = _messages(events, "/r1/tf")[-1]["message"]["transforms"][0]
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "r1/base")
    world_ids = {
        ent["id"] for e in _messages(events, "/r1/scene/world") for ent in e["message"]["entities"]
    }
    assert {"world", "goal"} <= world_ids
    world = next(
        ent
        for e in _messages(events, "/r1/scene/world")
        for ent in e["message"]["entities"]
        if ent["id"] == "world"
    )
    assert len(world["cubes"]) == 1 + 3  # the floor and world1's three obstacles
    robot = _messages(events, "/r1/scene/robot")[-1]["message"]["entities"][0]
    assert robot["frame_id"] == "r1/base" and robot["frame_locked"]
    assert len(robot["cubes"]) == 4 and len(robot["cylinders"]) == 1  # four limbs, the hub
    drawn = _messages(events, "/r1/scene/plan")[-1]["message"]["entities"]
    line = next(ent for ent in drawn if ent["id"] == "plan")["lines"][0]["points"]
    assert [(p["x"], p["y"]) for p in line] == [(p[0], p[1]) for p in plan.predicted]
    info = _messages(events, "/r1/plan")[-1]["message"]
    assert info["plan_id"] == 7 and info["steps"] == [{"gait": "G", "cycles": 2}]  # fmt: skip


def test_goals_reach_the_bus_only_with_allow_goals(stack):
    goals = stack.bus.subscribe("goal")
    point = '{"header": {"frame_id": "world"}, "point": {"x": 1.25, "y": 0.6, "z": 0}}'
    events = stack.client("--subscribe", "none", "--goal", "/clicked_point", point, seconds=1.5)
    goal = wait_until(lambda: goals.get(timeout=0.2), 10, what="the client's goal on the bus")
    assert (goal.x, goal.y, goal.radius) == (1.25, 0.6, 0.05)  # world1's acceptance radius
    # A point in another frame is refused, with the reason sent to the client.
    other = point.replace('"world"', '"r1/base"')
    events = stack.client("--subscribe", "none", "--goal", "/clicked_point", other, seconds=1.5)
    assert any("frame 'r1/base'" in e.get("message", "") for e in events if e["event"] == "status")
    # Without --allow-goals: no publishing capability, and nothing reaches the bus.
    port = free_port()
    view = _view(stack.router, port, "--robots", "r1")
    try:
        res = run_node("view_client.mjs", f"ws://127.0.0.1:{port}", "--seconds", "1.5", "--subscribe",
                       "none", "--goal", "/clicked_point", point, timeout=60)  # fmt: skip
        events = client_events(res.stdout)
        info = next(e["info"] for e in events if e["event"] == "serverInfo")
        assert "clientPublish" not in info["capabilities"]
        assert any(e["event"] == "goal_sent" for e in events)
        assert goals.get(timeout=1.0) is None
    finally:
        stop_processes([view])
    goals.close()


def test_garbage_and_unknown_channels_are_refused_and_serving_goes_on(stack):
    events = stack.client("--subscribe", "none", "--garbage", seconds=1.5)
    statuses = [e["message"] for e in events if e["event"] == "status"]
    assert any("Unknown channel ID: 999999" in s for s in statuses), statuses
    assert any("Invalid message" in s for s in statuses), statuses
    assert any("'/no/such/topic' refused" in s for s in statuses), statuses
    assert stack.view.poll() is None
    # A malformed bus message is counted and dropped.
    junk = TypedPublisher(stack.bus.session, "terresoro/r9/pose", droppable=False)
    junk.put_bytes(b"\x93not-a-map")

    def status():
        (s,) = stack.bus.query("terresoro/r1/view/status")
        return s if s["malformed"] >= 1 else None

    s = wait_until(status, 10, what="the view to count the malformed pose")
    junk.close()
    assert s["refused"] >= 2 and "refused" in s["last_refusal"]
    assert s["shown"]["r1"]["pose"] > 0
    # The view still serves: a well-behaved client gets the robot's poses.
    events = stack.client("--subscribe", "/r1/pose", seconds=1.5)
    assert _messages(events, "/r1/pose")


def test_works_beside_replay_for_a_second_robot(stack):
    """A recorded closed-loop run replayed as robot r9 (while r1 is live): the view shows
    its world, its plans (the replaced one as abandoned), its limbs and its status."""
    log = ROOT / "tests" / "data" / "supervisor_run.mcap"
    replay = _start("replay", str(log), "--connect", stack.router.endpoint, "--rate", "4",
                    "--duration", "14", "--remap-robot", "r1=r9")  # fmt: skip
    try:
        events = stack.client(seconds=5.0)
    finally:
        stop_processes([replay])
    bad = [e for e in events if e["event"] == "message" and e["error"]]
    assert not bad, bad[:3]
    # (a plan may come twice: the latched channels are sent again when a client subscribes)
    plans = list(dict.fromkeys(e["message"]["plan_id"] for e in _messages(events, "/r9/plan")))
    assert plans[:2] == [1, 2], plans
    drawn = _messages(events, "/r9/scene/plan")[-1]["message"]["entities"]
    abandoned = next(ent for ent in drawn if ent["id"] == "abandoned")
    assert len(abandoned["lines"]) == len(plans) - 1
    world = [ent for e in _messages(events, "/r9/scene/world") for ent in e["message"]["entities"]]
    assert any(ent["id"] == "world" and len(ent["cubes"]) == 4 for ent in world)
    limbs = {
        tuple(round(c["size"]["x"], 3) for c in e["message"]["entities"][0]["cubes"])
        for e in _messages(events, "/r9/scene/robot")
    }
    assert len(limbs) > 2  # the limbs curl and relax as the gaits run
    modes = {e["message"]["mode"] for e in _messages(events, "/r9/supervisor/status")}
    assert "executing" in modes
    assert _messages(events, "/r9/tf") and _messages(events, "/r9/log")
    assert _messages(events, "/r1/pose")  # the live robot goes on meanwhile


def _bus_latency(bus: Bus, n: int = 200, rate: float = 200.0) -> list[float]:
    """Publish ``n`` poses of robot r9 at ``rate`` Hz; the bus latency (s) of each as a plain
    subscriber of the test sees it (all must arrive)."""
    got: list[float] = []
    sub = bus.subscribe_any(
        "terresoro/r9/pose", lambda item: got.append(time.time() - item[1].stamp)
    )
    pub = TypedPublisher(bus.session, "terresoro/r9/pose", droppable=False)
    time.sleep(0.2)  # let the subscription reach the router
    t0 = time.monotonic()
    for i in range(n):
        pub.put(Pose(x=0.5 + 0.001 * i, y=0.5, theta=0.0, stamp=time.time()))
        time.sleep(max(0.0, t0 + (i + 1) / rate - time.monotonic()))
    wait_until(lambda: len(got) >= n, 10, what=f"{n} poses on the bus")
    sub.close()
    pub.close()
    return got


def test_a_client_that_stops_reading_does_not_slow_the_bus(stack):
    base = _bus_latency(stack.bus)
    stalled = subprocess.Popen(
        ["node", str(NODE_DIR / "view_client.mjs"), stack.url, "--seconds", "8", "--stall"],
        cwd=NODE_DIR, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        time.sleep(1.5)  # its socket buffers fill with images, truth and poses
        slow = _bus_latency(stack.bus)
        # Meanwhile the view goes on serving others.
        events = stack.client("--subscribe", "/r9/pose,/r1/pose", seconds=1.5)
        assert _messages(events, "/r1/pose")
    finally:
        stalled.kill()
        stalled.wait(10)

    def p99(v):
        return sorted(v)[int(0.99 * (len(v) - 1))]

    print(
        f"bus latency of 200 poses: p50 {statistics.median(base) * 1e3:.2f} ms, p99 "
        f"{p99(base) * 1e3:.2f} ms alone; p50 {statistics.median(slow) * 1e3:.2f} ms, p99 "
        f"{p99(slow) * 1e3:.2f} ms with a stalled Foxglove client"
    )
    assert len(slow) == len(base) == 200  # nothing lost
    assert p99(slow) < 5 * p99(base) + 0.010


def test_an_estop_and_its_release_lead_the_status_line_live(stack):
    """A press on estop and a release on estop/release (issue 23), seen by the live view:
    the status line drawn over the image says so (the log lines: tests/unit/test_view_estop.py)."""
    from common.keys import ESTOP_RELEASE
    from common.messages import Estop

    def shown(topic: str) -> int:
        replies = stack.bus.query("terresoro/r1/view/status", timeout=1.0)
        return replies[0]["shown"].get("r1", {}).get(topic, 0) if replies else 0

    def status_texts() -> list[str]:
        notes = _messages(stack.client(seconds=1.5), "/r1/camera/annotations")
        return [t["text"] for e in notes for t in e["message"]["texts"]]

    stack.bus.publisher("estop").put(Estop(reason="hand in the arena", source="test"))
    wait_until(lambda: shown("estop") >= 1, 20, what="the view took the press")
    assert any("ESTOP by test: hand in the arena" in t for t in status_texts())
    release = stack.bus.publisher(ESTOP_RELEASE)
    release.put(Estop(reason="", active=False, source="op"))
    wait_until(lambda: shown(ESTOP_RELEASE) >= 1, 20, what="the view took the release")
    assert any("estop released by op" in t for t in status_texts())
