<?xml version="1.0"?>
<!-- CRS A465, joints 2, 3, 5 as a planar 3-DOF arm (Arteaga et al. 2006, Sec. 4)
     Exported by `python -m derive.export` from the validated description
     of a465_planar. SI units, radians. Link frame <joint>_link is joint frame i of the
     description; inertias are about the COM. What URDF cannot say (rotor inertia,
     torque per volt, amplifier voltage, encoder counts, gravity, the task) is in the
     TOML wrapper beside this file (a465_planar_urdf.toml). -->
<robot name="a465_planar">
  <link name="base_link"/>

  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="0.0" upper="3.141592653589793" effort="66.0" velocity="3.141592653589793"/>
    <dynamics damping="3.0" friction="4.95"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.0929 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="4.909"/>
      <inertia ixx="0.03285" ixy="0.0" ixz="0.0" iyy="0.03285" iyz="0.0" izz="0.0657"/>
    </inertial>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="shoulder_link"/>
    <child link="elbow_link"/>
    <origin xyz="0.305 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.490658503988659" upper="0.3490658503988659" effort="39.5" velocity="3.141592653589793"/>
    <dynamics damping="2.0" friction="2.96"/>
  </joint>
  <link name="elbow_link">
    <inertial>
      <origin xyz="0.153 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="3.017"/>
      <inertia ixx="0.0184" ixy="0.0" ixz="0.0" iyy="0.0184" iyz="0.0" izz="0.0368"/>
    </inertial>
  </link>

  <joint name="wrist" type="revolute">
    <parent link="elbow_link"/>
    <child link="wrist_link"/>
    <origin xyz="0.33 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-1.8325957145940461" upper="1.8325957145940461" effort="6.800000000000001" velocity="3.141592653589793"/>
    <dynamics damping="0.5" friction="0.51"/>
  </joint>
  <link name="wrist_link">
    <inertial>
      <origin xyz="0.0148 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.415"/>
      <inertia ixx="0.00029" ixy="0.0" ixz="0.0" iyy="0.00029" iyz="0.0" izz="0.00058"/>
    </inertial>
  </link>

  <joint name="tool0_mount" type="fixed">
    <parent link="wrist_link"/>
    <child link="tool0"/>
    <origin xyz="0.076 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="tool0"/>
</robot>
