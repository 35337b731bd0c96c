<?xml version="1.0"?>
<!-- Three-axis arm with a prismatic boom, imported from URDF (test robot)
     Exported by `python -m derive.export` from the validated description
     of rrp_arm. SI units, radians. Link frame <joint>_link is joint frame i of the
     description; inertias are about the COM. What URDF cannot say (rotor inertia,
     torque per volt, amplifier voltage, encoder counts, gravity, the task) is in the
     TOML wrapper beside this file (rrp_arm_urdf.toml). -->
<robot name="rrp_arm">
  <link name="base_link"/>

  <joint name="waist" type="revolute">
    <parent link="base_link"/>
    <child link="waist_link"/>
    <origin xyz="0.0 0.0 0.30000000000000004" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.8" upper="2.8" effort="40.0" velocity="2.0"/>
    <dynamics damping="1.5" friction="0.8"/>
  </joint>
  <link name="waist_link">
    <inertial>
      <origin xyz="0.01 0.0 0.06" rpy="0.0 0.0 0.0"/>
      <mass value="2.5"/>
      <inertia ixx="0.012" ixy="0.0005" ixz="0.0" iyy="0.011" iyz="0.0" izz="0.009"/>
    </inertial>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="waist_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.15" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-1.3" upper="1.3" effort="30.0" velocity="2.0"/>
    <dynamics damping="1.0" friction="0.5"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.12 0.005 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0025525730419798044" ixy="-0.0027259283961605534" ixz="-1.9866933079506122e-05" iyy="0.015447426958020195" iyz="9.800665778412416e-05" izz="0.016"/>
    </inertial>
  </link>

  <joint name="extend" type="prismatic">
    <parent link="shoulder_link"/>
    <child link="extend_link"/>
    <origin xyz="0.2 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="0.0" upper="0.3" effort="100.0" velocity="0.5"/>
    <dynamics damping="20.0" friction="5.0"/>
  </joint>
  <link name="extend_link">
    <inertial>
      <origin xyz="-0.030223317554371975 0.0014776010333066977 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0008165931165835801" ixy="-0.00029301240236821334" ixz="0.0" iyy="0.013211051995799902" iyz="0.0" izz="0.013227645112383482"/>
    </inertial>
  </link>

  <joint name="tool0_mount" type="fixed">
    <parent link="extend_link"/>
    <child link="tool0"/>
    <origin xyz="0.1 0.0 0.0" rpy="0.0 0.0 0.3"/>
  </joint>
  <link name="tool0"/>
</robot>
