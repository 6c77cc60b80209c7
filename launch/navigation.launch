<?xml version="1.0"?>
<!-- The mobile_navigation_node: APF planner + I/O-linearization controller + marker-search mission.
     roslaunch apf_explorer navigation.launch marker_id:=8 [profile:=report] [result_file:=/abs/result.json]
     Needs /odom (odometry.launch), /scan and the simulator's wheel controllers (sim.launch), and
     /aruco_marker_publisher/markers_list. The node is required: when the mission ends, the launch ends. -->
<launch>
  <arg name="marker_id" default=""
       doc="id of the marker to find (integer 0..1023, e.g. 8, 26 or 582); empty or ask = ask on the terminal"/>
  <arg name="profile" default="default"
       doc="parameter profile: default (tuned, config/navigation.yaml) or report (the report's exact gains)"/>
  <arg name="result_file" default="" doc="absolute path of the JSON result written at the end; empty = none"/>
  <arg name="seed" default="0" doc="seed of the random local-minimum escapes"/>
  <arg name="config" default="$(find apf_explorer)/config/navigation.yaml" doc="parameters file"/>
  <arg name="required" default="true" doc="end the whole launch when the mission ends"/>

  <node pkg="apf_explorer" type="navigation" name="mobile_navigation_node" output="screen"
        required="$(arg required)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="marker_id" type="str" value="$(arg marker_id)"/>
    <param name="profile" type="str" value="$(arg profile)"/>
    <param name="result_file" type="str" value="$(arg result_file)"/>
    <param name="seed" value="$(arg seed)"/>
  </node>
</launch>
