<launch>
  <!-- The pre-show checks on one master, in real time: network_test for R1 and R2, and
       obstacle_detection for R1 (formation.launch check:=network / check:=obstacles). -->
  <arg name="plan"/>
  <arg name="output" default="log"/>
  <include file="$(find choreo_runtime)/launch/formation.launch">
    <arg name="role" value="R1"/>
    <arg name="robot" value="R1"/>
    <arg name="model" value="sim2d"/>
    <arg name="plan" value="$(arg plan)"/>
    <arg name="check" value="network"/>
    <arg name="output" value="$(arg output)"/>
  </include>
  <include file="$(find choreo_runtime)/launch/formation.launch">
    <arg name="role" value="R2"/>
    <arg name="robot" value="R2"/>
    <arg name="model" value="sim2d"/>
    <arg name="plan" value="$(arg plan)"/>
    <arg name="check" value="network"/>
    <arg name="output" value="$(arg output)"/>
  </include>
  <include file="$(find choreo_runtime)/launch/formation.launch">
    <arg name="role" value="R1"/>
    <arg name="robot" value="R1"/>
    <arg name="model" value="sim2d"/>
    <arg name="plan" value="$(arg plan)"/>
    <arg name="check" value="obstacles"/>
    <arg name="output" value="$(arg output)"/>
  </include>
</launch>
