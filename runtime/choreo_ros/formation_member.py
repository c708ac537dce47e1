"""The `formation_member` node: one robot executing its role of a plan (thesis chapter 3).

A thin shell around `choreo_runtime.RobotRuntime`, which makes every decision: this module
only turns ROS inputs into runtime calls and runtime outputs into ROS messages. One lock
serialises every runtime call, because rospy runs each subscription's callback on its own
thread and the runtime is not thread-safe.

Inputs: TF `map` → `base_link` (looked up every control step), the LIDAR cloud on
`points_filtered` (in base_link or any frame TF connects to it), `/sync`, the teammates'
state broadcasts, and operator commands (fleet-wide and for this robot). Outputs, every step
at `~rate_hz` (20 Hz by default; the robots ignore command streams slower than 10 Hz):
`nav/cmd_vel`; when due, the sync message and the state broadcast; on every cloud and on every
change, `stop_front`, `stop_rear` and `obstacles`; `all_ready` when the network test is done;
the frames `<role>/vl_map` (the plan frame in `map`), `<role>/virtual_leader` and
`<role>/slot`; the run log; and the events, logged and spoken.

Parameters (private): `plan` (path, required), `role` (required), `robot` (name prefix, ""
alone on the master), `model` (the robot model this robot is; the start is refused when the
plan says otherwise; "" skips the check), `controller` (tracking | thesis), `plan_origin`
("x y yaw" of the plan frame in `map`, m and rad; "" anchors at the robot's pose, the thesis's
way), `rate_hz`, `run_log` (path; "" → `$ROS_HOME/choreo/<role>-<date>.jsonl`), `sound`
(auto | sound_play | espeak-ng | log), `points_topic` (default `points_filtered`),
`person_speed` (m/s, `SafetyConfig.person_speed_m_s`, default 1.2; 0: lanes of fixed width)
and `actuator_lag` (s, `RuntimeConfig.actuator_lag_s`, default 0). Both are written to the
run log's header.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from typing import Any, Dict, List, Optional

import rospy
import tf2_ros
from choreo_runtime.control import CONTROLLERS
from choreo_runtime.geometry import RuntimeInputError
from choreo_runtime.plan import Plan, PlanError, load_plan
from choreo_runtime.robot import Mode, RobotRuntime, RuntimeConfig, StepOutput
from choreo_runtime.safety import ObstacleReport, SafetyConfig, SafetyState
from choreo_runtime.sync import PROTOCOL_VERSION, SyncPhase
from geometry_msgs.msg import Twist
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Bool, String

from . import names as topics
from .frames import parse_pose, pose_from_transform, rotation_matrix, transform_stamped
from .messages import (
    MessageError,
    operator_from_text,
    state_from_json,
    state_to_json,
    sync_from_json,
    sync_to_json,
)
from .pointcloud import PointCloudError, cloud_to_xyz, xyz_to_cloud
from .runlog import RunLog
from .sound import Speaker, choose_speaker

# Large enough for a whole 1024 × 128 cloud: rospy's default (64 KiB) makes a big message
# wait in the socket for several reads, which is latency the stop decision does not have.
CLOUD_BUFFER_BYTES = 1 << 25
SENSOR_FRAME_REFRESH_S = 5.0
"""How often the (static) transform from a LIDAR frame to base_link is looked up again."""


def default_run_log_path(role: str) -> str:
    """$ROS_HOME/choreo/<role>-<local date and time>.jsonl (ROS_HOME defaults to ~/.ros)."""
    home = os.environ.get("ROS_HOME") or os.path.join(os.path.expanduser("~"), ".ros")
    stamp = time.strftime("%Y%m%d-%H%M%S")  # a file name, not logic: wall time is right here
    return os.path.join(home, "choreo", "{}-{}.jsonl".format(role, stamp))


def all_ready(runtime: RobotRuntime) -> bool:
    """Whether the network test is done: every teammate has heard this robot and back."""
    sync = runtime.sync
    if sync.phase == SyncPhase.NETWORK_TEST:
        return not sync.waiting_for
    return sync.phase in (SyncPhase.PROPOSED, SyncPhase.AGREED, SyncPhase.STARTED)


class FormationMember:
    """The node's state: publishers, subscribers, TF, the runtime and its lock."""

    def __init__(
        self,
        runtime: RobotRuntime,
        names: topics.RobotNames,
        speaker: Speaker,
        run_log: RunLog,
        rate_hz: float,
        points_topic: str,
    ) -> None:
        self.runtime = runtime
        self.names = names
        self.speaker = speaker
        self.run_log = run_log
        self.period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._flags: Optional[tuple] = None
        self._flags_lock = threading.Lock()  # the cloud callback and the control loop publish
        self._ready: Optional[bool] = None
        self._last_pose_stamp: Optional[float] = None
        self._had_pose = False
        self._sensor_tf: Dict[str, tuple] = {}  # frame -> (looked up at, R, t)

        self.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.tf_broadcaster = tf2_ros.TransformBroadcaster()

        self.pub_cmd = rospy.Publisher(names.nav_cmd_vel, Twist, queue_size=1)
        self.pub_sync = rospy.Publisher(topics.SYNC_TOPIC, String, queue_size=10)
        self.pub_state = rospy.Publisher(topics.STATE_TOPIC, String, queue_size=10)
        self.pub_stop_front = rospy.Publisher(names.stop_front, Bool, queue_size=1, latch=True)
        self.pub_stop_rear = rospy.Publisher(names.stop_rear, Bool, queue_size=1, latch=True)
        self.pub_obstacles = rospy.Publisher(names.obstacles, PointCloud2, queue_size=1)
        self.pub_all_ready = rospy.Publisher(names.all_ready, Bool, queue_size=1, latch=True)

        self._subs = [
            rospy.Subscriber(
                points_topic,
                PointCloud2,
                self._on_cloud,
                queue_size=1,
                buff_size=CLOUD_BUFFER_BYTES,
            ),
            rospy.Subscriber(topics.SYNC_TOPIC, String, self._on_sync, queue_size=100),
            rospy.Subscriber(topics.STATE_TOPIC, String, self._on_state, queue_size=100),
            rospy.Subscriber(topics.FLEET_OPERATOR_TOPIC, String, self._on_operator, queue_size=10),
            rospy.Subscriber(names.operator, String, self._on_operator, queue_size=10),
        ]
        self._publish_flags(SafetyState())
        self._publish_ready()

    # --- callbacks (rospy threads) -------------------------------------------------------------

    def _now(self) -> float:
        return rospy.get_rostime().to_sec()

    def _before_the_clock(self, arrival: float) -> bool:
        """Whether `arrival` is simulated time before the first /clock (ROS time zero): a cloud
        or sync message then cannot be placed in time. Taken at "time 0" it would arm the
        LIDAR watchdog at 0 (or give the clock check a sample off by the whole start time),
        and the watchdog would fault the robot the moment the clock starts. Both come again
        (the LIDAR at its rate, sync messages are resent), so they are left out until then;
        the robot does not step before the clock either (`spin`)."""
        return arrival <= 0.0

    def _on_cloud(self, msg: Any) -> None:
        arrival = self._now()
        if self._before_the_clock(arrival):
            return
        try:
            points = cloud_to_xyz(msg)
            points = self._to_base_link(points, msg.header.frame_id)
        except (PointCloudError, tf2_ros.TransformException) as exc:
            self._drop(arrival, "cloud", exc)
            return
        stamp = msg.header.stamp.to_sec()
        if stamp <= 0.0 or stamp > arrival + 1.0:
            # An unstamped (or future-stamped) cloud cannot be corrected for its lag: take it
            # as taken on arrival, and say so, since the robot then stops later than planned.
            rospy.logwarn_throttle(
                10.0,
                "cloud stamped {:.3f} s at arrival {:.3f} s: lag not corrected".format(
                    stamp, arrival
                ),
            )
            stamp = arrival
        try:
            with self._lock:
                report = self.runtime.on_cloud(arrival, stamp, points)
        except RuntimeInputError as exc:
            self._drop(arrival, "cloud", exc)
            return
        self._publish_report(report)

    def _to_base_link(self, points: Any, frame: str) -> Any:
        """Points from the cloud's frame into base_link (the sensor's mount is static)."""
        base = self.names.base_link
        if frame in ("", base) or len(points) == 0:
            return points
        now = time.monotonic()  # a cache age, not control logic
        cached = self._sensor_tf.get(frame)
        if cached is None or now - cached[0] > SENSOR_FRAME_REFRESH_S:
            tf = self.tf_buffer.lookup_transform(base, frame, rospy.Time(0))
            r, t = rotation_matrix(tf.transform)
            cached = (now, r, t)
            self._sensor_tf[frame] = cached
        _, r, t = cached
        return points @ r.T + t

    def _on_sync(self, msg: Any) -> None:
        arrival = self._now()
        if self._before_the_clock(arrival):
            return
        try:
            sync = sync_from_json(msg.data)
            with self._lock:
                self.runtime.on_sync_message(arrival, sync)
        except (MessageError, RuntimeInputError) as exc:
            self._drop(arrival, "sync message", exc)

    def _on_state(self, msg: Any) -> None:
        try:
            state = state_from_json(msg.data)
            with self._lock:
                self.runtime.on_teammate_state(state)
        except (MessageError, RuntimeInputError) as exc:
            self._drop(self._now(), "state message", exc)

    def _on_operator(self, msg: Any) -> None:
        arrival = self._now()
        try:
            command = operator_from_text(msg.data)
            with self._lock:
                self.runtime.on_operator(arrival, command)
        except (MessageError, RuntimeInputError) as exc:
            self._drop(arrival, "operator command", exc)
            return
        rospy.loginfo("operator: %s", msg.data)
        self.run_log.note(arrival, "operator command", command=command.kind, at=command.at_s)

    def _drop(self, t: float, what: str, exc: Exception) -> None:
        rospy.logwarn_throttle(5.0, "dropped a {}: {}".format(what, exc))
        self.run_log.note(t, "dropped a {}".format(what), error=str(exc))

    # --- the control loop (main thread) -------------------------------------------------------

    def _update_pose(self, t: float) -> None:
        try:
            tf = self.tf_buffer.lookup_transform(
                self.names.map, self.names.base_link, rospy.Time(0)
            )
        except tf2_ros.TransformException as exc:
            # Before the first pose the TF listener is still filling: not a failure yet (the
            # runtime will not start without a pose anyway).
            if self._had_pose:
                with self._lock:
                    self.runtime.on_pose_failure(t, str(exc))
            return
        self._had_pose = True
        stamp = tf.header.stamp.to_sec()
        if stamp == self._last_pose_stamp:
            return  # nothing new; the runtime's pose timeout notices a localisation that died
        self._last_pose_stamp = stamp
        with self._lock:
            self.runtime.on_pose(stamp, *pose_from_transform(tf.transform))

    def step(self, t: float) -> Optional[float]:
        """One control step at robot time t: pose in, everything out. Returns the agreed start
        instant while it is still ahead (the loop wakes for it), else None."""
        self._update_pose(t)
        with self._lock:
            out = self.runtime.step(t)
            waiting = self.runtime.mode == Mode.WAITING
            status = self.runtime.sync.status if waiting else None
            ready = all_ready(self.runtime)
            start = self.runtime.sync.start_s if not self.runtime.started else None
        self._publish_step(out, ready)
        self.run_log.step(out.record, status)
        return start

    def _publish_step(self, out: StepOutput, ready: bool) -> None:
        twist = Twist()
        twist.linear.x = out.command.v_m_s
        twist.angular.z = out.command.omega_rad_s
        self.pub_cmd.publish(twist)
        if out.sync_message is not None:
            self.pub_sync.publish(String(sync_to_json(out.sync_message)))
        if out.state is not None:
            self.pub_state.publish(String(state_to_json(out.state)))
        self._publish_flags(out.record.safety)
        if ready != self._ready:
            self._ready = ready
            self._publish_ready()
        self._publish_frames(out)
        for event in out.events:
            self._announce(event)

    def _publish_report(self, report: ObstacleReport) -> None:
        self._publish_flags(report.safety, force=True)
        stamp = rospy.Time.from_sec(report.arrival_s)
        self.pub_obstacles.publish(
            xyz_to_cloud(report.obstacles_xyz(), self.names.base_link, stamp)
        )

    def _publish_flags(self, safety: SafetyState, force: bool = False) -> None:
        flags = (safety.stop_front, safety.stop_rear)
        with self._flags_lock:
            if force or flags != self._flags:
                self._flags = flags
                self.pub_stop_front.publish(Bool(flags[0]))
                self.pub_stop_rear.publish(Bool(flags[1]))

    def _publish_ready(self) -> None:
        self.pub_all_ready.publish(Bool(bool(self._ready)))

    def _publish_frames(self, out: StepOutput) -> None:
        runtime = self.runtime
        anchor = runtime.anchor
        plan_time = out.record.plan_time_s
        if anchor is None or plan_time is None:
            return
        plan = runtime.plan
        pt = min(max(plan_time, 0.0), plan.duration)
        leader_id = plan.assignment_at(runtime.role, pt)[0]
        stamp = rospy.Time.from_sec(out.t_s)
        names = self.names
        self.tf_broadcaster.sendTransform(
            [
                transform_stamped(names.map, names.vl_map, anchor, stamp),
                transform_stamped(
                    names.vl_map, names.virtual_leader, plan.leader_pose(leader_id, pt), stamp
                ),
                transform_stamped(
                    names.vl_map, names.slot, plan.slot_pose(runtime.role, pt), stamp
                ),
            ]
        )

    def _announce(self, event: Any) -> None:
        """Log every event (always) and speak what is meant to be heard."""
        text = "[{}] {}: {}".format(event.source, event.kind, event.text or "-")
        if event.kind == "error":
            rospy.logerr(text)
        elif event.source == "safety":
            rospy.logwarn(text)
        else:
            rospy.loginfo(text)
        if event.kind == "say" and event.text:
            self.speaker.say(event.text)
        elif event.kind == "beep":
            self.speaker.beep()

    def spin(self) -> None:
        """Step at the control rate until shutdown; wake exactly at the agreed start instant
        so that every robot starts within one clock tick of the others."""
        while not rospy.is_shutdown():
            now = rospy.get_rostime()
            if now.is_zero():  # simulated time before the first /clock
                time.sleep(0.01)
                continue
            t = now.to_sec()
            start = None
            try:
                start = self.step(t)
            except RuntimeInputError as exc:  # e.g. simulated time jumped backwards
                rospy.logerr("control step failed: %s", exc)
            wake = t + self.period_s
            if start is not None and t < start < wake:
                wake = start
            try:
                rospy.sleep(max(wake - self._now(), 0.0))
            except rospy.ROSTimeMovedBackwardsException:
                continue
            except rospy.ROSInterruptException:
                break

    def shutdown(self) -> None:
        """Stop the robot (a zero command, twice: the first may race a step), close the log."""
        for _ in range(2):
            self.pub_cmd.publish(Twist())
        self.run_log.note(None, "node shut down")
        self.run_log.close()
        self.speaker.close()


