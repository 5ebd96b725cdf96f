<mujoco model="broken">
  <worldbody>
    <body name="a">
      <joint name="j" type="hinge"/>
  </worldbody>
</mujoco>
