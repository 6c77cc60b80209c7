<?xml version="1.0"?>
<!-- The whole mission: simulator, robot_state_publisher, odometry, ArUco, navigation, mapping,
     paths for rviz, and the mission supervisor (run folder, bag, map, result, report).
     roslaunch apf_explorer mission.launch [marker_id:=26] [rviz:=true] [record:=true]
     marker_id defaults to 8 (the worst case, issue 5); marker_id:=ask asks on the terminal as the
     original did (roslaunch ignores an empty marker_id:="" and would use the default).
     The launch ends when the mission ends; the outcome is in <run_dir>/result.json. -->
<launch>
  <arg name="config" default="" doc="absolute path of a YAML overlay, {node name: {parameter: value}}, loaded over the package's config/*.yaml and these arguments (README, Configuration); an unknown node or parameter ends the launch before any node starts; empty = none"/>
  <arg name="marker_id" default="8" doc="id of the marker to find (0..1023: 582 room 1, 26 room 2, 8 room 3; default 8, the worst case); ask (or empty, from an including launch file) = ask on the terminal as the original did; roslaunch ignores marker_id:=&quot;&quot; on its command line"/>
  <arg name="world" default="$(find apf_explorer)/worlds/rooms.world" doc="SDF world file"/>
  <arg name="gui" default="false" doc="open PyBullet's window (needs a display)"/>
  <arg name="rviz" default="false" doc="start rviz with rviz/mission.rviz"/>
  <arg name="record" default="false" doc="record a bag (topics of config/record.yaml) into the run folder"/>
  <arg name="record_images" default="false" doc="also record the camera and ArUco result images (large)"/>
  <arg name="record_tf" default="false" doc="also record /tf and /tf_static (to replay the bag in rviz; the analysis does not read them)"/>
  <arg name="record_full_rate" default="false" doc="record every message of every topic; false: the high-rate topics at the rates of config/record.yaml's rates (what the analysis reads)"/>
  <arg name="bag" default="" doc="path of the recorded bag; empty = mission.bag in the run folder (analysed at the end: report.md and figures)"/>
  <arg name="real_time_factor" default="1.0" doc="1 real time, 0 as fast as possible, 2 twice real time"/>
  <arg name="odometry" default="imu" doc="odometry yaw source: imu (the report's) or passive (encoders only)"/>
  <arg name="calibration_file" default="" doc="UMBmark calibration YAML for the odometry; empty = none"/>
  <arg name="profile" default="default" doc="navigation parameter profile: default (tuned) or report (the report's exact gains)"/>
  <arg name="result_file" default="" doc="the navigation node's JSON result; empty = navigation_result.json in the run folder (the supervisor writes result.json there in any case)"/>
  <arg name="seed" default="0" doc="sensor noise and random-escape seed"/>
  <arg name="x" default="" doc="spawn x [m]; empty = the world's spawn pose (its mission file NAME.mission.yaml; rooms.world: 0 0 0)"/>
  <arg name="y" default="" doc="spawn y [m]; empty = the world's"/>
  <arg name="yaw" default="" doc="spawn yaw [rad]; empty = the world's"/>
  <arg name="run_dir" default="" doc="folder for result.json, bag, map and report; empty = runs/date-time"/>
  <arg name="mapping" default="true" doc="run the slam_gmapping-compatible mapping node"/>
  <arg name="lockstep_topics" default="[/navigation/setpoint]"
       doc="topics the simulator waits for, so a loaded machine gives the same run; [] = free running (the controller holds its setpoint until it has /odom within 30 ms, so the setpoint holds the simulator for the odometry too)"/>
  <arg name="lockstep_frame_topics" default="[/aruco_marker_publisher/processed]"
       doc="topics the simulator waits for once per camera frame: the ArUco node is handed every frame however loaded the machine is (it is never more than one frame behind); [] = the detector runs free and drops the frames it is late for"/>
  <arg name="sim_config" default="$(find apf_explorer)/config/sim.yaml"
       doc="the simulator's parameter file (rates, sensors, noise, camera renderer)"/>
  <arg name="faults" default=""
       doc="absolute path of a fault schedule YAML run by the fault_injector node (config/faults.yaml shows the format); empty = no faults"/>

  <!-- checked while roslaunch reads this file, before anything starts (one line and
       exit 2 from check_config on an unknown node or parameter) -->
  <param if="$(eval config != '')" name="/apf_explorer/config" type="str"
         command="rosrun apf_explorer check_config mission.launch $(arg config)"/>

  <include file="$(find apf_explorer)/launch/sim.launch">
    <arg name="world" value="$(arg world)"/>
    <arg name="gui" value="$(arg gui)"/>
    <arg name="x" value="$(arg x)"/>
    <arg name="y" value="$(arg y)"/>
    <arg name="yaw" value="$(arg yaw)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="lockstep_topics" value="$(arg lockstep_topics)"/>
    <arg name="lockstep_frame_topics" value="$(arg lockstep_frame_topics)"/>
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
  <include file="$(find apf_explorer)/launch/aruco.launch"/>
  <include if="$(arg mapping)" file="$(find apf_explorer)/launch/mapping.launch">
    <arg name="clock_topic" value="/sim/coarse_clock"/>   <!-- 20 Hz: /clock is 100 Hz -->
  </include>
  <!-- not required here: the supervisor ends the launch once it has saved the results -->
  <include file="$(find apf_explorer)/launch/navigation.launch">
    <arg name="marker_id" value="$(arg marker_id)"/>
    <arg name="world" value="$(arg world)"/>
    <arg name="profile" value="$(arg profile)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="required" value="false"/>
    <arg name="result_file" value="$(eval result_file if result_file else (run_dir + '/navigation_result.json' if run_dir else ''))"/>
  </include>

  <!-- the simulator's 20 Hz /sim/coarse_clock is all these two need (/clock: 100 Hz) -->
  <node pkg="apf_explorer" type="path_publisher" name="path_publisher">
    <remap from="/clock" to="/sim/coarse_clock"/>
    <rosparam command="load" file="$(find apf_explorer)/config/paths.yaml"/>
  </node>

  <!-- off by default; required: a bad schedule (one-line error) ends the launch -->
  <node if="$(eval faults != '')" pkg="apf_explorer" type="fault_injector" name="fault_injector"
        output="screen" required="true">
    <rosparam command="load" file="$(find apf_explorer)/config/faults.yaml"/>
    <param name="schedule" type="str" value="$(arg faults)"/>
  </node>

  <node pkg="apf_explorer" type="mission_supervisor" name="mission_supervisor" output="screen"
        required="true">
    <remap from="/clock" to="/sim/coarse_clock"/>
    <rosparam command="load" file="$(find apf_explorer)/config/supervisor.yaml"/>
    <param name="run_dir" type="str" value="$(arg run_dir)"/>
    <param name="record" value="$(arg record)"/>
    <param name="record_images" value="$(arg record_images)"/>
    <param name="record_tf" value="$(arg record_tf)"/>
    <param name="record_full_rate" value="$(arg record_full_rate)"/>
    <param name="bag" type="str" value="$(arg bag)"/>
    <param name="save_map" value="$(arg mapping)"/>
    <param name="record_config" type="str" value="$(find apf_explorer)/config/record.yaml"/>
  </node>

  <group if="$(arg rviz)">
    <node pkg="rviz" type="rviz" name="rviz" args="-d $(find apf_explorer)/rviz/mission.rviz"/>
  </group>
  <!-- last, so that its values win over the defaults and the arguments above -->
  <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
</launch>
