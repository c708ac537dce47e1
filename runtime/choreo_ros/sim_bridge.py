"""The `sim_bridge` node: simulated robots that look like real ones to ROS (the thesis's sim2d).

Development and test tool, not robot code: it imports the toolchain's simulator
(`choreolang.sim` — unicycle kinematics, LIDAR ray casting, the world file), so it needs the
toolchain installed (Python ≥ 3.10). Every robot runs on one master under its name prefix and
gets exactly the interface a HUSKY or TRADR offers (thesis chapter 2):

* TF `<name>/map` → `<name>/map_fast` (10 Hz) → `<name>/base_link` (50 Hz). Each robot's map
  frame is the world frame (so a `plan_origin` is the world file's `start`), but the trees are
  not connected, as on real robots.
* `/<name>/points` and `/<name>/points_filtered`: the simulated LIDAR (walls, obstacles and the
  other robots; never its own body), 10 Hz, stamped when the scan was taken and published
  `latency_s` (0.3 s) later.
* `/<name>/nav/cmd_vel` and `/<name>/cmd_vel` (geometry_msgs/Twist): a command holds for
  0.25 s (the robots ignore streams slower than 10 Hz), and a live `cmd_vel` — the gamepad —
  wins over `nav/cmd_vel`.

With `~speed` > 0 the bridge owns time: it publishes /clock, `speed` times faster than real
time (every node must then run with /use_sim_time true); with `~speed` 0 it runs in real time
on the wall clock. If the machine cannot keep up, simulated time slows down rather than
jumping. Besides: `/sim/obstacles` (std_msgs/String, JSON list replacing the extra obstacles:
`{"name": .., "box": [x, y, yaw, length, width]}` or `{"name": .., "polygon": [[x, y], ..]}`,
optional "height", in the world frame) and `/sim/truth` (std_msgs/String, JSON, 10 Hz: true
poses, executed velocities and which input drove each robot).

Parameters (private): `plan` (places the robots on their start slots and gives their sizes),
`world` (file or named world; default the open floor), `robots` ("ROLE=NAME ..."; default
every role is its robot's name), `speed` (0), `physics_hz` (100), `start_time` (1.0 s, the
first /clock value: ROS reads time 0 as "no time yet").
"""

from __future__ import annotations

import json
import math
import threading
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import rospy
import tf2_ros
from choreo_runtime.plan import Plan
from geometry_msgs.msg import Twist
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from . import names as topics
from .formation_member import load, required_param
from .frames import transform_stamped
from .pointcloud import xyz_to_cloud

COMMAND_TIMEOUT_S = 0.25
"""A command older than this (simulated time) no longer drives the robot."""
FAST_TF_PERIOD_S = 0.02
SLOW_TF_PERIOD_S = 0.1
TRUTH_PERIOD_S = 0.1
MAX_LAG_WALL_S = 0.2
"""When the bridge falls this far behind its schedule, it slows simulated time instead."""


class BridgeError(ValueError):
    """A bridge set-up that cannot run (bad robots mapping, bad obstacle message)."""


def parse_robots(text: str, roles: Tuple[str, ...]) -> List[Tuple[str, str]]:
    """[(role, robot name)] from "R1=husky1 R2=tradr" (default: each role is its own name)."""
    if not text.strip():
        return [(role, role) for role in roles]
    pairs = []
    for item in text.replace(",", " ").split():
        role, sep, name = item.partition("=")
        if not sep or role not in roles:
            raise BridgeError(
                "robots: {!r} must be ROLE=NAME with a role of the plan ({})".format(
                    item, ", ".join(roles)
                )
            )
        pairs.append((role, topics.check_robot_name(name)))
    return pairs


def parse_obstacles(text: str) -> List[Tuple[str, np.ndarray, float]]:
    """[(name, polygon (P, 2), height)] from a /sim/obstacles message."""
    try:
        items = json.loads(text)
    except ValueError as exc:
        raise BridgeError("obstacles message is not JSON: {}".format(exc)) from None
    if not isinstance(items, list):
        raise BridgeError("obstacles message must be a JSON list")
    out = []
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise BridgeError("obstacles[{}] must be an object".format(i))
        name = str(item.get("name", "obstacle{}".format(i)))
        height = float(item.get("height", 1.0))
        try:
            if "box" in item:
                x, y, yaw, length, width = (float(v) for v in item["box"])
                hl, hw = 0.5 * length, 0.5 * width
                c, s = math.cos(yaw), math.sin(yaw)
                corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
                polygon = np.array([(x + c * u - s * v, y + s * u + c * v) for u, v in corners])
            else:
                polygon = np.array(item["polygon"], dtype=float).reshape(-1, 2)
        except (KeyError, TypeError, ValueError):
            raise BridgeError(
                'obstacles[{}] needs "box": [x, y, yaw, length, width] or "polygon": '
                "[[x, y], ...]".format(i)
            ) from None
        if len(polygon) < 3 or not np.all(np.isfinite(polygon)) or not math.isfinite(height):
            raise BridgeError("obstacles[{}] must be a finite polygon of ≥ 3 points".format(i))
        out.append((name, polygon, height))
    return out


