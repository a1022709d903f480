<?xml version="1.0"?>
<!-- A SCARA-like two-joint arm: a yaw joint about z, then a second joint whose axis the
     origin's roll turns vertical, offsets and
     centre-of-mass offsets off the axes, a fixed tool link (merged). For tests/test_urdf.py. -->
<robot name="scara2">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0.05 0.02 0.15" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0.002" iyy="0.025" iyz="0.0015" izz="0.01"/>
    </inertial>
  </link>
  <link name="fore">
    <inertial>
      <origin xyz="0.2 0.01 0.0" rpy="0 0 1.5707963267948966"/>
      <mass value="1.2"/>
      <inertia ixx="0.004" ixy="0.0" ixz="0.0005" iyy="0.012" iyz="0.0" izz="0.011"/>
    </inertial>
  </link>
  <link name="tool">
    <inertial>
      <origin xyz="0.03 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="50" velocity="5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="0.0 0.05 0.3" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="30" velocity="5"/>
  </joint>
  <joint name="wrist_mount" type="fixed">
    <parent link="fore"/>
    <child link="tool"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
</robot>
