<!-- Broken on purpose (tests/test_mjcf.py): a negative mass. -->
<mujoco model="bad">
  <compiler angle="radian"/>
  <worldbody>
    <body name="l1" pos="0 0 0.1">
      <joint name="a" axis="0 0 1" range="-3 3"/>
      <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="l2" pos="0.3 0 0">
        <joint name="b" axis="0 1 0" range="-3 3"/>
        <inertial pos="0.1 0 0" mass="-1" diaginertia="0.01 0.01 0.01"/>
        <body name="l3" pos="0.3 0 0">
          <joint name="c" axis="0 1 0" range="-3 3"/>
          <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
          <site name="tip" pos="0.2 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="a" gear="50" ctrlrange="-10 10"/>
    <motor joint="b" gear="50" ctrlrange="-10 10"/>
    <motor joint="c" gear="50" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
