"""The `network_test` node: the thesis's pre-flight check, run instead of `formation_member`.

It runs the first part of the start synchronisation alone — every robot hears every other and
back (thesis fig. 3.2), all carry the same plan digest and runtime protocol version, their
clocks agree within 20 ms — and publishes `all_ready` (latched) once they do, with each
teammate's clock offset in the log.
It never proposes a start, so nothing moves. `formation_member` runs the same test itself
before every start (and publishes `all_ready` too); this node is for checking the network and
the clocks before the robots are placed, e.g. `formation.launch check:=network`. It speaks on
/sync with the robot's role, so it must not run next to a `formation_member` of the same role.

Parameters (private): `plan`, `role`, `robot` (as for formation_member), `rate_hz` (10).
"""

from __future__ import annotations

import threading
from typing import Any, List, Optional

import rospy
from choreo_runtime.geometry import RuntimeInputError
from choreo_runtime.sync import StartSync, SyncPhase
from std_msgs.msg import Bool, String

from . import names as topics
from .formation_member import load, required_param
from .messages import MessageError, sync_from_json, sync_to_json

HOLD = "network test only (network_test node): no start is proposed"


def ready(sync: StartSync) -> bool:
    """Every teammate heard us and back, with enough clock samples, and nothing is wrong."""
    return sync.phase == SyncPhase.NETWORK_TEST and not sync.waiting_for and sync.refusal is None


def main(argv: Optional[List[str]] = None) -> None:
    """Entry point of `rosrun choreo_runtime network_test`."""
    rospy.init_node("network_test", argv=argv)
    plan = load(required_param("plan"))
    role = required_param("role")
    names = topics.RobotNames(rospy.get_param("~robot", ""), role)
    period_s = 1.0 / float(rospy.get_param("~rate_hz", 10.0))
    try:
        sync = StartSync(role, plan.roles, plan.digest)
    except ValueError as exc:
        rospy.logfatal("cannot start: %s", exc)
        raise SystemExit(1) from None
    lock = threading.Lock()
    pub_sync = rospy.Publisher(topics.SYNC_TOPIC, String, queue_size=10)
    pub_ready = rospy.Publisher(names.all_ready, Bool, queue_size=1, latch=True)

    def on_sync(msg: Any) -> None:
        arrival = rospy.get_rostime().to_sec()
        try:
            decoded = sync_from_json(msg.data)
            with lock:
                sync.on_message(arrival, decoded)
        except (MessageError, RuntimeInputError) as exc:
            rospy.logwarn_throttle(5.0, "dropped a sync message: {}".format(exc))

    rospy.Subscriber(topics.SYNC_TOPIC, String, on_sync, queue_size=100)
    pub_ready.publish(Bool(False))
    last_status = None
    was_ready = False
    rospy.loginfo(
        "network test as %s of %s (plan %s)", role, ", ".join(plan.roles), plan.digest[:19]
    )
    while not rospy.is_shutdown():
        now = rospy.get_rostime()
        if not now.is_zero():
            with lock:
                msg = sync.poll(now.to_sec(), HOLD)
                status = sync.status
                is_ready = ready(sync)
                estimates = [(peer, sync.clock_estimate(peer)) for peer in sync.peers]
            if msg is not None:
                pub_sync.publish(String(sync_to_json(msg)))
            if status != last_status:
                if sync.phase == SyncPhase.REFUSED:
                    rospy.logerr(status)
                else:
                    rospy.loginfo(status)
                last_status = status
            if is_ready != was_ready:
                was_ready = is_ready
                pub_ready.publish(Bool(is_ready))
                if is_ready:
                    for peer, est in estimates:
                        if est is not None:
                            rospy.loginfo(
                                "%s: clock offset %+.1f ms (± %.1f ms, %d samples)",
                                peer,
                                est.offset_s * 1000.0,
                                est.uncertainty_s * 1000.0,
                                est.samples,
                            )
                    rospy.loginfo("all ready: every robot hears every other, same plan")
        try:
            rospy.sleep(period_s)
        except rospy.ROSInterruptException:
            break
