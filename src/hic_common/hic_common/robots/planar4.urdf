<?xml version="1.0"?>
<!-- The paper's four-link planar arm (Jazidie et al., Table 1): links 0.2 m, 1.57 kg, centre of mass
     0.1 m from the joint, 0.8 kg m^2 about the centre of mass (as the table prints it), revolute joints
     about z: the arm moves in the horizontal x-y plane, so gravity (-z) does no work. Frames ee (the hand)
     and link1_tip .. link3_tip (the ends of links 1-3). hic's built-in robot "planar4" is this file. -->
<robot name="planar4">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="1000" velocity="50"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.57"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.8" iyz="0" izz="0.8"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="1000" velocity="50"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.57"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.8" iyz="0" izz="0.8"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="1000" velocity="50"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.57"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.8" iyz="0" izz="0.8"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="1000" velocity="50"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.57"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.8" iyz="0" izz="0.8"/>
    </inertial>
  </link>
  <joint name="link1_tip_joint" type="fixed">
    <parent link="link1"/>
    <child link="link1_tip"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="link1_tip"/>
  <joint name="link2_tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="link2_tip"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="link2_tip"/>
  <joint name="link3_tip_joint" type="fixed">
    <parent link="link3"/>
    <child link="link3_tip"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="link3_tip"/>
  <joint name="ee_joint" type="fixed">
    <parent link="link4"/>
    <child link="ee"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee">
    <!-- the hand's only collision geometry (the MuJoCo engine's contact; Pinocchio ignores it): a 2 cm ball.
         The links have none: the paper's arm is lines, and only its hand touches the world -->
    <collision>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
</robot>
