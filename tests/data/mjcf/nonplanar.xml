<!-- Test data written for smcgen: two actuated hinges whose axes are at right angles. -->
<mujoco model="twisted">
  <worldbody>
    <body name="a">
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
      <body name="b" pos="0.3 0 0">
        <joint name="pitch" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="yaw"/>
    <motor joint="pitch"/>
  </actuator>
</mujoco>