class SimBridge:
    """The simulated world and its ROS interface (see the module docstring)."""

    def __init__(
        self,
        plan: Plan,
        world: Any,
        robots: List[Tuple[str, str]],
        speed: float,
        physics_hz: float,
        start_time_s: float,
    ) -> None:
        from choreolang.sim.engine import SimConfig, actuator_config, lidar_config
        from choreolang.sim.kinematics import Kinematics
        from choreolang.sim.world_state import WorldState

        self.plan = plan
        self.world = world
        self.roles = [role for role, _ in robots]
        self.names = [topics.RobotNames(name, role) for role, name in robots]
        self.speed = speed
        self.dt_s = 1.0 / physics_hz
        self.world_state = WorldState(world, plan.roles)
        self.lidar = lidar_config(world)
        specs = [plan.robots[role] for role in self.roles]
        self.lengths = np.array([s.length_m for s in specs])
        self.widths = np.array([s.width_m for s in specs])
        self.heights = np.full(len(specs), SimConfig().robot_height_m)
        starts = [world.to_world(*s.start_pose) for s in specs]
        self.body = Kinematics(starts, actuator_config(world), np.random.default_rng(0))
        self.static_segments = self.world_state.static_segments(self.world_state.present(0.0))
        self._lock = threading.Lock()
        self._extra: Any = None  # Segments of the obstacles from /sim/obstacles
        self._extra_names: List[str] = []
        # Per robot: input -> (arrival, v, omega).
        self._inputs: List[Dict[str, Tuple[float, float, float]]] = [{} for _ in robots]
        self._source = ["none"] * len(robots)
        self._executed = np.zeros((len(robots), 2))
        self.t_s = start_time_s
        self._clouds: List[Tuple[float, float, List[Any]]] = []  # (due, stamp, clouds)
        self._next = {"scan": self.t_s, "fast": self.t_s, "slow": self.t_s, "truth": self.t_s}

        self.tf = tf2_ros.TransformBroadcaster()
        self.pub_clock = rospy.Publisher("/clock", Clock, queue_size=10) if speed > 0 else None
        self.pub_truth = rospy.Publisher(topics.SIM_TRUTH_TOPIC, String, queue_size=10)
        self.pub_points = [
            (
                rospy.Publisher(n.points, PointCloud2, queue_size=2),
                rospy.Publisher(n.points_filtered, PointCloud2, queue_size=2),
            )
            for n in self.names
        ]
        self._subs = []
        for i, n in enumerate(self.names):
            self._subs.append(
                rospy.Subscriber(
                    n.nav_cmd_vel, Twist, self._on_command, (i, "nav/cmd_vel"), queue_size=5
                )
            )
            self._subs.append(
                rospy.Subscriber(n.cmd_vel, Twist, self._on_command, (i, "cmd_vel"), queue_size=5)
            )
        self._subs.append(
            rospy.Subscriber(topics.SIM_OBSTACLES_TOPIC, String, self._on_obstacles, queue_size=5)
        )

    # --- inputs ---------------------------------------------------------------------------

    def _on_command(self, msg: Any, key: Tuple[int, str]) -> None:
        index, source = key
        v, w = float(msg.linear.x), float(msg.angular.z)
        if not (math.isfinite(v) and math.isfinite(w)):
            rospy.logwarn_throttle(5.0, "non-finite command on {} ignored".format(source))
            return
        with self._lock:
            self._inputs[index][source] = (self.t_s, v, w)

    def _on_obstacles(self, msg: Any) -> None:
        from choreolang.sim.lidar import Segments, polyline_segments

        try:
            shapes = parse_obstacles(msg.data)
        except BridgeError as exc:
            rospy.logwarn("ignored /sim/obstacles message: %s", exc)
            return
        segments = Segments.concat(
            [polyline_segments(polygon, height, closed=True) for _, polygon, height in shapes]
        )
        with self._lock:
            self._extra = segments if len(segments) else None
            self._extra_names = [name for name, _, _ in shapes]
        rospy.loginfo("obstacles now: %s", ", ".join(self._extra_names) or "none")

    def _commands(self) -> np.ndarray:
        """(R, 2) commands in force now: a live gamepad (cmd_vel) wins over nav/cmd_vel."""
        out = np.zeros((len(self.names), 2))
        for i, inputs in enumerate(self._inputs):
            self._source[i] = "none"
            for source in ("cmd_vel", "nav/cmd_vel"):
                got = inputs.get(source)
                if got is not None and self.t_s - got[0] <= COMMAND_TIMEOUT_S:
                    out[i] = got[1], got[2]
                    self._source[i] = source
                    break
        return out

    # --- the loop -------------------------------------------------------------------------

    def _tick(self) -> None:
        """Advance the world by one physics step and publish what is due."""
        with self._lock:
            commands = self._commands()
            extra = self._extra
            sources = list(self._source)
        self.body.advance(commands, self.dt_s, 1)
        self._executed = self.body.velocities.copy()
        with self._lock:
            self.t_s = round(self.t_s + self.dt_s, 9)
            t = self.t_s
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(rospy.Time.from_sec(t)))
        poses = self.body.poses
        stamp = rospy.Time.from_sec(t)
        if t + 1e-9 >= self._next["fast"]:
            self._next["fast"] += FAST_TF_PERIOD_S
            frames = [
                transform_stamped(n.map_fast, n.base_link, poses[i], stamp)
                for i, n in enumerate(self.names)
            ]
            if t + 1e-9 >= self._next["slow"]:
                self._next["slow"] += SLOW_TF_PERIOD_S
                frames += [
                    transform_stamped(n.map, n.map_fast, (0.0, 0.0, 0.0), stamp) for n in self.names
                ]
            self.tf.sendTransform(frames)
        if t + 1e-9 >= self._next["scan"]:
            self._next["scan"] += self.lidar.period_s
            self._scan(t, poses, extra)
        self._deliver_clouds(t)
        if t + 1e-9 >= self._next["truth"]:
            self._next["truth"] += TRUTH_PERIOD_S
            self.pub_truth.publish(String(self._truth(t, poses, sources)))

    def _scan(self, t: float, poses: np.ndarray, extra: Any) -> None:
        from choreolang.sim.lidar import Segments, cast, footprint_segments

        parts = [
            self.static_segments,
            footprint_segments(poses, self.lengths, self.widths, self.heights),
        ]
        if extra is not None:
            parts.append(extra)
        scan = cast(poses, Segments.concat(parts), self.lidar)
        with np.errstate(invalid="ignore"):  # inf × 0 for rays without a return: NaN, as meant
            clouds = scan.clouds()
        self._clouds.append((t + self.lidar.latency_s, t, clouds))

    def _deliver_clouds(self, t: float) -> None:
        while self._clouds and self._clouds[0][0] <= t + 1e-9:
            _, stamp, clouds = self._clouds.pop(0)
            ros_stamp = rospy.Time.from_sec(stamp)
            for i, (pub_raw, pub_filtered) in enumerate(self.pub_points):
                msg = xyz_to_cloud(clouds[i], self.names[i].base_link, ros_stamp)
                pub_raw.publish(msg)
                pub_filtered.publish(msg)

    def _truth(self, t: float, poses: np.ndarray, sources: List[str]) -> str:
        return json.dumps(
            {
                "t": t,
                "poses": {n.robot: [float(v) for v in poses[i]] for i, n in enumerate(self.names)},
                "velocities": {
                    n.robot: [float(v) for v in self._executed[i]] for i, n in enumerate(self.names)
                },
                "source": {n.robot: sources[i] for i, n in enumerate(self.names)},
                "obstacles": list(self._extra_names),
            }
        )

    def run(self) -> None:
        """Simulate until shutdown: `speed` × real time with /clock, else on the wall clock."""
        wall0 = time.monotonic()  # pacing against the wall clock is what this loop is for
        sim0 = self.t_s
        while not rospy.is_shutdown():
            if self.speed > 0:
                self._tick()
                target = wall0 + (self.t_s - sim0) / self.speed
                lag = time.monotonic() - target
                if lag > MAX_LAG_WALL_S:  # cannot keep up: slow simulated time, do not burst
                    wall0 += lag
                elif lag < 0:
                    time.sleep(-lag)
            else:
                now = rospy.get_rostime().to_sec()
                while self.t_s + self.dt_s <= now and not rospy.is_shutdown():
                    self._tick()
                time.sleep(self.dt_s / 2.0)


