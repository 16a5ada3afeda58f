<?xml version='1.0' encoding='utf-8'?>
<!-- two_link_ch4: made by replearn.model.planar_arm -->
<robot name="two_link_ch4">
  <link name="base">
    <visual>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0005" ixy="0.0" ixz="0.0" iyy="0.052083333333333336" iyz="0.0" izz="0.052083333333333336"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.02" length="0.5"/>
      </geometry>
      <origin xyz="0.25 0.0 0.0" rpy="-0.0 1.5707963267948963 0.0"/>
      <material name="orange">
        <color rgba="0.95 0.55 0.1 1.0"/>
      </material>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.25 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0004" ixy="0.0" ixz="0.0" iyy="0.041666666666666664" iyz="0.0" izz="0.041666666666666664"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.02" length="0.5"/>
      </geometry>
      <origin xyz="0.25 0.0 0.0" rpy="-0.0 1.5707963267948963 0.0"/>
      <material name="orange">
        <color rgba="0.95 0.55 0.1 1.0"/>
      </material>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>
  <link name="tip">
    <visual>
      <geometry>
        <sphere radius="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948963 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="500.0" velocity="20.0" lower="-50.0" upper="50.0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="500.0" velocity="20.0" lower="-50.0" upper="50.0"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.5 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
  <material name="grey">
    <color rgba="0.6 0.6 0.65 1.0"/>
  </material>
  <material name="orange">
    <color rgba="0.95 0.55 0.1 1.0"/>
  </material>
</robot>
