<?xml version="1.0"?>
<!--
  Three-link RRP SCARA of Sec. 5.2 of the paper (eq. 41-50), with the
  corrections E11-E15 and assumptions U10-U12, U14 of docs/paper.md
  (Schilling's textbook form):
    links 1 and 2 are uniform thin rods, m1 = 1 kg, m2 = 0.8 kg;
    joint 3 is a vertical prismatic joint carrying m3 = 0.5 kg as a point
    mass at the tip of link 2;
    viscous friction 0.2, Coulomb friction 12 on every joint (as printed;
    suspiciously large, the reproduction also reports 1.2: docs/paper.md U12).
  ASSUMED (not printed): l1 = l2 = 1 m.
  Joint 2 rotates about -z: this is the frame convention behind the
  paper's negative D12.
  Joint 3 points down (-z), so that G = [0, 0, -m3 g].
  ASSUMED (not printed): effort limit 1000 N m (N for joint 3), velocity
  limit 10 rad/s (m/s), position limits +-pi rad and +-1 m.
  Rod inertia about its own axis (ixx) is zero: a thin rod.
-->
<robot name="scara3">
  <link name="base"/>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
    <dynamics damping="0.2" friction="12"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <!-- m1 l1^2 / 12 -->
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0" izz="0.08333333333333333"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
    <dynamics damping="0.2" friction="12"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <!-- m2 l2^2 / 12 -->
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.06666666666666667" iyz="0" izz="0.06666666666666667"/>
    </inertial>
  </link>

  <joint name="joint3" type="prismatic">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.0" upper="1.0" effort="1000" velocity="10"/>
    <dynamics damping="0.2" friction="12"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
</robot>
