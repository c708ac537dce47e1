"""Every topic and TF frame the ROS nodes use, named once (thesis chapters 2–3).

A robot alone on its ROS master uses the thesis's names as they are: `/points_filtered`,
`/nav/cmd_vel`, `/stop_front`, frames `map` → `map_fast` → `base_link`. Several robots on one
master (the simulator bridge, or robots sharing a master over Wi-Fi) give each robot a name,
and every per-robot topic and frame gets it as a prefix: `/R1/nav/cmd_vel`, `R1/base_link`.
The virtual leader's frames carry the role instead (thesis §4.2: `<role>/vl_map` and its child
`<role>/virtual_leader`). The topics every robot shares — the start synchronisation, the state
broadcast and the fleet-wide operator commands — are never prefixed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

SYNC_TOPIC = "/sync"
"""std_msgs/String: JSON `SyncMessage`s of every robot, 10 Hz each (thesis: /sync)."""

STATE_TOPIC = "/formation/state"
"""std_msgs/String: JSON `RobotState` broadcasts of every robot, 10 Hz each."""

FLEET_OPERATOR_TOPIC = "/formation/operator"
"""std_msgs/String: operator commands every robot obeys ("pause", or JSON with "at")."""

SIM_OBSTACLES_TOPIC = "/sim/obstacles"
"""std_msgs/String: the bridge's obstacle set, replaced whole by each message (JSON list)."""

SIM_TRUTH_TOPIC = "/sim/truth"
"""std_msgs/String: the bridge's true poses and executed velocities (JSON, 10 Hz)."""

_ROBOT_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def check_robot_name(name: str) -> str:
    """`name` if it is usable as a ROS namespace and frame prefix ("" for none), else ValueError."""
    if name != "" and not _ROBOT_NAME.match(name):
        raise ValueError(
            "robot name {!r} must start with a letter and hold only letters, digits and "
            "underscores (it prefixes topics and TF frames)".format(name)
        )
    return name


@dataclass(frozen=True)
class RobotNames:
    """The per-robot topics and frames of robot `robot` ("" alone on its master) in `role`."""

    robot: str = ""
    role: str = ""

    def __post_init__(self) -> None:
        check_robot_name(self.robot)

    def topic(self, name: str) -> str:
        """The absolute name of per-robot topic `name` (e.g. "nav/cmd_vel")."""
        return "/{}/{}".format(self.robot, name) if self.robot else "/" + name

    def frame(self, name: str) -> str:
        """The TF frame `name` ("map", "map_fast", "base_link") of this robot."""
        return "{}/{}".format(self.robot, name) if self.robot else name

    # --- the robot's own interface (what a HUSKY or TRADR provides) -----------------------

    @property
    def points(self) -> str:
        """sensor_msgs/PointCloud2, raw LIDAR, about 0.3 s old on arrival."""
        return self.topic("points")

    @property
    def points_filtered(self) -> str:
        """sensor_msgs/PointCloud2, robot body removed and thinned: obstacle detection's input."""
        return self.topic("points_filtered")

    @property
    def nav_cmd_vel(self) -> str:
        """geometry_msgs/Twist, the low-priority command input the runtime drives."""
        return self.topic("nav/cmd_vel")

    @property
    def cmd_vel(self) -> str:
        """geometry_msgs/Twist, the gamepad's input: it wins over nav/cmd_vel."""
        return self.topic("cmd_vel")

    @property
    def map(self) -> str:
        return self.frame("map")

    @property
    def map_fast(self) -> str:
        return self.frame("map_fast")

    @property
    def base_link(self) -> str:
        return self.frame("base_link")

    # --- what the runtime provides ----------------------------------------------------------

    @property
    def stop_front(self) -> str:
        """std_msgs/Bool."""
        return self.topic("stop_front")

    @property
    def stop_rear(self) -> str:
        """std_msgs/Bool."""
        return self.topic("stop_rear")

    @property
    def obstacles(self) -> str:
        """sensor_msgs/PointCloud2, the flattened (z = 0) obstacle points in base_link."""
        return self.topic("obstacles")

    @property
    def all_ready(self) -> str:
        """std_msgs/Bool, latched: true once every robot has heard this one and back."""
        return self.topic("all_ready")

    @property
    def operator(self) -> str:
        """std_msgs/String: operator commands for this robot only."""
        return self.topic("operator")

    @property
    def vl_map(self) -> str:
        """The plan frame placed in `map` (the virtual leader's map, thesis §4.2)."""
        return "{}/vl_map".format(self.role)

    @property
    def virtual_leader(self) -> str:
        """The current virtual leader of this role, a child of `vl_map`."""
        return "{}/virtual_leader".format(self.role)

    @property
    def slot(self) -> str:
        """This role's slot (where the robot should be now), a child of `vl_map`."""
        return "{}/slot".format(self.role)
