<?xml version="1.0"?>
<!-- A 4-dof arm of our own: a vertical slide (prismatic, m) and three revolute joints
     (yaw, shoulder pitch, elbow pitch). Box links with their own inertias, m/12 (b^2 + c^2)
     about the centre; the zero posture is bent (the joint origins carry the pitch). -->
<robot name="slide_arm">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="10.0"/>
      <inertia ixx="0.0583" ixy="0" ixz="0" iyy="0.0583" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <!-- slide: a carriage 0.15 x 0.15 x 0.10 m, 3 kg -->
  <joint name="slide" type="prismatic">
    <parent link="base_link"/>
    <child link="carriage"/>
    <origin xyz="0 0 0.30"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.25" upper="0.25" effort="300" velocity="0.5"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="carriage">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.008125" ixy="0" ixz="0" iyy="0.008125" iyz="0" izz="0.01125"/>
    </inertial>
  </link>
  <!-- yaw: a turret 0.10 x 0.10 x 0.10 m, 2 kg -->
  <joint name="yaw" type="revolute">
    <parent link="carriage"/>
    <child link="turret"/>
    <origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="2.0"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="2.0"/>
      <inertia ixx="0.003333" ixy="0" ixz="0" iyy="0.003333" iyz="0" izz="0.003333"/>
    </inertial>
  </link>
  <!-- shoulder: an upper arm 0.35 x 0.06 x 0.06 m, 1.5 kg, raised 0.5 rad at zero -->
  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.10" rpy="0 -0.5 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="60" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0009" ixy="0" ixz="0" iyy="0.015763" iyz="0" izz="0.015763"/>
    </inertial>
  </link>
  <!-- elbow: a forearm 0.30 x 0.05 x 0.05 m, 1 kg, bent 1 rad at zero -->
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.35 0 0" rpy="0 1.0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.5" effort="30" velocity="2.5"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.000417" ixy="0" ixz="0" iyy="0.007708" iyz="0" izz="0.007708"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0.30 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
</robot>
