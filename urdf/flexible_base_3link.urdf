<?xml version="1.0"?>
<!--
  Planar three-link manipulator on a one-DOF flexible base: the robot of
  Hara, Sato and Kanamiya, "Path-Following Control of a Flexible-Base Manipulator
  Considering Dynamic Singularities and External Force", Table 1 and Fig. 3.

  Everything that describes this robot lives in this one file, SI units throughout:
  * masses, lengths and inertias (Table 1) in the <link> elements;
  * viscous damping of every joint in <dynamics damping=...> (base: d_b in N s/m,
    arm: D_m in N m s/rad);
  * the base spring to the ground (k_b in N/m, rest position in m), which URDF has
    no field for, in the <flexctrl> block at the end. Pinocchio ignores that block
    and applies no damping by itself; flexctrl's simulator applies both.

  How Table 1 is read (this reading makes q = [45 45 45] deg dynamically singular,
  det [J_e; h_bm] = 0, as the paper states):
  * link i (length l_i = 0.1 m) is a body of mass m1, m3, m5 = 0.025 kg with its
    centre of mass at l_gi = 0.05 m from joint i; I_1, I_2, I_3 = 0.0135, 0.0135,
    0.00307 kg m^2 are its inertias about joint i ("w.r.t. the joint centers"), so
    its izz about its own centre of mass is I_i - m l_gi^2;
  * point masses m2 = 0.285 kg at joint 2 (carried by link 1), m4 = 0.285 kg at
    joint 3 (carried by link 2) and m6 = 0.095 kg at the end-tip (carried by link 3),
    each a fixed child link that Pinocchio merges into its parent body.
  The arm moves in the horizontal x-y plane: every arm joint turns about z and the
  base slides along world x, so gravity (along -z) does no work.
  Joint angles are relative; q = 0 puts every link along +x.
  Joint limits of +/-150 deg are flexctrl's choice (the paper gives none); they bound
  the reactionless-motion area and are not enforced by the simulator.
-->
<robot name="flexible_base_3link">
  <material name="base_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="link_blue"><color rgba="0.15 0.45 0.85 1.0"/></material>
  <material name="motor_dark"><color rgba="0.15 0.15 0.18 1.0"/></material>
  <material name="tip_red"><color rgba="0.90 0.20 0.15 1.0"/></material>

  <link name="world"/>

  <!-- Flexible base: m_b = 0.4 kg, sliding along world x. -->
  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="100" velocity="10"/>
    <dynamics damping="0.33" friction="0.0"/>
  </joint>
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00042" ixy="0" ixz="0" iyy="0.00042" iyz="0" izz="0.00067"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.10 0.10 0.04"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <!-- Link 1: m1 = 0.025 kg, l_g1 = 0.05 m, I_1 = 0.0135 kg m^2 about joint 1. -->
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6179938780" upper="2.6179938780" effort="10" velocity="20"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="0.0000010" ixy="0" ixz="0" iyy="0.0134375" iyz="0" izz="0.0134375"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.008" length="0.1"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>
  <!-- m2 = 0.285 kg at joint 2, carried by link 1. -->
  <joint name="mass2_mount" type="fixed">
    <parent link="link1"/>
    <child link="mass2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="mass2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.285"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.016"/></geometry>
      <material name="motor_dark"/>
    </visual>
  </link>

  <!-- Link 2: m3 = 0.025 kg, l_g2 = 0.05 m, I_2 = 0.0135 kg m^2 about joint 2. -->
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6179938780" upper="2.6179938780" effort="10" velocity="20"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="0.0000010" ixy="0" ixz="0" iyy="0.0134375" iyz="0" izz="0.0134375"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.008" length="0.1"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>
  <!-- m4 = 0.285 kg at joint 3, carried by link 2. -->
  <joint name="mass4_mount" type="fixed">
    <parent link="link2"/>
    <child link="mass4"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="mass4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.285"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.016"/></geometry>
      <material name="motor_dark"/>
    </visual>
  </link>

  <!-- Link 3: m5 = 0.025 kg, l_g3 = 0.05 m, I_3 = 0.00307 kg m^2 about joint 3. -->
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6179938780" upper="2.6179938780" effort="10" velocity="20"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="0.0000010" ixy="0" ixz="0" iyy="0.0030075" iyz="0" izz="0.0030075"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.008" length="0.1"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>
  <!-- m6 = 0.095 kg at the end-tip, carried by link 3; its frame is the end-tip frame. -->
  <joint name="end_tip_mount" type="fixed">
    <parent link="link3"/>
    <child link="end_tip"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="end_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.095"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="tip_red"/>
    </visual>
  </link>

  <!--
    flexctrl's compliance block (ignored by URDF parsers).
    <compliant_joint>: a joint of the flexible base, its spring stiffness to the
      ground (N/m for prismatic, N m/rad for revolute) and the position at which the
      spring is relaxed (m or rad). Its viscous damping is the joint's
      <dynamics damping>. The base joints must come first in the kinematic tree.
    <end_tip>: the frame whose position the controllers track.
  -->
  <flexctrl>
    <compliant_joint name="base_x" stiffness="191.0" rest_position="0.0"/>
    <end_tip frame="end_tip"/>
  </flexctrl>
</robot>
