"""The `obstacle_detection` node: the LIDAR check, run instead of `formation_member`.

`formation_member` detects obstacles itself, on every cloud, because its decisions need the
runtime's state (the robot's pose history to undo the LIDAR's lag, the teammates' planned
footprints and whether they are on plan). This node runs the same detection
(`choreo_runtime.safety.SafetyMonitor`) on a robot standing still with no teammates, and
publishes what it sees on the same topics — `stop_front`, `stop_rear`, `obstacles` — to check
a LIDAR, its filter and the stop zones before a show (`formation.launch check:=obstacles`).
It must not run next to a `formation_member` of the same robot: both publish those topics.

Parameters: `~robot` (name prefix); the robot's size from `~length` and `~width`, defaulting
to the thesis's `length` and `width` parameters in the robot's namespace (set by
formation.launch from the robot model); `~a_max` (braking, m/s², 1.0), `~v_max` (m/s, 1.0) and
`~person_speed` (m/s, 1.2: how far sideways the lanes reach for people walking in).
"""

from __future__ import annotations

from typing import Any, List, Optional

import rospy
from choreo_runtime.geometry import RuntimeInputError
from choreo_runtime.safety import SafetyConfig, SafetyMonitor
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Bool

from . import names as topics
from .formation_member import CLOUD_BUFFER_BYTES, float_param
from .pointcloud import PointCloudError, cloud_to_xyz, xyz_to_cloud


def main(argv: Optional[List[str]] = None) -> None:
    """Entry point of `rosrun choreo_runtime obstacle_detection`."""
    rospy.init_node("obstacle_detection", argv=argv)
    names = topics.RobotNames(rospy.get_param("~robot", ""))
    length = float(rospy.get_param("~length", rospy.get_param("length", 1.2)))
    width = float(rospy.get_param("~width", rospy.get_param("width", 0.6)))
    monitor = SafetyMonitor(
        length,
        width,
        float(rospy.get_param("~a_max", 1.0)),
        SafetyConfig(person_speed_m_s=float_param("person_speed", SafetyConfig.person_speed_m_s)),
        v_max_m_s=float(rospy.get_param("~v_max", 1.0)),
    )
    pub_front = rospy.Publisher(names.stop_front, Bool, queue_size=1, latch=True)
    pub_rear = rospy.Publisher(names.stop_rear, Bool, queue_size=1, latch=True)
    pub_obstacles = rospy.Publisher(names.obstacles, PointCloud2, queue_size=1)

    def on_cloud(msg: Any) -> None:
        arrival = rospy.get_rostime()
        try:
            points = cloud_to_xyz(msg)
            report = monitor.process_cloud(
                arrival.to_sec(), msg.header.stamp.to_sec(), points, None, None
            )
        except (PointCloudError, RuntimeInputError) as exc:
            rospy.logwarn_throttle(5.0, "dropped a cloud: {}".format(exc))
            return
        pub_front.publish(Bool(report.stop_front))
        pub_rear.publish(Bool(report.stop_rear))
        pub_obstacles.publish(xyz_to_cloud(report.obstacles_xyz(), names.base_link, arrival))

    rospy.Subscriber(
        names.points_filtered, PointCloud2, on_cloud, queue_size=1, buff_size=CLOUD_BUFFER_BYTES
    )
    rospy.loginfo(
        "obstacle detection for a %.2f × %.2f m robot on %s", length, width, names.points_filtered
    )
    rospy.spin()
