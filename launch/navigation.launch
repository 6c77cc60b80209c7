<?xml version="1.0"?>
<!-- The mobile_navigation_node: APF planner + I/O-linearization controller + marker-search mission.
     roslaunch apf_explorer navigation.launch marker_id:=8 [profile:=report] [result_file:=/abs/result.json]
     Needs /odom (odometry.launch), /scan and the simulator's wheel controllers (sim.launch), and
     /aruco_marker_publisher/markers_list. The node is required: when the mission ends, the launch ends. -->
<launch>
  <arg name="config" default="" doc="absolute path of a YAML overlay, {node name: {parameter: value}}, loaded over the package's config/*.yaml and these arguments (README, Configuration); an unknown node or parameter ends the launch before any node starts; empty = none"/>
  <arg name="marker_id" default=""
       doc="id of the marker to find (integer 0..1023, e.g. 8, 26 or 582); empty or ask = ask on the terminal"/>
  <arg name="profile" default="default"
       doc="parameter profile: default (tuned, config/navigation.yaml) or report (the report's exact gains)"/>
  <arg name="result_file" default="" doc="absolute path of the JSON result written at the end; empty = none"/>
  <arg name="seed" default="0" doc="seed of the random local-minimum escapes"/>
  <arg name="world" default="$(find apf_explorer)/worlds/rooms.world"
       doc="the world file: its mission file (NAME.mission.yaml beside it) gives the rooms and the base, unless the node's rooms / base parameters are set (config:=)"/>
  <arg name="navigation_config" default="$(find apf_explorer)/config/navigation.yaml"
       doc="the node's parameter file (replaces config/navigation.yaml; config:= overlays single values)"/>
  <arg name="required" default="true" doc="end the whole launch when the mission ends"/>

  <!-- checked while roslaunch reads this file, before anything starts (one line and
       exit 2 from check_config on an unknown node or parameter) -->
  <param if="$(eval config != '')" name="/apf_explorer/config" type="str"
         command="rosrun apf_explorer check_config navigation.launch $(arg config)"/>

  <node pkg="apf_explorer" type="navigation" name="mobile_navigation_node" output="screen"
        required="$(arg required)">
    <rosparam command="load" file="$(arg navigation_config)"/>
    <param name="marker_id" type="str" value="$(arg marker_id)"/>
    <param name="profile" type="str" value="$(arg profile)"/>
    <param name="result_file" type="str" value="$(arg result_file)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="world" type="str" value="$(arg world)"/>
  </node>
  <!-- last, so that its values win over the defaults and the arguments above -->
  <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
</launch>
