<?xml version="1.0"?>
<!-- A minimal mission: simulator + odometry + navigation (no camera pipeline, mapping or rviz).
     roslaunch apf_explorer mission_core.launch [marker_id:=26] [real_time_factor:=0]
     The marker ids come from /aruco_marker_publisher/markers_list, which this file does not start
     (launch/mission.launch adds the ArUco node; the tests a marker double). The navigation watches
     that list like /odom and /scan: without a publisher the robot stays stopped and the mission
     ends aborted after max_stale_time. Ends when the navigation node ends. -->
<launch>
  <arg name="config" default="" doc="absolute path of a YAML overlay, {node name: {parameter: value}}, loaded over the package's config/*.yaml and these arguments (README, Configuration); an unknown node or parameter ends the launch before any node starts; empty = none"/>
  <arg name="marker_id" default="8" doc="id of the marker to find (0..1023; default 8, the worst case); ask (or empty, from an including launch file) = ask on the terminal"/>
  <arg name="world" default="$(find apf_explorer)/worlds/rooms.world" doc="SDF world file"/>
  <arg name="gui" default="false" doc="open PyBullet's window (needs a display)"/>
  <arg name="x" default="" doc="spawn x [m]; empty = the world's spawn pose (its mission file NAME.mission.yaml; rooms.world: 0 0 0)"/>
  <arg name="y" default="" doc="spawn y [m]; empty = the world's"/>
  <arg name="yaw" default="" doc="spawn yaw [rad]; empty = the world's"/>
  <arg name="real_time_factor" default="1.0" doc="1 real time, 0 as fast as possible"/>
  <arg name="odometry" default="imu" doc="odometry yaw source: imu or passive"/>
  <arg name="seed" default="0" doc="sensor noise and random-escape seed"/>
  <arg name="profile" default="default" doc="navigation parameter profile: default or report"/>
  <arg name="result_file" default="" doc="absolute path of the JSON result; empty = none"/>
  <arg name="required" default="true" doc="end the whole launch when the navigation ends (a rostest keeps it running for its test node: false)"/>
  <arg name="calibration_file" default="" doc="UMBmark calibration YAML for the odometry; empty = none"/>
  <arg name="sim_config" default="$(find apf_explorer)/config/sim.yaml"
       doc="the simulator's parameter file (rates, sensors, noise, camera renderer)"/>
  <arg name="lockstep_topics" default="[/navigation/setpoint]"
       doc="topics the simulator waits for, so a loaded machine gives the same run; [] = free running (the controller holds its setpoint until it has /odom within 30 ms, so the setpoint holds the simulator for the odometry too)"/>

  <!-- checked while roslaunch reads this file, before anything starts (one line and
       exit 2 from check_config on an unknown node or parameter) -->
  <param if="$(eval config != '')" name="/apf_explorer/config" type="str"
         command="rosrun apf_explorer check_config mission_core.launch $(arg config)"/>

  <include file="$(find apf_explorer)/launch/sim.launch">
    <arg name="world" value="$(arg world)"/>
    <arg name="gui" value="$(arg gui)"/>
    <arg name="x" value="$(arg x)"/>
    <arg name="y" value="$(arg y)"/>
    <arg name="yaw" value="$(arg yaw)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="lockstep_topics" value="$(arg lockstep_topics)"/>
    <arg name="sim_config" value="$(arg sim_config)"/>
  </include>
  <include file="$(find apf_explorer)/launch/odometry.launch">
    <arg name="odometry" value="$(arg odometry)"/>
    <arg name="world" value="$(arg world)"/>
    <arg name="calibration_file" value="$(arg calibration_file)"/>
    <arg name="x" value="$(arg x)"/>
    <arg name="y" value="$(arg y)"/>
    <arg name="yaw" value="$(arg yaw)"/>
  </include>
  <include file="$(find apf_explorer)/launch/navigation.launch">
    <arg name="marker_id" value="$(arg marker_id)"/>
    <arg name="world" value="$(arg world)"/>
    <arg name="profile" value="$(arg profile)"/>
    <arg name="result_file" value="$(arg result_file)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="required" value="$(arg required)"/>
  </include>
  <!-- last, so that its values win over the defaults and the arguments above -->
  <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
</launch>
