<?xml version="1.0"?>
<!--
  arm6: a 6-DOF arm with the kinematics and masses of a Universal Robots UR5, in the link and
  joint layout of the legacy (pre-2019) ros-industrial universal_robot `ur5` description
  (base_link z up; at q = 0 the arm lies stretched out along base_link +x).

  Sources of the data:
  - Kinematics: Universal Robots' published DH parameters for the UR5:
      d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823 [m].
    Legacy layout: shoulder_offset 0.13585 and elbow_offset 0.1197 (measured from the CAD model
    in that package) split d4 along the joint axes: 0.13585 - 0.1197 + 0.093 = d4.
    Implied tool0 position at q = 0 in base_link (whose x and y are those of the DH base frame
    turned by pi about z): (-(a2 + a3), d4 + d6, d1 - d5) = (0.81725, 0.19145, -0.005491).
  - Masses [kg]: the ros-industrial universal_robot package's ur5 URDF (legacy):
      base 4.0, shoulder 3.7, upper_arm 8.393, forearm 2.275, wrist_1 1.219, wrist_2 1.219,
      wrist_3 0.1879.
  - Centres of mass: upper_arm (0 0 0.28) and forearm (0 0 0.25) as in that URDF. The shoulder
    and wrist links use Universal Robots' published UR5 centres of mass (given in the DH link
    frames), converted to these link frames; wrist_3 gets a 1.5 mm lateral offset (tool
    connector) so that no link's centre of mass lies exactly on a joint axis.
  - Inertia tensors: NOT measured data. Solid-cylinder approximations about the centre of mass,
    axes parallel to the link frame, cylinder axis along the axis named in each comment:
      I_axis = m r^2 / 2,   I_perpendicular = m (3 r^2 + h^2) / 12
    (r = radius, h = length, m = mass).
  - Limits: +-2 pi (elbow +-pi); effort 150 N m (shoulder, elbow) and 28 N m (wrists);
    velocity 3.15 rad/s.

  End frames (fixed joints, merged into wrist_3_link by Pinocchio): flange is the mechanical
  flange (the legacy package's ee_link), x along the wrist_3 axis out of the wrist; tool0 is the
  ROS-Industrial tool frame: same origin on the flange face, z along the wrist_3 axis pointing
  away from the wrist (out of the flange).
-->
<robot name="arm6">

  <link name="base_link">
    <!-- cylinder along z: r 0.06, h 0.05 -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00443333" ixy="0" ixz="0" iyy="0.00443333" iyz="0" izz="0.0072"/>
    </inertial>
  </link>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150.0" velocity="3.15"/>
  </joint>

  <link name="shoulder_link">
    <!-- cylinder along z: r 0.06, h 0.15 -->
    <inertial>
      <origin xyz="0 0.00193 -0.02561" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0102675" ixy="0" ixz="0" iyy="0.0102675" iyz="0" izz="0.00666"/>
    </inertial>
  </link>

  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.570796327 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150.0" velocity="3.15"/>
  </joint>

  <link name="upper_arm_link">
    <!-- cylinder along z: r 0.06, h 0.425 -->
    <inertial>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <mass value="8.393"/>
      <inertia ixx="0.133886" ixy="0" ixz="0" iyy="0.133886" iyz="0" izz="0.0151074"/>
    </inertial>
  </link>

  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592654" upper="3.141592654" effort="150.0" velocity="3.15"/>
  </joint>

  <link name="forearm_link">
    <!-- cylinder along z: r 0.06, h 0.39225 -->
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="2.275"/>
      <inertia ixx="0.0312168" ixy="0" ixz="0" iyy="0.0312168" iyz="0" izz="0.004095"/>
    </inertial>
  </link>

  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.570796327 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28.0" velocity="3.15"/>
  </joint>

  <link name="wrist_1_link">
    <!-- cylinder along y (the wrist_1 axis): r 0.045, h 0.12 -->
    <inertial>
      <origin xyz="0 0.0912 0.01634" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.00207992" ixy="0" ixz="0" iyy="0.00123424" iyz="0" izz="0.00207992"/>
    </inertial>
  </link>

  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28.0" velocity="3.15"/>
  </joint>

  <link name="wrist_2_link">
    <!-- cylinder along z (the wrist_2 axis): r 0.045, h 0.12 -->
    <inertial>
      <origin xyz="0 0.01634 0.09285" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.00207992" ixy="0" ixz="0" iyy="0.00207992" iyz="0" izz="0.00123424"/>
    </inertial>
  </link>

  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28.0" velocity="3.15"/>
  </joint>

  <link name="wrist_3_link">
    <!-- cylinder along y (the wrist_3 axis): r 0.0375, h 0.0345 -->
    <inertial>
      <origin xyz="0.0015 0.08114 0" rpy="0 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="8.46959e-05" ixy="0" ixz="0" iyy="0.000132117" iyz="0" izz="8.46959e-05"/>
    </inertial>
  </link>

  <!-- Mechanical flange (the legacy package's ee_link): x along the wrist_3 axis. -->
  <joint name="flange_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0.0823 0" rpy="0 0 1.570796327"/>
  </joint>

  <link name="flange"/>

  <!-- tool0: same origin as flange, z out of the flange along the wrist_3 axis
       (equivalent to the legacy wrist_3_link -> tool0 rpy="-pi/2 0 0"). -->
  <joint name="flange_tool0_fixed_joint" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="-1.570796327 0 -1.570796327"/>
  </joint>

  <link name="tool0"/>

</robot>
