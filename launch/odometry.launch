<?xml version="1.0"?>
<!-- Wheel-encoder (+ IMU yaw) odometry: /diff_wheels/vel, /imu -> /odom, tf odom -> robot_footprint.
     roslaunch apf_explorer odometry.launch [odometry:=imu|passive] [calibration_file:=/abs/path.yaml] -->
<launch>
  <arg name="config" default="" doc="absolute path of a YAML overlay, {node name: {parameter: value}}, loaded over the package's config/*.yaml and these arguments (README, Configuration); an unknown node or parameter ends the launch before any node starts; empty = none"/>
  <arg name="odometry" default="imu"
       doc="yaw source: imu (yaw from the /imu orientation, as the report) or passive (wheel encoders only)"/>
  <arg name="calibration_file" default=""
       doc="absolute path of a UMBmark calibration YAML (apf_explorer.odometry.umbmark); empty = none"/>
  <arg name="x" default="" doc="initial x [m] in the odom frame (the spawn pose; report eq. 11); empty = the spawn pose of world's mission file (0 without a world or mission file)"/>
  <arg name="y" default="" doc="initial y [m] (report eq. 12); empty = the world's"/>
  <arg name="yaw" default="" doc="initial yaw [rad] (report eq. 13); empty = the world's"/>
  <arg name="world" default="" doc="the world file whose mission file gives the initial pose when x, y, yaw are empty; empty = none (0 0 0)"/>
  <arg name="use_sim_time" default="true"
       doc="run on simulated time (/clock from the simulator)"/>

  <arg name="clock_topic" default="/sim/fine_clock"
       doc="the topic the node takes simulated time from: the simulator's /sim/fine_clock (200 Hz; its /clock runs at the 100 Hz of the navigation's loops), or /clock with another time source (rosbag play --clock, another simulator)"/>

  <!-- checked while roslaunch reads this file, before anything starts (one line and
       exit 2 from check_config on an unknown node or parameter) -->
  <param if="$(eval config != '')" name="/apf_explorer/config" type="str"
         command="rosrun apf_explorer check_config odometry.launch $(arg config)"/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>

  <node pkg="apf_explorer" type="odometry" name="odometry" output="screen">
    <remap from="/clock" to="$(arg clock_topic)"/>
    <rosparam command="load" file="$(find apf_explorer)/config/odometry.yaml"/>
    <param name="yaw_source" value="imu" if="$(eval odometry == 'imu')"/>
    <param name="yaw_source" value="encoders" if="$(eval odometry == 'passive')"/>
    <!-- Anything else reaches the node unchanged and is refused there with one line. -->
    <param name="yaw_source" value="$(arg odometry)"
           unless="$(eval odometry in ('imu', 'passive'))"/>
    <param name="calibration_file" type="str" value="$(arg calibration_file)"/>
    <!-- the spawn pose: the arguments, else the world's mission file -->
    <param if="$(eval x != '')" name="initial_x" value="$(arg x)"/>
    <param if="$(eval x == '' and world == '')" name="initial_x" value="0.0"/>
    <param if="$(eval x == '' and world != '')" name="initial_x" type="double"
           command="python3 -m apf_explorer.worlds.mission --spawn x $(arg world)"/>
    <param if="$(eval y != '')" name="initial_y" value="$(arg y)"/>
    <param if="$(eval y == '' and world == '')" name="initial_y" value="0.0"/>
    <param if="$(eval y == '' and world != '')" name="initial_y" type="double"
           command="python3 -m apf_explorer.worlds.mission --spawn y $(arg world)"/>
    <param if="$(eval yaw != '')" name="initial_yaw" value="$(arg yaw)"/>
    <param if="$(eval yaw == '' and world == '')" name="initial_yaw" value="0.0"/>
    <param if="$(eval yaw == '' and world != '')" name="initial_yaw" type="double"
           command="python3 -m apf_explorer.worlds.mission --spawn yaw $(arg world)"/>
  </node>
  <!-- last, so that its values win over the defaults and the arguments above -->
  <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
</launch>
