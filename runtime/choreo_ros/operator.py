"""`rosrun choreo_runtime operator COMMAND [--robot NAME]`: send stop, pause, resume or reset.

Without `--robot` the command goes to every robot (the fleet topic) stamped with the sender's
clock, so that a pause or resume takes effect at the same plan instant on every robot whatever
the delivery delay (the clocks agree within 20 ms: the start refuses otherwise). With
`--robot` it goes to that robot only. `rostopic pub` does the same by hand:
``rostopic pub -1 /formation/operator std_msgs/String "data: pause"``.
"""

from __future__ import annotations

import argparse
import time
from typing import List, Optional

import rospy
from choreo_runtime.robot import OPERATOR_COMMANDS
from std_msgs.msg import String

from . import names as topics
from .messages import operator_to_text

CONNECT_TIMEOUT_S = 2.0


def main(argv: Optional[List[str]] = None) -> int:
    """Publish one operator command; 0 once sent to at least one robot, 1 if nobody listens."""
    args_in = rospy.myargv(argv)[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="operator", description=__doc__.split("\n")[0])
    parser.add_argument("command", choices=OPERATOR_COMMANDS)
    parser.add_argument("--robot", default=None, help="only this robot (its name prefix)")
    args = parser.parse_args(args_in)
    rospy.init_node("choreo_operator", anonymous=True)
    if args.robot is None:
        topic = topics.FLEET_OPERATOR_TOPIC
    else:
        topic = topics.RobotNames(args.robot).operator
    pub = rospy.Publisher(topic, String, queue_size=1, latch=False)
    deadline = time.monotonic() + CONNECT_TIMEOUT_S  # waiting for subscribers, in wall time
    while pub.get_num_connections() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    if pub.get_num_connections() == 0:
        rospy.logerr("nobody subscribes to %s: is the formation running?", topic)
        return 1
    pub.publish(String(operator_to_text(args.command, rospy.get_rostime().to_sec())))
    time.sleep(0.2)  # let the message leave before the node goes away
    rospy.loginfo(
        "sent %s to %d subscriber(s) of %s", args.command, pub.get_num_connections(), topic
    )
    return 0
