<!-- CRS A465, six axes (standard DH), Cartesian pose with ZYZ Euler angles
     Exported by `python -m derive.export` from the validated description
     of a465. SI units, radians. Body <joint>_link is joint frame i of the
     description (origin, then the joint's motion); inertias are about the COM.
     Motors: gear = torque per volt, ctrlrange = the amplifier's voltage range, so that
     ctrl is the input u of the paper in volts.
     Defaults chosen for the paper's experiment (derive/export.py): implicitfast at
     0.1 ms (ten steps per 1 ms sample of a zero-order hold), stiff Coulomb
     friction (frictionloss) with solreffriction = 2 timesteps and solimpfriction near 1;
     MuJoCo's default friction impedance lets stuck joints creep. -->
<mujoco model="a465">
  <compiler angle="radian" eulerseq="XYZ" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="implicitfast" gravity="0.0 0.0 -9.81"/>
  <default>
    <joint solreffriction="0.0002 1.0" solimpfriction="0.9999 0.9999 0.001 0.5 2.0"/>
    <geom contype="0" conaffinity="0" rgba="0.55 0.6 0.7 1"/>
  </default>
  <worldbody>
    <body name="waist_link" pos="0.0 0.0 0.0" euler="0.0 0.0 0.0">
      <inertial pos="0.0 0.0 0.2202" mass="6.0" fullinertia="0.0434 0.0434 0.0243 0.0 0.0 0.0"/>
      <joint name="waist" type="hinge" axis="0.0 0.0 1.0" range="-3.0543261909900767 3.0543261909900767" armature="0.075" damping="3.0" frictionloss="4.95"/>
      <geom type="capsule" fromto="0.0 0.0 0.0 0.0 0.0 0.3302" size="0.031242000000000002"/>
      <body name="shoulder_link" pos="0.0 0.0 0.3302" euler="1.5707963267948966 0.0 0.0">
        <inertial pos="0.0 0.09290000000000001 0.0" mass="4.909" fullinertia="0.0657 0.012 0.0657 0.0 0.0 0.0"/>
        <joint name="shoulder" type="hinge" axis="0.0 0.0 1.0" range="-1.5707963267948966 1.5707963267948966" armature="0.075" damping="3.0" frictionloss="4.95"/>
        <geom type="capsule" fromto="0.0 0.0 0.0 0.0 0.3048 0.0" size="0.031242000000000002"/>
        <body name="elbow_link" pos="0.0 0.3048 0.0" euler="0.0 0.0 1.5707963267948966">
          <inertial pos="0.0 -0.07 0.0" mass="1.8" fullinertia="0.004 0.0015 0.004 0.0 0.0 0.0"/>
          <joint name="elbow" type="hinge" axis="0.0 0.0 1.0" range="-1.9198621771937625 1.9198621771937625" armature="0.075" damping="2.0" frictionloss="2.96"/>
          <geom type="sphere" size="0.046863"/>
          <body name="forearm_roll_link" pos="0.0 0.0 0.0" euler="1.5707963267948966 0.0 0.0">
            <inertial pos="0.0 0.0 0.2758" mass="1.217" fullinertia="0.0035 0.0035 0.0012 0.0 0.0 0.0"/>
            <joint name="forearm_roll" type="hinge" axis="0.0 0.0 1.0" range="-3.141592653589793 3.141592653589793" armature="0.003" damping="0.5" frictionloss="0.51"/>
            <geom type="capsule" fromto="0.0 0.0 0.0 0.0 0.0 0.3302" size="0.031242000000000002"/>
            <body name="wrist_pitch_link" pos="0.0 0.0 0.3302" euler="-1.5707963267948966 0.0 0.0">
              <inertial pos="0.0 0.0 0.0" mass="0.315" fullinertia="0.0003 0.0002 0.0003 0.0 0.0 0.0"/>
              <joint name="wrist_pitch" type="hinge" axis="0.0 0.0 1.0" range="-1.8325957145940461 1.8325957145940461" armature="0.003" damping="0.5" frictionloss="0.51"/>
              <geom type="sphere" size="0.046863"/>
              <body name="flange_link" pos="0.0 0.0 0.0" euler="1.5707963267948966 0.0 0.0">
                <inertial pos="0.0 0.0 0.06620000000000001" mass="0.1" fullinertia="4e-05 4e-05 5e-05 0.0 0.0 0.0"/>
                <joint name="flange" type="hinge" axis="0.0 0.0 1.0" range="-3.141592653589793 3.141592653589793" armature="0.003" damping="0.5" frictionloss="0.51"/>
                <geom type="capsule" fromto="0.0 0.0 0.0 0.0 0.0 0.0762" size="0.031242000000000002"/>
                <site name="tool" pos="0.0 0.0 0.0762" euler="0.0 0.0 3.141592653589793" size="0.031242000000000002"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="waist_motor" joint="waist" gear="6.6" ctrlrange="-10.0 10.0"/>
    <motor name="shoulder_motor" joint="shoulder" gear="6.6" ctrlrange="-10.0 10.0"/>
    <motor name="elbow_motor" joint="elbow" gear="3.95" ctrlrange="-10.0 10.0"/>
    <motor name="forearm_roll_motor" joint="forearm_roll" gear="0.68" ctrlrange="-10.0 10.0"/>
    <motor name="wrist_pitch_motor" joint="wrist_pitch" gear="0.68" ctrlrange="-10.0 10.0"/>
    <motor name="flange_motor" joint="flange" gear="0.68" ctrlrange="-10.0 10.0"/>
  </actuator>
</mujoco>
