<!-- CRS A465, joints 2, 3, 5 as a planar 3-DOF arm (Arteaga et al. 2006, Sec. 4)
     Exported by `python -m derive.export` from the validated description
     of a465_planar. SI units, radians. Body <joint>_link is joint frame i of the
     description (origin, then the joint's motion); inertias are about the COM.
     Motors: gear = torque per volt, ctrlrange = the amplifier's voltage range, so that
     ctrl is the input u of the paper in volts.
     Defaults chosen for the paper's experiment (derive/export.py): implicitfast at
     0.1 ms (ten steps per 1 ms sample of a zero-order hold), stiff Coulomb
     friction (frictionloss) with solreffriction = 2 timesteps and solimpfriction near 1;
     MuJoCo's default friction impedance lets stuck joints creep. -->
<mujoco model="a465_planar">
  <compiler angle="radian" eulerseq="XYZ" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="implicitfast" gravity="0.0 -9.81 0.0"/>
  <default>
    <joint solreffriction="0.0002 1.0" solimpfriction="0.9999 0.9999 0.001 0.5 2.0"/>
    <geom contype="0" conaffinity="0" rgba="0.55 0.6 0.7 1"/>
  </default>
  <worldbody>
    <body name="shoulder_link" pos="0.0 0.0 0.0" euler="0.0 0.0 0.0">
      <inertial pos="0.0929 0.0 0.0" mass="4.909" fullinertia="0.03285 0.03285 0.0657 0.0 0.0 0.0"/>
      <joint name="shoulder" type="hinge" axis="0.0 0.0 1.0" range="0.0 3.141592653589793" armature="0.075" damping="3.0" frictionloss="4.95"/>
      <geom type="capsule" fromto="0.0 0.0 0.0 0.305 0.0 0.0" size="0.02133"/>
      <body name="elbow_link" pos="0.305 0.0 0.0" euler="0.0 0.0 0.0">
        <inertial pos="0.153 0.0 0.0" mass="3.017" fullinertia="0.0184 0.0184 0.0368 0.0 0.0 0.0"/>
        <joint name="elbow" type="hinge" axis="0.0 0.0 1.0" range="-3.490658503988659 0.3490658503988659" armature="0.075" damping="2.0" frictionloss="2.96"/>
        <geom type="capsule" fromto="0.0 0.0 0.0 0.33 0.0 0.0" size="0.02133"/>
        <body name="wrist_link" pos="0.33 0.0 0.0" euler="0.0 0.0 0.0">
          <inertial pos="0.0148 0.0 0.0" mass="0.415" fullinertia="0.00029 0.00029 0.00058 0.0 0.0 0.0"/>
          <joint name="wrist" type="hinge" axis="0.0 0.0 1.0" range="-1.8325957145940461 1.8325957145940461" armature="0.003" damping="0.5" frictionloss="0.51"/>
          <geom type="capsule" fromto="0.0 0.0 0.0 0.076 0.0 0.0" size="0.02133"/>
          <site name="tool" pos="0.076 0.0 0.0" euler="0.0 0.0 0.0" size="0.02133"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="6.6" ctrlrange="-10.0 10.0"/>
    <motor name="elbow_motor" joint="elbow" gear="3.95" ctrlrange="-10.0 10.0"/>
    <motor name="wrist_motor" joint="wrist" gear="0.68" ctrlrange="-10.0 10.0"/>
  </actuator>
</mujoco>
