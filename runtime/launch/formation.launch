<launch>
  <!-- One robot of a formation (thesis chapter 3, docs/runtime.md). Every robot of the show
       runs this, with its own role and the same plan file.

         roslaunch choreo_runtime formation.launch role:=R1 plan:=/home/show/plan.json

       With several robots on one ROS master (the simulator bridge, or robots sharing a master)
       give each a name: its topics and TF frames then carry it as a prefix (/R1/nav/cmd_vel,
       R1/base_link). -->
  <arg name="role" doc="this robot's role in the plan (its name in the scenario)"/>
  <arg name="plan" doc="absolute path of the compiled plan (choreo compile ... -o plan.json)"/>
  <arg name="robot" default="" doc="name prefix of topics and frames; empty alone on a master"/>
  <!-- The robot model: the start is refused when the plan wants another one for this role.
       Default: $CHOREO_ROBOT_MODEL, else from $HOSTNAME as the thesis did (husky-robot: husky,
       ctu-robot: tradr), else no check. -->
  <arg name="model" default="$(eval optenv('CHOREO_ROBOT_MODEL', {'husky-robot': 'husky', 'ctu-robot': 'tradr'}.get(optenv('HOSTNAME', ''), '')))"
       doc="husky, tradr, sim2d, ... (empty: no check)"/>
  <arg name="plan_origin" default=""
       doc="'x y yaw' (m, m, rad) of the plan frame in the shared map frame; empty: anchor where the robot stands"/>
  <arg name="controller" default="tracking" doc="tracking (default) or thesis"/>
  <arg name="rate_hz" default="20" doc="control rate, at least 10"/>
  <arg name="run_log" default="" doc="run log path; empty: $ROS_HOME/choreo/ROLE-DATE.jsonl"/>
  <arg name="sound" default="auto" doc="auto, sound_play, espeak-ng or log"/>
  <arg name="person_speed" default="1.2"
       doc="walking speed (m/s) assumed for people: how far sideways the stop lanes reach for them; 0: fixed lanes"/>
  <arg name="actuator_lag" default="0"
       doc="time constant (s) of the drive's first-order lag, if known: the tracking controller predicts over it"/>
  <arg name="check" default=""
       doc="empty: run the formation; network: only the network test; obstacles: only the LIDAR check"/>
  <arg name="output" default="screen"/>

  <group ns="$(eval arg('robot') or '/')">
    <!-- The thesis's robot size parameters, for obstacle_detection (formation_member takes
         the size from the plan). Unknown models get the 2D simulator's 1.2 x 0.6 m. -->
    <param name="length" value="$(eval {'husky': 0.99, 'tradr': 0.73}.get(arg('model'), 1.2))"/>
    <param name="width" value="$(eval {'husky': 0.67, 'tradr': 0.60}.get(arg('model'), 0.6))"/>

    <node if="$(eval arg('check') == '')" pkg="choreo_runtime" type="formation_member"
          name="formation_member" output="$(arg output)" required="true">
      <param name="plan" value="$(arg plan)"/>
      <param name="role" value="$(arg role)"/>
      <param name="robot" value="$(arg robot)"/>
      <param name="model" value="$(arg model)"/>
      <param name="plan_origin" value="$(arg plan_origin)"/>
      <param name="controller" value="$(arg controller)"/>
      <param name="rate_hz" value="$(arg rate_hz)"/>
      <param name="run_log" value="$(arg run_log)"/>
      <param name="sound" value="$(arg sound)"/>
      <param name="person_speed" value="$(arg person_speed)"/>
      <param name="actuator_lag" value="$(arg actuator_lag)"/>
    </node>

    <node if="$(eval arg('check') == 'network')" pkg="choreo_runtime" type="network_test"
          name="network_test" output="$(arg output)">
      <param name="plan" value="$(arg plan)"/>
      <param name="role" value="$(arg role)"/>
      <param name="robot" value="$(arg robot)"/>
    </node>

    <node if="$(eval arg('check') == 'obstacles')" pkg="choreo_runtime" type="obstacle_detection"
          name="obstacle_detection" output="$(arg output)">
      <param name="robot" value="$(arg robot)"/>
      <param name="person_speed" value="$(arg person_speed)"/>
    </node>
  </group>
</launch>
