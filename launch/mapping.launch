<?xml version="1.0"?>
<!-- slam_gmapping-compatible mapping (report chapter 7): /scan + tf odom -> robot_footprint ->
     hokuyo  ->  /map, /map_metadata (latched), service /dynamic_map, tf map -> odom.
     roslaunch apf_explorer mapping.launch [scan_matching:=true|false]
     Save the map afterwards:  rosrun apf_explorer map_saver -f /abs/path/NAME -->
<launch>
  <arg name="config" default="" doc="absolute path of a YAML overlay, {node name: {parameter: value}}, loaded over the package's config/*.yaml and these arguments (README, Configuration); an unknown node or parameter ends the launch before any node starts; empty = none"/>
  <arg name="scan_topic" default="/scan" doc="the LaserScan topic to map from"/>
  <arg name="base_frame" default="robot_footprint" doc="the robot's base frame"/>
  <arg name="odom_frame" default="odom" doc="the odometry frame"/>
  <arg name="map_frame" default="map" doc="the map frame (tf map -> odom is published)"/>
  <arg name="scan_matching" default="true"
       doc="correct the odometry by matching each processed scan against the map so far"/>
  <arg name="transform_publish_period" default="0.05"
       doc="[s] period of tf map -> odom; 0 = do not publish it"/>
  <arg name="ns" default="/"
       doc="namespace of the node and of map, map_metadata, dynamic_map (a second instance, e.g. for comparisons, goes elsewhere)"/>
  <arg name="use_sim_time" default="true" doc="run on simulated time (/clock)"/>
  <arg name="clock_topic" default="/clock"
       doc="the topic the node takes simulated time from (mission.launch: the simulator's 20 Hz /sim/coarse_clock, all it needs)"/>

  <!-- checked while roslaunch reads this file, before anything starts (one line and
       exit 2 from check_config on an unknown node or parameter) -->
  <param if="$(eval config != '')" name="/apf_explorer/config" type="str"
         command="rosrun apf_explorer check_config mapping.launch $(arg config)"/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>

  <group ns="$(arg ns)">
  <node pkg="apf_explorer" type="slam_gmapping" name="slam_gmapping" output="screen">
    <remap from="/clock" to="$(arg clock_topic)"/>
    <rosparam command="load" file="$(find apf_explorer)/config/mapping.yaml"/>
    <param name="base_frame" value="$(arg base_frame)"/>
    <param name="odom_frame" value="$(arg odom_frame)"/>
    <param name="map_frame" value="$(arg map_frame)"/>
    <param name="scan_matching" value="$(arg scan_matching)"/>
    <param name="transform_publish_period" value="$(arg transform_publish_period)"/>
    <remap from="scan" to="$(arg scan_topic)"/>
  </node>
    <!-- last, so that its values win over the defaults and the arguments above -->
    <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
  </group>
</launch>
