<?xml version="1.0"?>
<!--
  Two-link arm with payload of Sec. 5.1 of the paper (eq. 33-40), with the
  corrections E7-E10 and assumptions U9, U10, U14 of docs/paper.md:
    m1 = m2 = 1 kg, l1 = l2 = 1 m, lc1 = lc2 = 0.5 m,
    I1 = I2 = 0.2 kg m^2 about the centre of mass, about the joint axis,
    viscous friction v1 = v2 = 0.1 N m s/rad, Coulomb friction p1 = p2 = 0.1 N m.
  ASSUMED (not printed): payload mp = 0.5 kg, a point mass at the tip of link 2.
  ASSUMED (not printed): effort limit 1000 N m, velocity limit 10 rad/s,
  position limits +-pi. The paper gives no actuator limits; these are chosen
  so that they do not bind in the paper's experiment.
  The arm moves in the vertical x-z plane; angles are measured from the
  horizontal (+x), gravity acts along -z. Both joints rotate about -y so that
  a positive angle lifts the link, which reproduces the paper's G(q).
  The inertia about the link axis (ixx) is a small value that keeps the
  tensor physical; it plays no role in planar motion.
-->
<robot name="two_link_payload">
  <link name="base"/>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
    <dynamics damping="0.1" friction="0.1"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
    <dynamics damping="0.1" friction="0.1"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/>
    </inertial>
  </link>

  <joint name="payload_joint" type="fixed">
    <parent link="link2"/>
    <child link="payload"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="payload">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
</robot>
