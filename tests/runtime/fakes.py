"""Test doubles for the runtime: real plans built small, a unicycle, boxes a LIDAR can see, and a
tiny in-process world that drives `RobotRuntime`s the way the simulator and the ROS nodes will
(poses every step, clouds 0.3 s old at 10 Hz, sync and state messages delivered in process,
optionally each lost at random).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from choreo_runtime.geometry import Pose, relative, wrap_angle
from choreo_runtime.plan import load_plan, seal_plan
from choreo_runtime.robot import RobotRuntime, StepOutput

from tests.runtime.plan_fixtures import (
    ExactPath,
    SpeedProfile,
    corner,
    single_leader_content,
    straight,
    trapezoid_speed,
)

HUSKY = {
    "model": "husky",
    "length": 0.99,
    "width": 0.67,
    "v_max": 1.0,
    "w_max": math.pi,
    "a_max": 1.0,
    "alpha_max": 2.0,
}


def make_plan(
    path: ExactPath,
    speed: SpeedProfile,
    duration_s: float,
    offsets: dict[str, Sequence[float]],
    robot: dict | None = None,
    events: list[dict] | None = None,
):
    """A loaded plan with one leader on `path` and every role at a fixed (ds, d) offset."""
    content = single_leader_content(path, speed, duration_s, offsets)
    if robot is not None:
        content["robots"] = {role: dict(robot) for role in offsets}
    if events is not None:
        content["events"] = events
    return load_plan(seal_plan(content))


def straight_plan(
    distance_m: float = 8.0,
    v_m_s: float = 0.7,
    rest_s: float = 1.0,
    offsets: dict[str, Sequence[float]] | None = None,
    **kw,
):
    """Rest for `rest_s`, then a trapezoid (a = 1 m/s²) over `distance_m` along +x."""
    duration = math.ceil((rest_s + distance_m / v_m_s + v_m_s + 3.0) * 10) / 10
    return make_plan(
        straight(),
        trapezoid_speed(distance_m, v_m_s, 1.0, rest_s),
        duration,
        offsets or {"R1": (0.5, 0.0)},
        **kw,
    )


def corner_plan(offsets: dict[str, Sequence[float]], v_m_s: float = 0.7, **kw):
    """A 90° left corner (radius 1.5 m with clothoid ramps) driven at `v_m_s`."""
    path = corner(radius_m=1.5, lead_m=3.0)
    distance = 3.0 + 1.0 + (math.pi / 2 - 1.0 / 1.5) * 1.5 + 1.0 + 4.0
    duration = math.ceil((1.0 + distance / v_m_s + v_m_s + 3.0) * 10) / 10
    return make_plan(path, trapezoid_speed(distance, v_m_s, 1.0, 1.0), duration, offsets, **kw)


@dataclass
class Unicycle:
    """A unicycle: executes (v, ω) exactly over each interval (exact arc integration), or, with
    `lag_s` > 0, through a first-order actuator lag of that time constant."""

    x: float
    y: float
    theta: float
    lag_s: float = 0.0
    v: float = 0.0
    w: float = 0.0

    @property
    def pose(self) -> Pose:
        return (self.x, self.y, self.theta)

    def drive(self, v: float, w: float, dt: float) -> None:
        if self.lag_s <= 0.0:
            self.v, self.w = v, w
            self._arc(v, w, dt)
            return
        n = 10
        h = dt / n
        keep = math.exp(-h / self.lag_s)
        for _ in range(n):
            self.v = v + (self.v - v) * keep
            self.w = w + (self.w - w) * keep
            self._arc(self.v, self.w, h)

    def _arc(self, v: float, w: float, dt: float) -> None:
        if abs(w) < 1e-9:
            self.x += v * dt * math.cos(self.theta)
            self.y += v * dt * math.sin(self.theta)
        else:
            th1 = self.theta + w * dt
            self.x += v / w * (math.sin(th1) - math.sin(self.theta))
            self.y -= v / w * (math.cos(th1) - math.cos(self.theta))
            self.theta = th1
        self.theta = wrap_angle(self.theta)


@dataclass(frozen=True)
class Box:
    """An upright box (an obstacle, or a robot's body) in the world frame."""

    pose: Pose
    length_m: float
    width_m: float


def box_outline(
    box: Box, spacing_m: float = 0.03, heights_m: Sequence[float] = (0.2, 0.5, 0.9)
) -> np.ndarray:
    """World points (K, 3) on the box's sides at a few heights, as a LIDAR would see them."""
    hl, hw = 0.5 * box.length_m, 0.5 * box.width_m
    nl = max(2, round(box.length_m / spacing_m) + 1)
    nw = max(2, round(box.width_m / spacing_m) + 1)
    u = np.linspace(-hl, hl, nl)
    v = np.linspace(-hw, hw, nw)
    local = np.concatenate(
        [
            np.stack([u, np.full_like(u, hw)], 1),
            np.stack([u, np.full_like(u, -hw)], 1),
            np.stack([np.full_like(v, hl), v], 1),
            np.stack([np.full_like(v, -hl), v], 1),
        ]
    )
    x, y, th = box.pose
    c, s = math.cos(th), math.sin(th)
    wx = x + c * local[:, 0] - s * local[:, 1]
    wy = y + s * local[:, 0] + c * local[:, 1]
    layers = [np.stack([wx, wy, np.full_like(wx, h)], 1) for h in heights_m]
    return np.concatenate(layers)


def to_base_link(pose: Pose, world_xyz: np.ndarray) -> np.ndarray:
    """World points (K, 3) expressed in base_link at `pose`, as float32."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    dx = world_xyz[:, 0] - x
    dy = world_xyz[:, 1] - y
    out = np.empty_like(world_xyz, dtype=np.float32)
    out[:, 0] = c * dx + s * dy
    out[:, 1] = -s * dx + c * dy
    out[:, 2] = world_xyz[:, 2]
    return out


def floor_and_ceiling(pose: Pose, n: int = 400) -> np.ndarray:
    """Points a real LIDAR returns that are no obstacle: floor just around the robot (slightly
    raised, as the thesis describes) and a ceiling at 2.5 m."""
    rng = np.random.default_rng(0)
    xy = rng.uniform(-3.0, 3.0, (n, 2))
    floor = np.column_stack([xy, rng.uniform(0.0, 0.08, n)])
    ceiling = np.column_stack([xy, np.full(n, 2.5)])
    out = np.concatenate([floor, ceiling])
    out[:, 0] += pose[0]
    out[:, 1] += pose[1]
    return out


@dataclass
class SimRobot:
    """One robot of the `World`: its runtime, its body and what it did."""

    runtime: RobotRuntime
    body: Unicycle
    outputs: list[StepOutput] = field(default_factory=list)
    poses: list[tuple[float, Pose]] = field(default_factory=list)
    lidar: bool = True
    pose_offset: Pose = (0.0, 0.0, 0.0)


class World:
    """A deterministic little world: robots on unicycles, boxes, a LIDAR with latency.

    Each `tick`: every robot gets its pose; every `lidar_period_s` a scan is taken of the boxes
    and the other robots' bodies, delivered `lidar_latency_s` later with its stamp; then every
    runtime steps, its command drives its unicycle over the period, and sync and state
    messages reach every other robot at once.
    """

    def __init__(
        self,
        period_s: float = 0.1,
        lidar_period_s: float = 0.1,
        lidar_latency_s: float = 0.3,
        actuator_lag_s: float = 0.0,
        message_loss: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.t = 0.0
        self.message_loss = message_loss
        """Chance that one message does not reach one recipient (sync and state alike)."""
        self._random = random.Random(seed)
        self.actuator_lag_s = actuator_lag_s
        self.period_s = period_s
        self.lidar_period_s = lidar_period_s
        self.lidar_latency_s = lidar_latency_s
        self.robots: dict[str, SimRobot] = {}
        self.boxes: list[Box] = []
        self.scripts: dict[str, Callable[[float], Pose]] = {}
        """role -> pose at world time t: that robot's body ignores its commands."""
        self._scans: list[tuple[float, str, float, np.ndarray]] = []  # (due, role, stamp, pts)
        self._next_scan = 0.0

    def add(self, runtime: RobotRuntime, pose: Pose) -> SimRobot:
        robot = SimRobot(runtime, Unicycle(*pose, lag_s=self.actuator_lag_s))
        self.robots[runtime.role] = robot
        return robot

    def body(self, role: str) -> Box:
        robot = self.robots[role]
        spec = robot.runtime.spec
        return Box(robot.body.pose, spec.length_m, spec.width_m)

    def _scan(self) -> None:
        for role, robot in self.robots.items():
            pose = robot.body.pose
            parts = [box_outline(b) for b in self.boxes]
            parts += [box_outline(self.body(other)) for other in self.robots if other != role]
            parts.append(floor_and_ceiling(pose))
            pts = to_base_link(pose, np.concatenate(parts))
            self._scans.append((self.t + self.lidar_latency_s, role, self.t, pts))

    def tick(self) -> None:
        t = self.t
        for role, script in self.scripts.items():
            body = self.robots[role].body
            body.x, body.y, body.theta = script(t)
        for robot in self.robots.values():
            robot.runtime.on_pose(t, *robot.body.pose)
            robot.poses.append((t, robot.body.pose))
        if t + 1e-9 >= self._next_scan:
            self._scan()
            self._next_scan += self.lidar_period_s
        due = [s for s in self._scans if s[0] <= t + 1e-9]
        self._scans = [s for s in self._scans if s[0] > t + 1e-9]
        for _, role, stamp, pts in due:
            if self.robots[role].lidar:
                self.robots[role].runtime.on_cloud(t, stamp, pts)
        outs = {}
        for role, robot in self.robots.items():
            out = robot.runtime.step(t)
            robot.outputs.append(out)
            outs[role] = out
        for role, out in outs.items():
            for other, robot in self.robots.items():
                if other == role:
                    continue
                if out.sync_message is not None and self._delivered():
                    robot.runtime.on_sync_message(t, out.sync_message)
                if out.state is not None and self._delivered():
                    robot.runtime.on_teammate_state(out.state)
        for role, robot in self.robots.items():
            cmd = outs[role].command
            robot.body.drive(cmd.v_m_s, cmd.omega_rad_s, self.period_s)
        self.t = round(t + self.period_s, 9)

    def _delivered(self) -> bool:
        return self.message_loss <= 0.0 or self._random.random() >= self.message_loss

    def run_until(self, t_end: float) -> None:
        while self.t < t_end - 1e-9:
            self.tick()

    def run_until_started(self, limit_s: float = 20.0) -> None:
        while not all(r.runtime.started for r in self.robots.values()):
            if self.t > limit_s:
                raise AssertionError(
                    "robots did not start: "
                    + "; ".join(
                        f"{role}: {r.runtime.sync.status}" for role, r in self.robots.items()
                    )
                )
            self.tick()


def slot_error(runtime: RobotRuntime, t: float, pose: Pose) -> tuple[float, float]:
    """(position error m, heading error rad) of `pose` from the runtime's slot at robot time t."""
    pt = runtime.plan_time(t)
    assert pt is not None
    slot = runtime.slot_world(pt)
    assert slot is not None
    dx, dy, dth = relative(slot, pose)
    return math.hypot(dx, dy), abs(dth)
