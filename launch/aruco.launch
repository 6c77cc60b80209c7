<?xml version="1.0"?>
<!-- ArUco marker publisher (aruco_ros's marker_publisher interface) on the simulator's RGB camera.
     roslaunch apf_explorer aruco.launch [marker_size:=0.09] [reference_frame:=robot_footprint]
     Outputs: /aruco_marker_publisher/markers_list, markers, result, debug. -->
<launch>
  <arg name="config" default="" doc="absolute path of a YAML overlay, {node name: {parameter: value}}, loaded over the package's config/*.yaml and these arguments (README, Configuration); an unknown node or parameter ends the launch before any node starts; empty = none"/>
  <arg name="marker_size" default="0.09"
       doc="printed side of the markers [m], black border included (the original's aruco.launch: 0.09)"/>
  <arg name="dictionary" default="DICT_ARUCO_ORIGINAL"
       doc="OpenCV predefined ArUco dictionary name"/>
  <arg name="reference_frame" default=""
       doc="frame of the ~markers poses, via tf2; empty = the camera frame"/>
  <arg name="camera_frame" default=""
       doc="camera frame of the poses; empty = the image's header.frame_id"/>
  <arg name="image" default="/camera/rgb/image_raw" doc="image topic remapped to the node's 'image'"/>
  <arg name="camera_info" default="/camera/rgb/camera_info"
       doc="camera_info topic remapped to the node's 'camera_info'"/>
  <arg name="aruco_config" default="$(find apf_explorer)/config/aruco.yaml"
       doc="detector parameters file (replaces config/aruco.yaml; config:= overlays single values)"/>
  <arg name="use_sim_time" default="true" doc="run on simulated time (/clock from the simulator)"/>
  <arg name="clock_topic" default="/sim/coarse_clock"
       doc="the topic the node takes simulated time from: the simulator's /sim/coarse_clock (20 Hz, all this node needs; /clock runs at 100 Hz), or /clock with another time source (rosbag play --clock, another simulator)"/>

  <!-- checked while roslaunch reads this file, before anything starts (one line and
       exit 2 from check_config on an unknown node or parameter) -->
  <param if="$(eval config != '')" name="/apf_explorer/config" type="str"
         command="rosrun apf_explorer check_config aruco.launch $(arg config)"/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>

  <node pkg="apf_explorer" type="aruco_marker_publisher" name="aruco_marker_publisher" output="screen">
    <remap from="/clock" to="$(arg clock_topic)"/>
    <rosparam command="load" file="$(arg aruco_config)"/>
    <remap from="image" to="$(arg image)"/>
    <remap from="camera_info" to="$(arg camera_info)"/>
    <param name="marker_size" value="$(arg marker_size)"/>
    <param name="dictionary" type="str" value="$(arg dictionary)"/>
    <param name="reference_frame" type="str" value="$(arg reference_frame)"/>
    <param name="camera_frame" type="str" value="$(arg camera_frame)"/>
  </node>
  <!-- last, so that its values win over the defaults and the arguments above -->
  <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
</launch>
