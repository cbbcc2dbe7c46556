<?xml version="1.0"?>
<!--
  Planar four-link arm on a free-floating base: the benchmark of flexctrl issue 17,
  after the public planar URDF that SPART uses in its examples.

  SI units throughout; the arm moves in the x-y plane (every joint turns about z).
  * base: 300 kg, I_zz = 12.5 kg m^2, centre of mass at the base origin, joined to
    the world by a "floating" joint (Pinocchio: JointModelFreeFlyer, nq = 7, nv = 6);
  * joint 1 at (0.25, 0, 0) m from the base origin;
  * links 1-4: 5 kg, 0.5 m long, centre of mass at 0.25 m from their joint,
    I_zz = 0.1073 kg m^2 about it;
  * end body: 1 kg, I_zz = 0.001 kg m^2, at the tip of link 4 (fixed to it).
  The benchmark gives only I_zz: the other principal inertias are flexctrl's choice
  (they never act in the planar motion: every axis of rotation is z).
  No spring and no damper hold the base (the compliant_joint stiffness is 0) and
  flexctrl loads it without gravity: a free-floating space robot.
  Joint limits of +/-180 deg are flexctrl's choice and are not enforced.
-->
<robot name="free_floating_planar_4link">
  <material name="base_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="link_blue"><color rgba="0.15 0.45 0.85 1.0"/></material>
  <material name="tip_red"><color rgba="0.90 0.20 0.15 1.0"/></material>

  <link name="world"/>

  <joint name="base_free" type="floating">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="300.0"/>
      <inertia ixx="12.5" ixy="0" ixz="0" iyy="12.5" iyz="0" izz="12.5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.5 0.5"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.1073"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.1073"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.1073"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.1073"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <joint name="end_joint" type="fixed">
    <parent link="link4"/>
    <child link="end_effector"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="end_effector">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="tip_red"/>
    </visual>
  </link>

  <!--
    flexctrl's block (ignored by URDF parsers): the floating joint is the base, with
    no spring (stiffness 0); the end-tip frame is the end body.
  -->
  <flexctrl>
    <compliant_joint name="base_free" stiffness="0.0" rest_position="0.0"/>
    <end_tip frame="end_effector"/>
  </flexctrl>
</robot>
