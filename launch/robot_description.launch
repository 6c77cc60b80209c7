<launch>
  <!-- The robot description (nominal geometry) for robot_state_publisher and rviz,
       rendered from the xacro by the pip xacro on PATH (source env.sh). -->
  <param name="robot_description"
         command="xacro '$(find apf_explorer)/urdf/robot.urdf.xacro'"/>
</launch>
