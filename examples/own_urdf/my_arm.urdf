<?xml version="1.0"?>
<!-- A small 3-joint arm of one's own: a base that turns about the vertical,
     a shoulder and an elbow that pitch. Uniform aluminium-like links;
     inertias are those of solid cylinders about their centres of mass. -->
<robot name="my_arm">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="2.0"/>
      <inertia ixx="0.006" iyy="0.006" izz="0.0025" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </visual>
  </link>

  <!-- turret: 1 kg, radius 0.04 m, length 0.1 m -->
  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="1.0"/>
      <inertia ixx="0.00123" iyy="0.00123" izz="0.0008" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
    </visual>
  </link>
  <joint name="base_yaw" type="revolute">
    <parent link="base"/>
    <child link="turret"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="40" velocity="2.0"/>
    <dynamics damping="0.2" friction="0.3"/>
  </joint>

  <!-- upper arm: 1.5 kg, 0.4 m along x, radius 0.03 m -->
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.000675" iyy="0.0203" izz="0.0203" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry>
    </visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="2.0" effort="40" velocity="2.0"/>
    <dynamics damping="0.2" friction="0.3"/>
  </joint>

  <!-- forearm: 0.8 kg, 0.3 m along x, radius 0.025 m -->
  <link name="forearm">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00025" iyy="0.00613" izz="0.00613" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.025" length="0.3"/></geometry>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.4 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.5" upper="0.2" effort="20" velocity="2.5"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>

  <link name="tool"/>
  <joint name="tool_fixed" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0.3 0 0"/>
  </joint>
</robot>
