<!-- Three-axis arm with a prismatic boom, imported from URDF (test robot)
     Exported by `python -m derive.export` from the validated description
     of rrp_arm. SI units, radians. Body <joint>_link is joint frame i of the
     description (origin, then the joint's motion); inertias are about the COM.
     Motors: gear = torque per volt, ctrlrange = the amplifier's voltage range, so that
     ctrl is the input u of the paper in volts.
     Defaults chosen for the paper's experiment (derive/export.py): implicitfast at
     0.1 ms (ten steps per 1 ms sample of a zero-order hold), stiff Coulomb
     friction (frictionloss) with solreffriction = 2 timesteps and solimpfriction near 1;
     MuJoCo's default friction impedance lets stuck joints creep. -->
<mujoco model="rrp_arm">
  <compiler angle="radian" eulerseq="XYZ" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="implicitfast" gravity="0.0 0.0 -9.81"/>
  <default>
    <joint solreffriction="0.0002 1.0" solimpfriction="0.9999 0.9999 0.001 0.5 2.0"/>
    <geom contype="0" conaffinity="0" rgba="0.55 0.6 0.7 1"/>
  </default>
  <worldbody>
    <body name="waist_link" pos="0.0 0.0 0.30000000000000004" euler="0.0 0.0 0.0">
      <inertial pos="0.01 0.0 0.06" mass="2.5" fullinertia="0.012 0.011 0.009 0.0005 0.0 0.0"/>
      <joint name="waist" type="hinge" axis="0.0 0.0 1.0" range="-2.8 2.8" armature="0.02" damping="1.5" frictionloss="0.8"/>
      <geom type="capsule" fromto="0.0 0.0 0.0 0.0 0.0 0.15" size="0.022500000000000003"/>
      <body name="shoulder_link" pos="0.0 0.0 0.15" euler="1.5707963267948966 0.0 0.0">
        <inertial pos="0.12 0.005 0.0" mass="1.8" fullinertia="0.0025525730419798044 0.015447426958020195 0.016 -0.0027259283961605534 -1.9866933079506122e-05 9.800665778412416e-05"/>
        <joint name="shoulder" type="hinge" axis="0.0 0.0 1.0" range="-1.3 1.3" armature="0.02" damping="1.0" frictionloss="0.5"/>
        <geom type="capsule" fromto="0.0 0.0 0.0 0.2 0.0 0.0" size="0.022500000000000003"/>
        <body name="extend_link" pos="0.2 0.0 0.0" euler="0.0 0.0 0.0">
          <inertial pos="-0.030223317554371975 0.0014776010333066977 0.0" mass="1.2" fullinertia="0.0008165931165835801 0.013211051995799902 0.013227645112383482 -0.00029301240236821334 0.0 0.0"/>
          <joint name="extend" type="slide" axis="1.0 0.0 0.0" range="0.0 0.3" armature="0.5" damping="20.0" frictionloss="5.0"/>
          <geom type="capsule" fromto="0.0 0.0 0.0 0.1 0.0 0.0" size="0.022500000000000003"/>
          <site name="tool" pos="0.1 0.0 0.0" euler="0.0 0.0 0.3" size="0.022500000000000003"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="waist_motor" joint="waist" gear="4.0" ctrlrange="-10.0 10.0"/>
    <motor name="shoulder_motor" joint="shoulder" gear="3.0" ctrlrange="-10.0 10.0"/>
    <motor name="extend_motor" joint="extend" gear="10.0" ctrlrange="-10.0 10.0"/>
  </actuator>
</mujoco>
