<?xml version="1.0"?>
<package format="2">
  <name>choreo_runtime</name>
  <version>0.1.0</version>
  <description>
    The on-robot runtime of choreo: executes a compiled choreography plan on one robot of a
    formation (start synchronisation, virtual-leader slot tracking, LIDAR obstacle stops,
    operator commands, run log), plus a simulator bridge for development.
  </description>
  <maintainer email="choreo@example.org">choreo developers</maintainer>
  <license>MIT</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend condition="$ROS_PYTHON_VERSION == 3">python3-setuptools</build_depend>

  <exec_depend>rospy</exec_depend>
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-numpy</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 2">python-numpy</exec_depend>
  <!-- Optional, not declared (chosen at start when present, see docs/runtime.md):
       sound_play (the thesis's), else espeak-ng (apt install espeak-ng), else log lines. -->
</package>
