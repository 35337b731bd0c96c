<!-- Written for the tests of derive/mjcf.py (not a published robot): a four-joint arm
     that uses what the reader reads, each checked against MuJoCo on this file.
     Angles are in degrees (MuJoCo's default: no angle attribute), euler angles in the
     intrinsic sequence zyx; default classes with childclass and class; joints with pos
     off the body origin, a ref, armature, damping, frictionloss; inertials by quat +
     diaginertia, by fullinertia, by euler; frames by quat, axisangle, xyaxes and zaxis;
     motors with their own armature and damping (MuJoCo adds gear² times them to the
     joint's); a massive body fixed to the last link; a two-finger gripper (slide joints coupled by
     an equality) that is locked; a tool site named *_tcp among other sites. -->
<mujoco model="features_arm">
  <compiler eulerseq="zyx"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <joint damping="0.5" armature="0.01"/>
    <default class="big">
      <joint armature="0.2" frictionloss="1.5" range="-170 170"/>
      <geom mass="0"/>
    </default>
    <default class="finger">
      <joint type="slide" axis="0 1 0" range="0 0.04" armature="0.001"/>
    </default>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.1">
      <inertial pos="0 0 0" mass="5" diaginertia="0.1 0.1 0.1"/>
      <body name="link1" pos="0 0 0.2" euler="30 0 0" childclass="big">
        <joint name="j1" axis="0 0 1"/>
        <inertial pos="0.01 0.02 0.1" quat="0.9 0.1 0.2 0.3" mass="3" diaginertia="0.03 0.02 0.015"/>
        <geom type="capsule" size="0.05" fromto="0 0 0 0 0 0.3"/>
        <body name="link2" pos="0 0.05 0.3" axisangle="1 0 0 -90">
          <joint name="j2" axis="0 0 1" pos="0.02 0.01 0.02" ref="10"/>
          <inertial pos="0.2 0 0.01" mass="2.5" fullinertia="0.01 0.08 0.08 0.001 -0.002 0.0005"/>
          <body name="link3" pos="0.4 0 0" xyaxes="0 1 0 -1 0 0">
            <joint name="j3" class="big" axis="0 0 1" range="-120 135" damping="0.8"/>
            <inertial pos="0.15 0 0" euler="0 20 10" mass="1.5" diaginertia="0.002 0.02 0.021"/>
            <body name="link4" pos="0.3 0 0" zaxis="1 0 0">
              <joint name="j4" type="slide" axis="0 0 1" range="-0.05 0.1" ref="0.02" damping="3" frictionloss="2"/>
              <inertial pos="0 0 0.05" mass="0.8" diaginertia="0.002 0.002 0.001"/>
              <site name="camera_mount" pos="0.05 0 0"/>
              <body name="hand" pos="0 0 0.12" quat="0 0 0 1">
                <inertial pos="0 0 0.02" mass="0.4" diaginertia="0.0004 0.0003 0.0003"/>
                <site name="hand_tcp" pos="0 0 0.1" euler="0 0 45"/>
                <body name="finger_left" pos="0 0.01 0.05" childclass="finger">
                  <joint name="finger_left_joint"/>
                  <inertial pos="0 0 0.02" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
                </body>
                <body name="finger_right" pos="0 -0.01 0.05" euler="180 0 0" childclass="finger">
                  <joint name="finger_right_joint"/>
                  <inertial pos="0 0 0.02" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="finger_right_joint" joint2="finger_left_joint" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <motor name="m1" joint="j1" gear="100" ctrlrange="-12 12" armature="1e-5"/>
    <motor name="m2" joint="j2" gear="80" ctrlrange="-12 12"/>
    <general name="m3" joint="j3" gear="20" gainprm="2" ctrlrange="-24 24"/>
    <motor name="m4" joint="j4" gear="400" ctrllimited="true" ctrlrange="-10 10" damping="1e-5"/>
    <position name="grip" joint="finger_left_joint" kp="100" ctrlrange="0 0.04"/>
  </actuator>
</mujoco>
