<?xml version="1.0"?>
<!-- The textbook planar arm behind the paper's numbers, the `physical` preset
     of armctl's [plant] (docs/SCENARIOS.md): link 1 of mass m1 = 1 kg, length
     l1 = 1 m, centre of mass at lc1 = 0.5 m, inertia I1 = 1/12 kg m^2 about it;
     link 2 (with its load) of mass me = 3 kg, centre of mass at lce = 1 m,
     inertia Ie = 2/5 kg m^2, de = 0. The arm moves in the x-z plane; angles are
     measured from the horizontal x axis, positive upwards (axis -y), gravity
     along -z, so it matches TwoLinkArm::from_physical with g = 9.81.
     Written for armctl; licence as the repository's (MIT OR Apache-2.0). -->
<robot name="two_link">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0" izz="0.08333333333333333"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.4"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="10"/>
  </joint>
  <joint name="joint2" type="revolute">
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="75" velocity="10"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <parent link="link2"/>
    <child link="tip"/>
  </joint>
</robot>
