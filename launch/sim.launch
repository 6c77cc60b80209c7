<launch>
  <!-- The simulated world and robot: PyBullet standing in for Gazebo and its plugins. -->
  <arg name="config" default="" doc="absolute path of a YAML overlay, {node name: {parameter: value}}, loaded over the package's config/*.yaml and these arguments (README, Configuration); an unknown node or parameter ends the launch before any node starts; empty = none"/>
  <arg name="world" default="$(find apf_explorer)/worlds/rooms.world"
       doc="SDF .world file to load (the subset documented in worlds/README.md)"/>
  <arg name="gui" default="false" doc="open PyBullet's window (needs a display)"/>
  <arg name="x" default="" doc="spawn x [m] in the world frame; empty = the world's spawn pose (its mission file NAME.mission.yaml; 0 without one)"/>
  <arg name="y" default="" doc="spawn y [m] in the world frame; empty = the world's"/>
  <arg name="yaw" default="" doc="spawn yaw [rad]; empty = the world's"/>
  <arg name="real_time_factor" default="1.0"
       doc="pacing: 1 real time, 0 as fast as the machine can, 3 three times real time"/>
  <arg name="seed" default="0" doc="sensor noise seed"/>
  <arg name="lockstep_topics" default="[]"
       doc="YAML list of topics (with headers) the simulator waits for, e.g. [/odom]; [] = free running"/>
  <arg name="lockstep_frame_topics" default="[]"
       doc="YAML list of lockstep topics published once per camera frame (a vision node's frame-processed stamp, e.g. [/aruco_marker_publisher/processed]): the simulator never runs more than a camera period ahead of them, so such a node sees every frame; [] = none"/>
  <arg name="sim_config" default="$(find apf_explorer)/config/sim.yaml"
       doc="simulator parameters file"/>
  <arg name="sim_overlay" default=""
       doc="optional YAML of simulator parameters loaded over sim_config (bench/square: the true wheel geometry); empty = none"/>

  <!-- checked while roslaunch reads this file, before anything starts (one line and
       exit 2 from check_config on an unknown node or parameter) -->
  <param if="$(eval config != '')" name="/apf_explorer/config" type="str"
         command="rosrun apf_explorer check_config sim.launch $(arg config)"/>

  <param name="/use_sim_time" value="true"/>
  <!-- roscore's rosout subscribes to /clock under simulated time, yet stamps nothing with
       it (it forwards each log message with its own header): /clock at 1 Hz to it
       (apf_explorer.simrate: the simulator's publisher reads a subscriber's
       ~subscribe_rates as it connects), 99 sends per simulated second fewer; every other
       subscriber gets every tick. -->
  <param name="/rosout/subscribe_rates" value='{"/clock": 1.0}'/>
  <include file="$(find apf_explorer)/launch/robot_description.launch"/>

  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher">
    <remap from="/clock" to="/sim/coarse_clock"/>   <!-- 20 Hz: its stamps come with /joint_states -->
    <param name="publish_frequency" value="50.0"/>
    <!-- /joint_states at 10 Hz to this node (apf_explorer.simrate: the simulator's
         publisher reads a subscriber's ~subscribe_rates), so the wheels' /tf is 10 Hz:
         only rviz draws the wheels, and every /tf message wakes every /tf subscriber
         (navigation, mapper, rviz). Every other subscriber gets /joint_states at 50 Hz. -->
    <param name="subscribe_rates" value='{"/joint_states": 10.0}'/>
  </node>

  <node pkg="apf_explorer" type="sim" name="sim" output="screen" required="true">
    <rosparam command="load" file="$(arg sim_config)"/>
    <rosparam if="$(eval sim_overlay != '')" command="load" file="$(arg sim_overlay)"/>
    <rosparam command="load" file="$(find apf_explorer)/config/controllers.yaml"/>
    <param name="world" value="$(arg world)"/>
    <param name="gui" value="$(arg gui)"/>
    <!-- the spawn pose: the arguments, else the world's mission file -->
    <param if="$(eval x != '')" name="x" value="$(arg x)"/>
    <param if="$(eval x == '')" name="x" type="double"
           command="python3 -m apf_explorer.worlds.mission --spawn x $(arg world)"/>
    <param if="$(eval y != '')" name="y" value="$(arg y)"/>
    <param if="$(eval y == '')" name="y" type="double"
           command="python3 -m apf_explorer.worlds.mission --spawn y $(arg world)"/>
    <param if="$(eval yaw != '')" name="yaw" value="$(arg yaw)"/>
    <param if="$(eval yaw == '')" name="yaw" type="double"
           command="python3 -m apf_explorer.worlds.mission --spawn yaw $(arg world)"/>
    <param name="real_time_factor" value="$(arg real_time_factor)"/>
    <param name="seed" value="$(arg seed)"/>
    <rosparam param="lockstep_topics" subst_value="true">$(arg lockstep_topics)</rosparam>
    <rosparam param="lockstep_frame_topics" subst_value="true">$(arg lockstep_frame_topics)</rosparam>
  </node>
  <!-- last, so that its values win over the defaults and the arguments above -->
  <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
</launch>
