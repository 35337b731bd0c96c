<?xml version="1.0"?>
<!-- A small three-axis arm written for this toolkit (no external source): a waist about the
     vertical, a shoulder about a horizontal axis and a telescoping (prismatic) boom, with a
     gripper fixed to the boom's end. Round, made-up numbers; SI units, radians.
     It exercises what the URDF import reads: fixed joints before the first moving joint
     (base_mount) and after the last (tool_mount, folded into the slider body), an
     <origin rpy> of exactly pi/2 written as a float, an inertial frame rotated against its
     link, a non-diagonal inertia tensor, limits, damping and friction. -->
<robot name="rrp_arm">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="8.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.08"/>
    </inertial>
  </link>
  <link name="pedestal">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="turret">
    <inertial>
      <origin xyz="0.01 0 0.06"/>
      <mass value="2.5"/>
      <inertia ixx="0.012" ixy="0.0005" ixz="0" iyy="0.011" iyz="0" izz="0.009"/>
    </inertial>
  </link>
  <link name="boom">
    <inertial>
      <origin xyz="0.12 0.005 0" rpy="0 0 0.2"/>
      <mass value="1.8"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.016" iyz="0.0001" izz="0.016"/>
    </inertial>
  </link>
  <link name="slider">
    <inertial>
      <origin xyz="-0.08 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <link name="tool0">
    <inertial>
      <origin xyz="0.02 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/>
    </inertial>
  </link>

  <joint name="base_mount" type="fixed">
    <parent link="base_link"/>
    <child link="pedestal"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <joint name="waist" type="revolute">
    <parent link="pedestal"/>
    <child link="turret"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="40" velocity="2.0"/>
    <dynamics damping="1.5" friction="0.8"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="boom"/>
    <origin xyz="0 0 0.15" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.3" upper="1.3" effort="30" velocity="2.0"/>
    <dynamics damping="1.0" friction="0.5"/>
  </joint>
  <joint name="extend" type="prismatic">
    <parent link="boom"/>
    <child link="slider"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="0.3" effort="100" velocity="0.5"/>
    <dynamics damping="20.0" friction="5.0"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="slider"/>
    <child link="tool0"/>
    <origin xyz="0.1 0 0" rpy="0 0 0.3"/>
  </joint>
</robot>