def required_param(name: str) -> str:
    """The private parameter `name`, or exit saying it is missing."""
    if not rospy.has_param("~" + name):
        rospy.logfatal(
            "parameter ~%s is required (formation.launch sets it from its arguments)", name
        )
        sys.exit(1)
    return str(rospy.get_param("~" + name))


def float_param(name: str, default: float) -> float:
    """The private parameter `name` as a number ≥ 0 (`default` when unset), or exit saying
    what is wrong with it."""
    value = rospy.get_param("~" + name, default)
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and number >= 0.0):
        rospy.logfatal("parameter ~%s must be a number >= 0, got %r", name, value)
        sys.exit(1)
    return number


def load(plan_path: str) -> Plan:
    """The plan at `plan_path`, or exit with the reason (a node without a plan cannot run)."""
    try:
        return load_plan(plan_path)
    except (OSError, PlanError) as exc:
        rospy.logfatal("cannot use plan %s: %s", plan_path, exc)
        sys.exit(1)


def main(argv: Optional[List[str]] = None) -> None:
    """Entry point of `rosrun choreo_runtime formation_member`."""
    rospy.init_node("formation_member", argv=argv)
    plan_path = required_param("plan")
    role = required_param("role")
    robot = rospy.get_param("~robot", "")
    model = rospy.get_param("~model", "")
    controller = rospy.get_param("~controller", CONTROLLERS[0])
    origin_text = rospy.get_param("~plan_origin", "")
    rate_hz = float(rospy.get_param("~rate_hz", 20.0))
    if rate_hz < 10.0:
        rospy.logfatal("rate_hz must be at least 10 (the robots ignore slower commands)")
        sys.exit(1)
    plan = load(plan_path)
    try:
        names = topics.RobotNames(robot, role)
        origin = parse_pose(origin_text) if str(origin_text).strip() else None
        config = RuntimeConfig(
            control_period_s=1.0 / rate_hz,
            actuator_lag_s=float_param("actuator_lag", RuntimeConfig.actuator_lag_s),
            keep_record=False,
            safety=SafetyConfig(
                person_speed_m_s=float_param("person_speed", SafetyConfig.person_speed_m_s)
            ),
        )
        runtime = RobotRuntime(plan, role, controller, origin, config)
    except ValueError as exc:
        rospy.logfatal("cannot start: %s", exc)
        sys.exit(1)
    spec = plan.robots[role]
    if model and model != spec.model:
        runtime.sync.refuse(
            "the plan wants a {} as {}, but this robot is a {}".format(spec.model, role, model)
        )
    speaker = choose_speaker(rospy.get_param("~sound", "auto"), rospy.loginfo)
    log_path = rospy.get_param("~run_log", "") or default_run_log_path(role)
    run_log = RunLog(
        log_path,
        {
            "role": role,
            "robot": robot,
            "model": spec.model,
            "plan": os.path.abspath(plan_path),
            "plan_digest": plan.digest,
            "protocol": PROTOCOL_VERSION,
            "plan_duration_s": plan.duration,
            "controller": controller,
            "plan_origin": None if origin is None else list(origin),
            "rate_hz": rate_hz,
            "person_speed_m_s": runtime.config.safety.person_speed_m_s,
            "actuator_lag_s": runtime.config.actuator_lag_s,
            "sound": speaker.backend,
            "node": rospy.get_name(),
            "python": sys.version.split()[0],
        },
        period_s=0.1,
    )
    points_topic = rospy.get_param("~points_topic", "") or names.points_filtered
    node = FormationMember(runtime, names, speaker, run_log, rate_hz, points_topic)
    rospy.on_shutdown(node.shutdown)
    rospy.loginfo(
        "%s as %s (%s, %s controller, plan %s, %s); run log %s",
        robot or "this robot",
        role,
        spec.model,
        controller,
        plan.digest[:19],
        "plan_origin {}".format(origin) if origin else "anchored where it stands",
        log_path,
    )
    node.spin()
