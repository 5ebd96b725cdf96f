<!-- Test data for smcgen import-mjcf, written for smcgen: a horizontal two-link arm in the layout
     of dm_control's suite reacher (capsule links whose inertia MuJoCo computes from the geoms, a
     fixed fingertip body, joint motors with a gear and a control range, and a target body on two
     unactuated slide joints that is not part of the arm). -->
<mujoco model="planar reacher">
  <compiler angle="degree"/>
  <option timestep="0.01">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.02" armature="0.001"/>
    <motor gear="0.05" ctrlrange="-1 1" ctrllimited="true"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0.4 0.4 0.1"/>
    <body name="upper" pos="0 0 0.02">
      <joint name="shoulder"/>
      <geom name="upper" type="capsule" fromto="0 0 0 0.12 0 0" size="0.011" density="1000"/>
      <body name="fore" pos="0.12 0 0">
        <joint name="elbow" limited="true" range="-150 150"/>
        <geom name="fore" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01" density="1000"/>
        <body name="tip" pos="0.11 0 0">
          <geom name="tip" type="sphere" size="0.012" density="1000"/>
        </body>
      </body>
    </body>
    <body name="goal" pos="0 0 0.02">
      <joint name="goal_x" type="slide" axis="1 0 0" limited="true" range="-0.25 0.25" damping="0"/>
      <joint name="goal_y" type="slide" axis="0 1 0" limited="true" range="-0.25 0.25" damping="0"/>
      <geom name="goal" type="sphere" size="0.03" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="shoulder"/>
    <motor name="elbow" joint="elbow"/>
  </actuator>
</mujoco>
