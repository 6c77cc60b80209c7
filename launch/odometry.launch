<?xml version="1.0"?>
<!-- Wheel-encoder (+ IMU yaw) odometry: /diff_wheels/vel, /imu -> /odom, tf odom -> robot_footprint.
     roslaunch apf_explorer odometry.launch [odometry:=imu|passive] [calibration_file:=/abs/path.yaml] -->
<launch>
  <arg name="config" default="" doc="absolute path of a YAML overlay, {node name: {parameter: value}}, loaded over the package's config/*.yaml and these arguments (README, Configuration); an unknown node or parameter ends the launch before any node starts; empty = none"/>
  <arg name="odometry" default="imu"
       doc="yaw source: imu (yaw from the /imu orientation, as the report) or passive (wheel encoders only)"/>
  <arg name="calibration_file" default=""
       doc="absolute path of a UMBmark calibration YAML (apf_explorer.odometry.umbmark); empty = none"/>
  <arg name="x" default="0.0" doc="initial x [m] in the odom frame (the spawn pose; report eq. 11)"/>
  <arg name="y" default="0.0" doc="initial y [m] (report eq. 12)"/>
  <arg name="yaw" default="0.0" doc="initial yaw [rad] (report eq. 13)"/>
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
    <param name="initial_x" value="$(arg x)"/>
    <param name="initial_y" value="$(arg y)"/>
    <param name="initial_yaw" value="$(arg yaw)"/>
  </node>
  <!-- last, so that its values win over the defaults and the arguments above -->
  <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
</launch>
