"""The ROS tests' observer: a rospy node that watches a two-robot run, acts its scenario's part
and writes what it saw to a JSON file for the test to judge.

    python probe.py SCENARIO --plan PLAN --out RESULT.json [--wall-timeout S]

Run as its own process (rospy allows one node per process, for good): the test starts it next
to roslaunch with the same environment. Times are ROS (simulated) times. Scenarios:

* ``formation`` — watch until both robots are past the plan's end plus a settling time and
  have come to rest.
* ``obstacle`` — once R1 is on the last straight, drop a box 1.5 m ahead of its front bumper,
  in its lane only; when R1 has stood still for 2 s, take the box away; watch until the end.
* ``mismatch`` — watch until both robots refuse to start, then 3 s more.
* ``pause`` — pause the fleet at plan time 3 s (stamped, so both freeze at the same plan
  instant), resume 2 s later, watch 2 s more.
* ``checks`` — the pre-show checks (checks.launch, real time): wait for both robots'
  `all_ready`, show R1's obstacle_detection a cloud with a point 0.3 m ahead of its bumper until
  its `stop_front` rises, and send `pause` with the `operator` tool while listening.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT / "runtime"), str(ROOT)]

import rospy  # noqa: E402
from choreo_ros import names as topics  # noqa: E402
from choreo_ros.messages import operator_to_text, state_from_json  # noqa: E402
from choreo_runtime.plan import load_plan  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from std_msgs.msg import Bool, String  # noqa: E402

ROBOTS = ("R1", "R2")
SETTLE_S = 3.0
MAX_OVERTIME_S = 20.0
HOLD_S = 2.0


def last_straight_s(plan, role: str) -> float:
    """Plan time from which `role`'s slot keeps its final heading (within 1°) to the end."""
    end = plan.slot_pose(role, plan.duration)[2]
    t = plan.duration
    while t > 0.0:
        heading = plan.slot_pose(role, t - 0.05)[2]
        if abs(math.remainder(heading - end, 2.0 * math.pi)) > math.radians(1.0):
            break
        t -= 0.05
    return t


class Probe:
    def __init__(self, scenario: str, plan) -> None:
        self.scenario = scenario
        self.duration_s = plan.duration
        # The obstacle goes in once R1 is on the last straight, with 2.5 m of it to go.
        self.obstacle_at_s = last_straight_s(plan, "R1") + 0.3
        self.lock = threading.Lock()
        self.commands = {r: [] for r in ROBOTS}
        self.stop_front = {r: [] for r in ROBOTS}
        self.states = []
        self.truth = []
        self.actions = []
        self.last_state = {}
        self.pub_obstacles = rospy.Publisher(
            topics.SIM_OBSTACLES_TOPIC, String, queue_size=1, latch=True
        )
        self.pub_operator = rospy.Publisher(topics.FLEET_OPERATOR_TOPIC, String, queue_size=1)
        for robot in ROBOTS:
            names = topics.RobotNames(robot)
            rospy.Subscriber(names.nav_cmd_vel, Twist, self.on_command, robot, queue_size=50)
            rospy.Subscriber(names.stop_front, Bool, self.on_stop_front, robot, queue_size=50)
        rospy.Subscriber(topics.STATE_TOPIC, String, self.on_state, queue_size=100)
        rospy.Subscriber(topics.SIM_TRUTH_TOPIC, String, self.on_truth, queue_size=100)

    def now(self) -> float:
        return rospy.get_rostime().to_sec()

    def on_command(self, msg, robot) -> None:
        with self.lock:
            self.commands[robot].append((self.now(), msg.linear.x, msg.angular.z))

    def on_stop_front(self, msg, robot) -> None:
        with self.lock:
            self.stop_front[robot].append((self.now(), bool(msg.data)))

    def on_state(self, msg) -> None:
        state = state_from_json(msg.data)
        row = {
            "arrival": self.now(),
            "role": state.role,
            "t": state.t_s,
            "mode": state.mode,
            "plan_time": state.plan_time_s,
            "pose": state.pose,
            "safety": state.safety,
            "reason": state.reason,
        }
        with self.lock:
            self.states.append(row)
            self.last_state[state.role] = row

    def on_truth(self, msg) -> None:
        row = json.loads(msg.data)
        with self.lock:
            self.truth.append(row)

    def act(self, what: str, **data) -> None:
        with self.lock:
            self.actions.append(dict({"t": self.now(), "what": what}, **data))

    def plan_time(self, role: str) -> float:
        with self.lock:
            state = self.last_state.get(role)
        if state is None or state["plan_time"] is None or state["mode"] != "running":
            return -math.inf
        return state["plan_time"]

    def truth_now(self):
        with self.lock:
            return self.truth[-1] if self.truth else None

    def done(self) -> bool:
        if self.scenario == "mismatch":
            with self.lock:
                modes = {r: self.last_state.get(r, {}).get("mode") for r in ROBOTS}
                refused = [a for a in self.actions if a["what"] == "all refused"]
            if not refused and all(m == "refused" for m in modes.values()):
                self.act("all refused")
                return False
            return bool(refused) and self.now() > refused[0]["t"] + 3.0
        if self.scenario == "pause":
            with self.lock:
                resumed = [a for a in self.actions if a["what"] == "resume"]
            return bool(resumed) and self.now() > resumed[0]["t"] + 2.0
        # Past the plan's end, and every robot has come to rest (a robot that was held up
        # catches up with its last slot after the end), or long past it.
        times = [self.plan_time(r) for r in ROBOTS]
        if min(times) >= self.duration_s + MAX_OVERTIME_S:
            return True
        if min(times) < self.duration_s + SETTLE_S:
            return False
        with self.lock:
            recent = self.truth[-10:]
        return len(recent) == 10 and all(
            abs(row["velocities"][r][0]) < 0.01 for row in recent for r in ROBOTS
        )

    def step_obstacle(self) -> None:
        with self.lock:
            did = {a["what"] for a in self.actions}
        if "insert" not in did and self.plan_time("R1") >= self.obstacle_at_s:
            truth = self.truth_now()
            x, y, th = truth["poses"]["R1"]
            ahead = 0.6 + 1.5 + 0.2  # front bumper + gap + half the box
            box = [x + ahead * math.cos(th), y + ahead * math.sin(th), th, 0.4, 0.6]
            self.pub_obstacles.publish(String(json.dumps([{"name": "person", "box": box}])))
            self.act("insert", box=box)
        elif "insert" in did and "remove" not in did:
            with self.lock:
                raised = any(on for _, on in self.stop_front["R1"])
                rows = list(self.truth)
            if not raised:
                return
            moving = [row["t"] for row in rows if abs(row["velocities"]["R1"][0]) >= 1e-3]
            last_move = moving[-1] if moving else rows[0]["t"]
            if self.now() - last_move >= HOLD_S:
                self.pub_obstacles.publish(String("[]"))
                self.act("remove")

    def step_pause(self) -> None:
        with self.lock:
            did = {a["what"] for a in self.actions}
        if "pause" not in did and self.plan_time("R1") >= 3.0:
            at = self.now()
            self.pub_operator.publish(String(operator_to_text("pause", at)))
            self.act("pause", at=at)
        elif "pause" in did and "resume" not in did:
            with self.lock:
                paused = next(a for a in self.actions if a["what"] == "pause")
            if self.now() >= paused["t"] + 2.0:
                at = self.now()
                self.pub_operator.publish(String(operator_to_text("resume", at)))
                self.act("resume", at=at)

    def result(self) -> dict:
        with self.lock:
            return {
                "scenario": self.scenario,
                "commands": self.commands,
                "stop_front": self.stop_front,
                "states": self.states,
                "truth": self.truth,
                "actions": self.actions,
            }


