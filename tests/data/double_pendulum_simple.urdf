<?xml version="1.0"?>
<!-- A small double pendulum written for the tests, equivalent in structure to example-robot-data's
     double_pendulum_simple.urdf: its robot name starts with a digit, two continuous joints about x,
     links hanging along -z, effort limits, no friction.  Not a copy of that file. -->
<robot name="2dof_planar">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.1"/>
      <mass value="0.2"/>
      <inertia ixx="0.00067" ixy="0" ixz="0" iyy="0.00067" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.1"/>
      <mass value="0.1"/>
      <inertia ixx="0.000335" ixy="0" ixz="0" iyy="0.000335" iyz="0" izz="0.000005"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="2.0" velocity="10.0"/>
  </joint>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.2"/>
    <axis xyz="1 0 0"/>
    <limit effort="1.0" velocity="10.0"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0 0 -0.2"/>
  </joint>
</robot>
