<?xml version="1.0"?>
<!--
  Pioneer 2dx-like differential-drive robot of apf_explorer (technical report ch. 2,
  original-world.md "Robot"). The same description feeds PyBullet (the sim node renders
  it with the true geometry arguments) and robot_state_publisher (nominal geometry).

  Frames: robot_footprint (on the ground, the base frame) -> chassis -> left_wheel,
  right_wheel (continuous, axis y), front_caster, back_caster, camera ->
  camera_link_optical, hokuyo, imu.
-->
<robot name="pioneer2dx_apf" xmlns:xacro="http://www.ros.org/wiki/xacro">

  <!-- Geometry [m] and masses [kg]; the arguments let the sim build a robot whose true
       wheels differ from the nominal ones (systematic odometry errors, report ch. 4). -->
  <xacro:arg name="wheel_separation" default="0.4"/>
  <xacro:arg name="left_wheel_radius" default="0.1"/>
  <xacro:arg name="right_wheel_radius" default="0.1"/>

  <xacro:property name="sep" value="$(arg wheel_separation)"/>
  <xacro:property name="r_left" value="$(arg left_wheel_radius)"/>
  <xacro:property name="r_right" value="$(arg right_wheel_radius)"/>
  <xacro:property name="chassis_l" value="0.4"/>
  <xacro:property name="chassis_w" value="0.2"/>
  <xacro:property name="chassis_h" value="0.1"/>
  <xacro:property name="chassis_z" value="0.1"/>     <!-- chassis centre above ground -->
  <xacro:property name="wheel_w" value="0.05"/>
  <xacro:property name="caster_r" value="0.05"/>
  <xacro:property name="caster_x" value="0.15"/>
  <!-- 9 kg in all, as the report's table: chassis 7.6, wheels 0.6 each, casters 0.1 each -->
  <xacro:property name="chassis_m" value="7.6"/>
  <xacro:property name="wheel_m" value="0.6"/>
  <xacro:property name="caster_m" value="0.1"/>

  <material name="blue"><color rgba="0.15 0.3 0.7 1"/></material>
  <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <material name="red"><color rgba="0.8 0.1 0.1 1"/></material>

  <link name="robot_footprint"/>

  <joint name="robot_footprint_joint" type="fixed">
    <parent link="robot_footprint"/>
    <child link="chassis"/>
    <origin xyz="0 0 ${chassis_z}" rpy="0 0 0"/>
  </joint>

  <link name="chassis">
    <inertial>
      <mass value="${chassis_m}"/>
      <origin xyz="0 0 0"/>
      <inertia ixx="${chassis_m * (chassis_w**2 + chassis_h**2) / 12}" ixy="0" ixz="0"
               iyy="${chassis_m * (chassis_l**2 + chassis_h**2) / 12}" iyz="0"
               izz="${chassis_m * (chassis_l**2 + chassis_w**2) / 12}"/>
    </inertial>
    <collision>
      <geometry><box size="${chassis_l} ${chassis_w} ${chassis_h}"/></geometry>
    </collision>
    <visual>
      <geometry><box size="${chassis_l} ${chassis_w} ${chassis_h}"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <!-- Casters: separate links so the sim can give them no friction (they are passive). -->
  <xacro:macro name="caster" params="name x">
    <joint name="${name}_joint" type="fixed">
      <parent link="chassis"/>
      <child link="${name}"/>
      <origin xyz="${x} 0 ${caster_r - chassis_z}" rpy="0 0 0"/>
    </joint>
    <link name="${name}">
      <inertial>
        <mass value="${caster_m}"/>
        <inertia ixx="${0.4 * caster_m * caster_r**2}" ixy="0" ixz="0"
                 iyy="${0.4 * caster_m * caster_r**2}" iyz="0" izz="${0.4 * caster_m * caster_r**2}"/>
      </inertial>
      <collision><geometry><sphere radius="${caster_r}"/></geometry></collision>
      <visual><geometry><sphere radius="${caster_r}"/></geometry><material name="grey"/></visual>
    </link>
  </xacro:macro>
  <xacro:caster name="front_caster" x="${caster_x}"/>
  <xacro:caster name="back_caster" x="${-caster_x}"/>

  <!-- Driven wheels: cylinders along the joint's y axis; centre at the wheel radius above
       the ground, so a larger true radius lifts that side as a real tyre would. -->
  <xacro:macro name="wheel" params="side y radius">
    <joint name="${side}_wheel_hinge" type="continuous">
      <parent link="chassis"/>
      <child link="${side}_wheel"/>
      <origin xyz="0 ${y} ${radius - chassis_z}" rpy="0 0 0"/>
      <axis xyz="0 1 0"/>
      <limit effort="100" velocity="100"/>
    </joint>
    <link name="${side}_wheel">
      <inertial>
        <mass value="${wheel_m}"/>
        <origin xyz="0 0 0" rpy="${pi/2} 0 0"/>
        <inertia ixx="${wheel_m * (3 * radius**2 + wheel_w**2) / 12}" ixy="0" ixz="0"
                 iyy="${wheel_m * (3 * radius**2 + wheel_w**2) / 12}" iyz="0"
                 izz="${wheel_m * radius**2 / 2}"/>
      </inertial>
      <collision>
        <origin xyz="0 0 0" rpy="${pi/2} 0 0"/>
        <geometry><cylinder radius="${radius}" length="${wheel_w}"/></geometry>
      </collision>
      <visual>
        <origin xyz="0 0 0" rpy="${pi/2} 0 0"/>
        <geometry><cylinder radius="${radius}" length="${wheel_w}"/></geometry>
        <material name="black"/>
      </visual>
    </link>
  </xacro:macro>
  <xacro:wheel side="left" y="${sep / 2}" radius="${r_left}"/>
  <xacro:wheel side="right" y="${-sep / 2}" radius="${r_right}"/>

  <!-- RGB-D camera at the front face (0.2 ahead of the chassis centre). -->
  <joint name="camera_joint" type="fixed">
    <parent link="chassis"/>
    <child link="camera"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="camera">
    <inertial>
      <mass value="1e-3"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual><geometry><box size="0.02 0.05 0.03"/></geometry><material name="red"/></visual>
  </link>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera"/>
    <child link="camera_link_optical"/>
    <origin xyz="0 0 0" rpy="${-pi/2} 0 ${-pi/2}"/>
  </joint>
  <link name="camera_link_optical"/>

  <!-- Hokuyo lidar 0.15 ahead of and 0.1 above the chassis centre. -->
  <joint name="hokuyo_joint" type="fixed">
    <parent link="chassis"/>
    <child link="hokuyo"/>
    <origin xyz="0.15 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="hokuyo">
    <inertial>
      <mass value="1e-3"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual><geometry><box size="0.05 0.05 0.05"/></geometry><material name="black"/></visual>
  </link>

  <!-- IMU at the chassis centre. -->
  <joint name="imu_joint" type="fixed">
    <parent link="chassis"/>
    <child link="imu"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="imu"/>
</robot>
