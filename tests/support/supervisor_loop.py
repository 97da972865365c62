"""An in-process closed loop for the supervisor's tests: a robot that moves by the library's
gaits with a bias, and a loop that feeds the supervisor its poses and statuses."""

from __future__ import annotations

import numpy as np

from common import messages, se2
from common.gaits import load_library

LIB = load_library("published")

__all__ = ["SimRobot", "loop", "run", "kinds"]


class SimRobot:
    """A robot whose gaits differ from the library: biased means, sampled per cycle."""

    def __init__(self, start, rng, scale=1.0, dtheta_bias=0.0, noise=1.0, pose_noise=0.001):
        self.g = np.asarray(start, dtype=float)
        self.rng = rng
        self.pose_noise = pose_noise
        self.noise = noise
        self.means = {}
        for gait in LIB:
            m = gait.mean.copy()
            m[:2] *= scale
            m[2] += dtheta_bias
            self.means[gait.name] = m

    def cycle(self, gait: str) -> None:
        cov = LIB[gait].cov * self.noise**2
        d = self.rng.multivariate_normal(self.means[gait], cov) if self.noise else self.means[gait]
        self.g = se2.compose(self.g, d)

    def measure(self) -> messages.Pose:
        n = self.rng.normal(0, self.pose_noise, 3) if self.pose_noise else np.zeros(3)
        return messages.Pose(x=self.g[0] + n[0], y=self.g[1] + n[1], theta=self.g[2] + n[2] * 5)


def loop(sup, step, max_cycles=2000, *, goal, start_pose, after_cycle=None):
    """The closed loop of ``sup`` to ``goal`` ``(x, y, radius)``, the bridge's part played
    here (its statuses): ``step(cmd)`` moves the robot one cycle of gait command ``cmd`` and
    returns its measured pose; ``start_pose`` is the pose before the first command;
    ``after_cycle(messages, t)`` sees what each cycle's status returned, and what it returns
    (messages of the supervisor's, e.g. of an ``on_world`` it called) joins the log. Returns
    every message the supervisor put out, in order."""
    t = 0.0
    log: list[messages.Message] = []
    log += sup.on_bridge_alive(True, t)
    log += sup.on_pose(start_pose, t)
    log += sup.set_goal(goal, t)
    queue = [m for m in log if isinstance(m, messages.GaitCommand)]
    cycles = 0
    while queue and cycles < max_cycles:
        cmd = queue.pop(0)
        period = cmd.state_duration * len(cmd.states)

        def status(kind, c, done=False, cmd=cmd):
            return messages.GaitStatus(
                gait=cmd.gait, cycle=c, state=cmd.states[-1] if c else 0, done=done,
                kind=kind, cycles=cmd.cycles, command_id=cmd.command_id,
            )  # fmt: skip

        out = sup.on_gait_status(status("accepted", 0), t)
        for c in range(1, cmd.cycles + 1):
            pose = step(cmd)
            cycles += 1
            t += period
            out += sup.on_pose(pose, t)
            last = c == cmd.cycles
            got = sup.on_gait_status(status("done" if last else "cycle", c, last), t)
            out += got
            if after_cycle is not None:
                out += after_cycle(got, t) or []
        out += sup.tick(t)
        log += out
        queue += [m for m in out if isinstance(m, messages.GaitCommand)]
    return log


def run(sup, robot, world, max_cycles=2000):
    """Drive the supervisor with the robot (:func:`loop`); returns the log and the cycles
    that ended inside an obstacle."""
    collisions = 0

    def step(cmd):
        nonlocal collisions
        robot.cycle(cmd.gait)
        if world.in_obstacle(robot.g[0], robot.g[1]):
            collisions += 1
        return robot.measure()

    goal = (world.goal[0], world.goal[1], world.goal_radius)
    log = loop(sup, step, max_cycles, goal=goal, start_pose=robot.measure())
    return log, collisions


def kinds(log, cls):
    return [m for m in log if isinstance(m, cls)]
