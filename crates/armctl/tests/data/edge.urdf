<?xml version="1.0"?>
<!-- A synthetic arm for the tests (written for armctl; MIT OR Apache-2.0): a fixed,
     rotated mount; rotated inertial frames on every link; a continuous joint
     with an unnormalised axis; a prismatic joint mid-chain with an oblique
     axis; a link without inertia; fixed joints with mass and rotation; and a
     revolute branch with a fixed child off the main chain. The base link's
     inertia (fixed to the world: it does not enter the dynamics) has izz = 0.25
     so that its principal moments keep the triangle inequality. -->
<robot name="edge">
  <link name="world"/>
  <link name="base">
    <inertial><origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.5"/><mass value="2.0"/>
      <inertia ixx="0.1" ixy="0.01" ixz="0.02" iyy="0.2" iyz="0.03" izz="0.25"/></inertial>
  </link>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/><origin xyz="0.1 0 0.2" rpy="0.2 0.4 -0.3"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.05 -0.02 0.1" rpy="0.7 0.1 -0.4"/><mass value="1.5"/>
      <inertia ixx="0.05" ixy="0.002" ixz="-0.003" iyy="0.04" iyz="0.001" izz="0.03"/></inertial>
  </link>
  <joint name="j1" type="continuous">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0.1" rpy="0.1 0.2 0.3"/>
    <axis xyz="0 0 2"/>
  </joint>
  <link name="l1b">
    <inertial><origin xyz="0.02 0.03 -0.01" rpy="-0.5 0.3 1.1"/><mass value="0.7"/>
      <inertia ixx="0.01" ixy="0.001" ixz="0.0" iyy="0.02" iyz="0.002" izz="0.015"/></inertial>
  </link>
  <joint name="j1_fix" type="fixed">
    <parent link="l1"/><child link="l1b"/><origin xyz="0.1 0.05 0.2" rpy="0.9 -0.3 0.4"/>
  </joint>
  <link name="side">
    <inertial><origin xyz="0.03 0.0 0.04" rpy="0.2 0.5 0.1"/><mass value="0.9"/>
      <inertia ixx="0.011" ixy="0.001" ixz="0.002" iyy="0.012" iyz="0.003" izz="0.013"/></inertial>
  </link>
  <joint name="side_j" type="revolute">
    <parent link="l1b"/><child link="side"/><origin xyz="-0.1 0.2 0.0" rpy="0.4 0.3 -0.8"/>
    <axis xyz="1 1 0"/><limit effort="5" velocity="1" lower="-1" upper="1"/>
  </joint>
  <link name="side2">
    <inertial><origin xyz="0.01 0.02 0.03" rpy="0.3 0.2 0.1"/><mass value="0.4"/>
      <inertia ixx="0.003" ixy="0.0" ixz="0.0" iyy="0.004" iyz="0.0" izz="0.005"/></inertial>
  </link>
  <joint name="side_j2" type="fixed">
    <parent link="side"/><child link="side2"/><origin xyz="0.1 0.0 0.1" rpy="-0.4 0.6 0.2"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.1 0.0 0.02" rpy="0.0 0.8 0.2"/><mass value="1.2"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0.002" iyy="0.03" iyz="0.001" izz="0.025"/></inertial>
  </link>
  <joint name="j2" type="prismatic">
    <parent link="l1b"/><child link="l2"/><origin xyz="0.2 0 0.05" rpy="-0.6 0.2 0.9"/>
    <axis xyz="0.3 -0.4 1.2"/><limit effort="50" velocity="1" lower="-0.5" upper="0.5"/>
  </joint>
  <link name="l3"/>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/><origin xyz="0 0.3 0.1" rpy="1.2 -0.7 0.3"/>
    <axis xyz="0 1 0"/><limit effort="10" velocity="1" lower="-2" upper="2"/>
  </joint>
  <link name="l4">
    <inertial><origin xyz="0.0 0.1 0.2" rpy="1.0 0.5 -0.5"/><mass value="0.8"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.001" iyy="0.012" iyz="0.0" izz="0.009"/></inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/><origin xyz="0.1 0 0.1" rpy="0.3 0.3 0.3"/>
    <axis xyz="1 0 1"/><limit effort="10" velocity="1" lower="-2" upper="2"/>
  </joint>
  <link name="tool">
    <inertial><origin xyz="0.02 -0.01 0.05" rpy="0.6 -0.2 0.8"/><mass value="0.3"/>
      <inertia ixx="0.002" ixy="0.0002" ixz="0.0001" iyy="0.003" iyz="0.0003" izz="0.0025"/></inertial>
  </link>
  <joint name="tool_j" type="fixed">
    <parent link="l4"/><child link="tool"/><origin xyz="0.0 0.0 0.15" rpy="0.5 -0.5 0.5"/>
  </joint>
</robot>
