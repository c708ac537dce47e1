<launch>
  <!-- The simulator bridge (development and tests): simulated robots with a real robot's ROS
       interface under their name prefixes (docs/runtime.md). With speed > 0 it publishes
       /clock and every node runs on simulated time. -->
  <arg name="plan" doc="the plan: places the robots on their start slots"/>
  <arg name="world" default="" doc="world file or named world (thesis-room); empty: open floor"/>
  <arg name="robots" default="" doc="'ROLE=NAME ...'; empty: every role is its robot's name"/>
  <arg name="speed" default="0" doc="times real time with /clock; 0: real time, no /clock"/>
  <arg name="output" default="screen"/>

  <param name="/use_sim_time" value="$(eval float(arg('speed')) > 0)"/>
  <node pkg="choreo_runtime" type="sim_bridge" name="sim_bridge" output="$(arg output)"
        required="true">
    <param name="plan" value="$(arg plan)"/>
    <param name="world" value="$(arg world)"/>
    <param name="robots" value="$(arg robots)"/>
    <param name="speed" value="$(arg speed)"/>
  </node>
</launch>
