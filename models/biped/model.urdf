<?xml version="1.0"?>
<!-- roughgen biped: 62 kg, 12 actuated joints (hip yaw/roll/pitch, knee, ankle pitch/roll per leg),
     rectangular feet with four sole-corner frames. Box inertias; SI units; x forward, y left, z up. -->
<robot name="biped">
  <link name="pelvis">
    <inertial><origin xyz="0 0 0"/><mass value="8"/>
      <inertia ixx="0.0696" ixy="0" ixz="0" iyy="0.0362667" iyz="0" izz="0.0866667"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.2 0.3 0.12"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.2 0.3 0.12"/></geometry></collision>
  </link>
  <link name="torso">
    <inertial><origin xyz="0 0 0.25"/><mass value="25"/>
      <inertia ixx="0.588542" ixy="0" ixz="0" iyy="0.463542" iyz="0" izz="0.385417"/></inertial>
    <visual><origin xyz="0 0 0.25"/><geometry><box size="0.25 0.35 0.4"/></geometry></visual>
    <collision><origin xyz="0 0 0.25"/><geometry><box size="0.25 0.35 0.4"/></geometry></collision>
  </link>
  <joint name="torso_fixed" type="fixed">
    <parent link="pelvis"/><child link="torso"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="l_hip_yaw_link">
    <inertial><origin xyz="0 0 -0.04"/><mass value="1.5"/>
      <inertia ixx="0.0016" ixy="0" ixz="0" iyy="0.0016" iyz="0" izz="0.0016"/></inertial>
    <visual><origin xyz="0 0 -0.04"/><geometry><box size="0.08 0.08 0.08"/></geometry></visual>
    <collision><origin xyz="0 0 -0.04"/><geometry><box size="0.08 0.08 0.08"/></geometry></collision>
  </link>
  <joint name="l_hip_yaw" type="revolute">
    <parent link="pelvis"/><child link="l_hip_yaw_link"/>
    <origin xyz="0 0.1 -0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <link name="l_hip_roll_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.5"/>
      <inertia ixx="0.0016" ixy="0" ixz="0" iyy="0.0016" iyz="0" izz="0.0016"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.08 0.08 0.08"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.08 0.08 0.08"/></geometry></collision>
  </link>
  <joint name="l_hip_roll" type="revolute">
    <parent link="l_hip_yaw_link"/><child link="l_hip_roll_link"/>
    <origin xyz="0 0 -0.08" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="150" velocity="10"/>
  </joint>
  <link name="l_thigh">
    <inertial><origin xyz="0 0 -0.2"/><mass value="6"/>
      <inertia ixx="0.085" ixy="0" ixz="0" iyy="0.085" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.1 0.1 0.4"/></geometry></visual>
    <collision><origin xyz="0 0 -0.2"/><geometry><box size="0.1 0.1 0.4"/></geometry></collision>
  </link>
  <joint name="l_hip_pitch" type="revolute">
    <parent link="l_hip_roll_link"/><child link="l_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="0.8" effort="150" velocity="10"/>
  </joint>
  <link name="l_shank">
    <inertial><origin xyz="0 0 -0.2"/><mass value="3.5"/>
      <inertia ixx="0.0485333" ixy="0" ixz="0" iyy="0.0485333" iyz="0" izz="0.00373333"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.08 0.08 0.4"/></geometry></visual>
    <collision><origin xyz="0 0 -0.2"/><geometry><box size="0.08 0.08 0.4"/></geometry></collision>
  </link>
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/><child link="l_shank"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.3" effort="200" velocity="10"/>
  </joint>
  <link name="l_ankle_pitch_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.000208333" ixy="0" ixz="0" iyy="0.000208333" iyz="0" izz="0.000208333"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.05 0.05 0.05"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.05 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="l_ankle_pitch" type="revolute">
    <parent link="l_shank"/><child link="l_ankle_pitch_link"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/>
  </joint>
  <link name="l_foot">
    <inertial><origin xyz="0.03 0 -0.05"/><mass value="1.5"/>
      <inertia ixx="0.0021125" ixy="0" ixz="0" iyy="0.0063625" iyz="0" izz="0.00785"/></inertial>
    <visual><origin xyz="0.03 0 -0.05"/><geometry><box size="0.22 0.12 0.05"/></geometry></visual>
    <collision><origin xyz="0.03 0 -0.05"/><geometry><box size="0.22 0.12 0.05"/></geometry></collision>
  </link>
  <joint name="l_ankle_roll" type="revolute">
    <parent link="l_ankle_pitch_link"/><child link="l_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="60" velocity="10"/>
  </joint>
  <link name="l_sole_0"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="l_sole_0_fixed" type="fixed">
    <parent link="l_foot"/><child link="l_sole_0"/>
    <origin xyz="0.14 0.06 -0.075" rpy="0 0 0"/>
  </joint>
  <link name="l_sole_1"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="l_sole_1_fixed" type="fixed">
    <parent link="l_foot"/><child link="l_sole_1"/>
    <origin xyz="0.14 -0.06 -0.075" rpy="0 0 0"/>
  </joint>
  <link name="l_sole_2"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="l_sole_2_fixed" type="fixed">
    <parent link="l_foot"/><child link="l_sole_2"/>
    <origin xyz="-0.08 0.06 -0.075" rpy="0 0 0"/>
  </joint>
  <link name="l_sole_3"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="l_sole_3_fixed" type="fixed">
    <parent link="l_foot"/><child link="l_sole_3"/>
    <origin xyz="-0.08 -0.06 -0.075" rpy="0 0 0"/>
  </joint>
  <link name="r_hip_yaw_link">
    <inertial><origin xyz="0 0 -0.04"/><mass value="1.5"/>
      <inertia ixx="0.0016" ixy="0" ixz="0" iyy="0.0016" iyz="0" izz="0.0016"/></inertial>
    <visual><origin xyz="0 0 -0.04"/><geometry><box size="0.08 0.08 0.08"/></geometry></visual>
    <collision><origin xyz="0 0 -0.04"/><geometry><box size="0.08 0.08 0.08"/></geometry></collision>
  </link>
  <joint name="r_hip_yaw" type="revolute">
    <parent link="pelvis"/><child link="r_hip_yaw_link"/>
    <origin xyz="0 -0.1 -0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <link name="r_hip_roll_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.5"/>
      <inertia ixx="0.0016" ixy="0" ixz="0" iyy="0.0016" iyz="0" izz="0.0016"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.08 0.08 0.08"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.08 0.08 0.08"/></geometry></collision>
  </link>
  <joint name="r_hip_roll" type="revolute">
    <parent link="r_hip_yaw_link"/><child link="r_hip_roll_link"/>
    <origin xyz="0 0 -0.08" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="150" velocity="10"/>
  </joint>
  <link name="r_thigh">
    <inertial><origin xyz="0 0 -0.2"/><mass value="6"/>
      <inertia ixx="0.085" ixy="0" ixz="0" iyy="0.085" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.1 0.1 0.4"/></geometry></visual>
    <collision><origin xyz="0 0 -0.2"/><geometry><box size="0.1 0.1 0.4"/></geometry></collision>
  </link>
  <joint name="r_hip_pitch" type="revolute">
    <parent link="r_hip_roll_link"/><child link="r_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="0.8" effort="150" velocity="10"/>
  </joint>
  <link name="r_shank">
    <inertial><origin xyz="0 0 -0.2"/><mass value="3.5"/>
      <inertia ixx="0.0485333" ixy="0" ixz="0" iyy="0.0485333" iyz="0" izz="0.00373333"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.08 0.08 0.4"/></geometry></visual>
    <collision><origin xyz="0 0 -0.2"/><geometry><box size="0.08 0.08 0.4"/></geometry></collision>
  </link>
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/><child link="r_shank"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.3" effort="200" velocity="10"/>
  </joint>
  <link name="r_ankle_pitch_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.000208333" ixy="0" ixz="0" iyy="0.000208333" iyz="0" izz="0.000208333"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.05 0.05 0.05"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.05 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="r_ankle_pitch" type="revolute">
    <parent link="r_shank"/><child link="r_ankle_pitch_link"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/>
  </joint>
  <link name="r_foot">
    <inertial><origin xyz="0.03 0 -0.05"/><mass value="1.5"/>
      <inertia ixx="0.0021125" ixy="0" ixz="0" iyy="0.0063625" iyz="0" izz="0.00785"/></inertial>
    <visual><origin xyz="0.03 0 -0.05"/><geometry><box size="0.22 0.12 0.05"/></geometry></visual>
    <collision><origin xyz="0.03 0 -0.05"/><geometry><box size="0.22 0.12 0.05"/></geometry></collision>
  </link>
  <joint name="r_ankle_roll" type="revolute">
    <parent link="r_ankle_pitch_link"/><child link="r_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="60" velocity="10"/>
  </joint>
  <link name="r_sole_0"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="r_sole_0_fixed" type="fixed">
    <parent link="r_foot"/><child link="r_sole_0"/>
    <origin xyz="0.14 0.06 -0.075" rpy="0 0 0"/>
  </joint>
  <link name="r_sole_1"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="r_sole_1_fixed" type="fixed">
    <parent link="r_foot"/><child link="r_sole_1"/>
    <origin xyz="0.14 -0.06 -0.075" rpy="0 0 0"/>
  </joint>
  <link name="r_sole_2"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="r_sole_2_fixed" type="fixed">
    <parent link="r_foot"/><child link="r_sole_2"/>
    <origin xyz="-0.08 0.06 -0.075" rpy="0 0 0"/>
  </joint>
  <link name="r_sole_3"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="r_sole_3_fixed" type="fixed">
    <parent link="r_foot"/><child link="r_sole_3"/>
    <origin xyz="-0.08 -0.06 -0.075" rpy="0 0 0"/>
  </joint>
</robot>
