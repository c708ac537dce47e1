<launch>
  <!-- The ROS integration tests' set-up: the simulator bridge with two robots, R1 and R2, on
       one master, each running formation.launch under its name, on simulated time. -->
  <arg name="plan_r1"/>
  <arg name="plan_r2" default="$(arg plan_r1)"/>
  <arg name="log_dir"/>
  <arg name="speed" default="2"/>
  <arg name="world" default=""/>
  <arg name="plan_origin" default=""/>
  <arg name="person_speed" default="1.2"/>
  <arg name="actuator_lag" default="0"/>
  <arg name="output" default="log"/>

  <include file="$(find choreo_runtime)/launch/sim_bridge.launch">
    <arg name="plan" value="$(arg plan_r1)"/>
    <arg name="world" value="$(arg world)"/>
    <arg name="speed" value="$(arg speed)"/>
    <arg name="output" value="$(arg output)"/>
  </include>

  <include file="$(find choreo_runtime)/launch/formation.launch">
    <arg name="role" value="R1"/>
    <arg name="robot" value="R1"/>
    <arg name="model" value="sim2d"/>
    <arg name="plan" value="$(arg plan_r1)"/>
    <arg name="plan_origin" value="$(arg plan_origin)"/>
    <arg name="run_log" value="$(arg log_dir)/R1.jsonl"/>
    <arg name="person_speed" value="$(arg person_speed)"/>
    <arg name="actuator_lag" value="$(arg actuator_lag)"/>
    <arg name="sound" value="log"/>
    <arg name="output" value="$(arg output)"/>
  </include>

  <include file="$(find choreo_runtime)/launch/formation.launch">
    <arg name="role" value="R2"/>
    <arg name="robot" value="R2"/>
    <arg name="model" value="sim2d"/>
    <arg name="plan" value="$(arg plan_r2)"/>
    <arg name="plan_origin" value="$(arg plan_origin)"/>
    <arg name="run_log" value="$(arg log_dir)/R2.jsonl"/>
    <arg name="person_speed" value="$(arg person_speed)"/>
    <arg name="actuator_lag" value="$(arg actuator_lag)"/>
    <arg name="sound" value="log"/>
    <arg name="output" value="$(arg output)"/>
  </include>
</launch>
