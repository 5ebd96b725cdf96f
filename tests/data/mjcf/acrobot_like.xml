<!-- Test data written for smcgen: a double pendulum in a vertical plane with a motor on the
     elbow only (as dm_control's acrobot): underactuated, import-mjcf must refuse it. -->
<mujoco model="acrobot">
  <worldbody>
    <body name="upper" pos="0 0 2">
      <joint name="shoulder" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -1" size="0.05"/>
      <body name="lower" pos="0 0 -1">
        <joint name="elbow" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -1" size="0.05"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="elbow" joint="elbow" gear="2"/>
  </actuator>
</mujoco>
