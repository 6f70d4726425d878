<?xml version="1.0"?>
<!-- A 3-joint example arm for vsa2gen generate with the options urdf arms/wrist3.urdf and
     vsa arms/wrist3_vsa.toml (docs/arm.md). SI units (kg, m, kg m^2), as URDF prescribes. It is deliberately not in DH
     form: the base is mounted offset and turned, joint frames carry rpy rotations, the axes are
     along y, z and -x of their frames, the centres of mass are off-axis with rotated inertial
     frames, and a tool is attached by a fixed joint. The tests check the generated dynamics
     against Pinocchio's reading of this same file. -->
<robot name="wrist3">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0.1 -0.05 0.02" rpy="0 0 0.5"/>
  </joint>
  <link name="base">
    <inertial>
      <mass value="2.0"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
  <link name="upper">
    <inertial>
      <origin xyz="0.01 0.005 0.04" rpy="0.1 0.2 0.3"/>
      <mass value="0.2"/>
      <inertia ixx="3e-4" iyy="2.5e-4" izz="1e-4" ixy="1e-5" ixz="-2e-5" iyz="5e-6"/>
    </inertial>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="0 0.02 0.08" rpy="0.2 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
  <link name="fore">
    <inertial>
      <origin xyz="0.075 0 0.01" rpy="0 0.05 0"/>
      <mass value="0.1"/>
      <inertia ixx="2e-5" iyy="2e-4" izz="1.9e-4" ixy="0" ixz="3e-6" iyz="0"/>
    </inertial>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="fore"/>
    <child link="hand"/>
    <origin xyz="0.15 0 0" rpy="0 -0.3 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
  <link name="hand">
    <inertial>
      <origin xyz="0.03 0.01 -0.005" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1e-5" iyy="2e-5" izz="2e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="flange" type="fixed">
    <parent link="hand"/>
    <child link="tool"/>
    <origin xyz="0.06 0 0.01" rpy="0.4 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="4e-6" iyy="6e-6" izz="6e-6" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
</robot>
