<?xml version="1.0"?>
<!-- CRS A465, six axes (standard DH), Cartesian pose with ZYZ Euler angles
     Exported by `python -m derive.export` from the validated description
     of a465. SI units, radians. Link frame <joint>_link is joint frame i of the
     description; inertias are about the COM. What URDF cannot say (rotor inertia,
     torque per volt, amplifier voltage, encoder counts, gravity, the task) is in the
     TOML wrapper beside this file (a465_urdf.toml). -->
<robot name="a465">
  <link name="base_link"/>

  <joint name="waist" type="revolute">
    <parent link="base_link"/>
    <child link="waist_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="66.0" velocity="3.141592653589793"/>
    <dynamics damping="3.0" friction="4.95"/>
  </joint>
  <link name="waist_link">
    <inertial>
      <origin xyz="0.0 0.0 0.2202" rpy="0.0 0.0 0.0"/>
      <mass value="6.0"/>
      <inertia ixx="0.0434" ixy="0.0" ixz="0.0" iyy="0.0434" iyz="0.0" izz="0.0243"/>
    </inertial>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="waist_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.3302" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="66.0" velocity="3.141592653589793"/>
    <dynamics damping="3.0" friction="4.95"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.0 0.09290000000000001 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="4.909"/>
      <inertia ixx="0.0657" ixy="0.0" ixz="0.0" iyy="0.012" iyz="0.0" izz="0.0657"/>
    </inertial>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="shoulder_link"/>
    <child link="elbow_link"/>
    <origin xyz="0.0 0.3048 0.0" rpy="0.0 0.0 1.5707963267948966"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-1.9198621771937625" upper="1.9198621771937625" effort="39.5" velocity="3.141592653589793"/>
    <dynamics damping="2.0" friction="2.96"/>
  </joint>
  <link name="elbow_link">
    <inertial>
      <origin xyz="0.0 -0.07 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.8"/>
      <inertia ixx="0.004" ixy="0.0" ixz="0.0" iyy="0.0015" iyz="0.0" izz="0.004"/>
    </inertial>
  </link>

  <joint name="forearm_roll" type="revolute">
    <parent link="elbow_link"/>
    <child link="forearm_roll_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="6.800000000000001" velocity="3.141592653589793"/>
    <dynamics damping="0.5" friction="0.51"/>
  </joint>
  <link name="forearm_roll_link">
    <inertial>
      <origin xyz="0.0 0.0 0.2758" rpy="0.0 0.0 0.0"/>
      <mass value="1.217"/>
      <inertia ixx="0.0035" ixy="0.0" ixz="0.0" iyy="0.0035" iyz="0.0" izz="0.0012"/>
    </inertial>
  </link>

  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm_roll_link"/>
    <child link="wrist_pitch_link"/>
    <origin xyz="0.0 0.0 0.3302" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-1.8325957145940461" upper="1.8325957145940461" effort="6.800000000000001" velocity="3.141592653589793"/>
    <dynamics damping="0.5" friction="0.51"/>
  </joint>
  <link name="wrist_pitch_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.315"/>
      <inertia ixx="0.0003" ixy="0.0" ixz="0.0" iyy="0.0002" iyz="0.0" izz="0.0003"/>
    </inertial>
  </link>

  <joint name="flange" type="revolute">
    <parent link="wrist_pitch_link"/>
    <child link="flange_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="6.800000000000001" velocity="3.141592653589793"/>
    <dynamics damping="0.5" friction="0.51"/>
  </joint>
  <link name="flange_link">
    <inertial>
      <origin xyz="0.0 0.0 0.06620000000000001" rpy="0.0 0.0 0.0"/>
      <mass value="0.1"/>
      <inertia ixx="4e-05" ixy="0.0" ixz="0.0" iyy="4e-05" iyz="0.0" izz="5e-05"/>
    </inertial>
  </link>

  <joint name="tool0_mount" type="fixed">
    <parent link="flange_link"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0762" rpy="0.0 0.0 3.141592653589793"/>
  </joint>
  <link name="tool0"/>
</robot>