def main(argv: Optional[List[str]] = None) -> None:
    """Entry point of `rosrun choreo_runtime sim_bridge`."""
    rospy.init_node("sim_bridge", argv=argv)
    try:
        from choreolang.world import WorldError, load_world, open_floor
    except ImportError as exc:
        rospy.logfatal("the bridge needs the choreo toolchain (choreolang) installed: %s", exc)
        raise SystemExit(1) from None
    plan = load(required_param("plan"))
    world_spec = rospy.get_param("~world", "")
    try:
        world = load_world(world_spec) if world_spec else open_floor()
        robots = parse_robots(rospy.get_param("~robots", ""), plan.roles)
        bridge = SimBridge(
            plan,
            world,
            robots,
            float(rospy.get_param("~speed", 0.0)),
            float(rospy.get_param("~physics_hz", 100.0)),
            float(rospy.get_param("~start_time", 1.0)),
        )
    except (WorldError, BridgeError, ValueError) as exc:
        rospy.logfatal("cannot start the bridge: %s", exc)
        raise SystemExit(1) from None
    if world.events or world.spectators:
        rospy.logwarn(
            "the bridge does not replay the world's timed events or spectators; "
            "use %s to add and remove obstacles",
            topics.SIM_OBSTACLES_TOPIC,
        )
    rospy.loginfo(
        "bridge: %s in %s, %s",
        ", ".join("{} as {}".format(n.robot, n.role) for n in bridge.names),
        world.name,
        "{}× real time with /clock".format(bridge.speed) if bridge.speed > 0 else "real time",
    )
    bridge.run()