def checks(wall_timeout_s: float) -> dict:
    """The ``checks`` scenario (see the module docstring)."""
    import numpy as np
    from choreo_ros.pointcloud import xyz_to_cloud
    from sensor_msgs.msg import PointCloud2

    lock = threading.Lock()
    seen = {"ready": {}, "stop_front": [], "operator": []}

    def keep(key, sub=None):
        def callback(msg):
            with lock:
                if sub is None:
                    seen[key].append(msg.data)
                else:
                    seen[key][sub] = msg.data

        return callback

    for robot in ROBOTS:
        rospy.Subscriber(topics.RobotNames(robot).all_ready, Bool, keep("ready", robot))
    rospy.Subscriber(topics.RobotNames("R1").stop_front, Bool, keep("stop_front"))
    rospy.Subscriber(topics.FLEET_OPERATOR_TOPIC, String, keep("operator"))
    clouds = rospy.Publisher(topics.RobotNames("R1").points_filtered, PointCloud2, queue_size=1)
    deadline = time.monotonic() + wall_timeout_s
    out = {"all_ready": False, "stop_front": False}
    while time.monotonic() < deadline:
        with lock:
            out["all_ready"] = all(seen["ready"].get(r) for r in ROBOTS)
            out["stop_front"] = any(seen["stop_front"])
        if out["all_ready"] and out["stop_front"]:
            break
        # sim2d: the bumper is 0.6 m ahead of base_link.
        point = np.array([[0.9, 0.0, 0.5]], dtype=np.float32)
        clouds.publish(xyz_to_cloud(point, "R1/base_link", rospy.Time.now()))
        time.sleep(0.1)
    tool = ROOT / "runtime" / "nodes" / "operator"
    done = subprocess.run(
        [str(tool), "pause"], env=dict(os.environ), capture_output=True, text=True, timeout=30
    )
    time.sleep(0.5)
    with lock:
        out["operator_received"] = list(seen["operator"])
    out["operator_returncode"] = done.returncode
    out["operator_output"] = done.stdout + done.stderr
    alone = subprocess.run(
        [str(tool), "stop", "--robot", "R9"],
        env=dict(os.environ),
        capture_output=True,
        text=True,
        timeout=30,
    )
    out["nobody_returncode"] = alone.returncode
    out["nobody_output"] = alone.stdout + alone.stderr
    return out


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument(
        "scenario", choices=("formation", "obstacle", "mismatch", "pause", "checks")
    )
    parser.add_argument("--plan", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--wall-timeout", type=float, default=90.0)
    args = parser.parse_args()
    plan = load_plan(args.plan)
    rospy.init_node("probe", disable_signals=True)
    if args.scenario == "checks":
        result = checks(args.wall_timeout)
        result["timed_out"] = not (result["all_ready"] and result["stop_front"])
        Path(args.out).write_text(json.dumps(result))
        rospy.signal_shutdown("probe done")
        return 0
    probe = Probe(args.scenario, plan)
    deadline = time.monotonic() + args.wall_timeout  # a guard against a hung run, in wall time
    timed_out = False
    while not probe.done():
        if time.monotonic() > deadline:
            timed_out = True
            break
        if args.scenario == "obstacle":
            probe.step_obstacle()
        elif args.scenario == "pause":
            probe.step_pause()
        time.sleep(0.02)
    result = probe.result()
    result["timed_out"] = timed_out
    Path(args.out).write_text(json.dumps(result))
    rospy.signal_shutdown("probe done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
