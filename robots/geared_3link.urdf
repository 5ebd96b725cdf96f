<?xml version="1.0"?>
<!-- 3-link vertical arm with gearboxes (issue 24): the plane is x-z, joint axes along y, gravity -z -->
<robot name="geared_3link" xmlns:drake="http://drake.mit.edu">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.125 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.00625" iyz="0" izz="0.00625"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.075 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.0009375" iyz="0" izz="0.0009375"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="40.0" velocity="3.0"/>
    <dynamics damping="0.8" friction="0.5"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20.0" velocity="3.0"/>
    <dynamics damping="0.4" friction="0.3"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.25 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="6.0" velocity="4.0"/>
    <dynamics damping="0.1" friction="0.1"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_fixed" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.15 0 0"/>
  </joint>
  <transmission name="trans1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor1">
      <mechanicalReduction>50.0</mechanicalReduction>
      <drake:rotor_inertia value="2e-05"/>
      <drake:gear_ratio value="50.0"/>
    </actuator>
  </transmission>
  <transmission name="trans2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor2">
      <mechanicalReduction>50.0</mechanicalReduction>
      <drake:rotor_inertia value="1.2e-05"/>
      <drake:gear_ratio value="50.0"/>
    </actuator>
  </transmission>
  <transmission name="trans3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor3">
      <mechanicalReduction>30.0</mechanicalReduction>
      <drake:rotor_inertia value="5e-06"/>
      <drake:gear_ratio value="30.0"/>
    </actuator>
  </transmission>
</robot>
