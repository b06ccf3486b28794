<?xml version="1.0"?>
<!--
  Human demonstrator (adult, 1.75 m, about 75 kg): torso and two 4-DOF arms with
  the SAME joint layout, axes and zero convention as hoap2_arms.urdf, so one sign
  table (drake_imit.robot_model.SIGN_TABLE) maps the shared anatomical angles to
  both models.

  Root link: `torso`, origin at the mid-point between the two shoulder joint
  centres (welded to the world in code, not here). Frames: x forward, y to the
  person's left, z up. Zero = arm pointing straight forward, horizontal (the
  arm hangs at shoulder_pitch = +pi/2), link frames parallel to the torso.

  Joints per arm (<side> = left | right):
    <side>_shoulder_pitch    axis (0 1 0)  at (0, +-0.185, 0)
    <side>_shoulder_roll     axis (0 0 1)  same point
    <side>_humeral_rotation  axis (1 0 0)  same point
    <side>_elbow             axis (0 1 0)  0.326 m along the upper arm
  Fixed: <side>_wrist 0.256 m past the elbow; <side>_hand = fingertip frame,
  0.189 m past the wrist (Winter's ratios 0.186 H, 0.146 H, 0.108 H for H = 1.75 m;
  shoulder joint centres 0.37 m apart, an estimate inside the 0.40 m bi-acromial
  breadth; fact sheet section 7).

  Joint limits (anatomical, both arms; URDF limits follow through the sign
  table): shoulder flexion -60 ... 180 deg, abduction -50 (horizontal adduction
  across the chest) ... 170 deg, humeral rotation -90 (internal) ... 90 deg
  (external), elbow flexion -2 ... 150 deg.
  Segment masses (Winter, ~75 kg): upper arm 2.1 kg, forearm 1.2 kg, hand 0.45 kg,
  CoM at 0.436 / 0.430 / ~0.42 of the segment from its proximal end, transverse
  radius of gyration 0.322 / 0.303 / 0.297 of the segment length. The two shoulder
  links between the coincident shoulder axes are light (0.05 kg) stand-ins.
  Effort 60 N m at the shoulder, 40 N m at the elbow; velocity 10 rad/s.
-->
<robot name="human_arms">
  <material name="shirt"><color rgba="0.30 0.55 0.35 1"/></material>
  <material name="skin"><color rgba="0.90 0.72 0.60 1"/></material>
  <material name="joint_dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="35"/>
      <inertia ixx="1.11183" iyy="1.05583" izz="0.338333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="torso_visual">
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><box size="0.22 0.26 0.56"/></geometry>
      <material name="shirt"/>
    </visual>
    <visual name="head_visual">
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.10"/></geometry>
      <material name="skin"/>
    </visual>
    <collision name="torso_collision">
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><box size="0.22 0.26 0.56"/></geometry>
    </collision>
  </link>
  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="left_shoulder_link"/>
    <origin xyz="0 0.185 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="2.618" effort="60" velocity="10"/>
  </joint>
  <link name="left_shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="2e-05" iyy="2e-05" izz="2e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="left_shoulder_visual">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="shirt"/>
    </visual>
  </link>
  <joint name="left_shoulder_roll" type="revolute">
    <parent link="left_shoulder_link"/>
    <child link="left_shoulder_bracket"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8727" upper="2.9671" effort="60" velocity="10"/>
  </joint>
  <link name="left_shoulder_bracket">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="2e-05" iyy="2e-05" izz="2e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="left_humeral_rotation" type="revolute">
    <parent link="left_shoulder_bracket"/>
    <child link="left_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="60" velocity="10"/>
  </joint>
  <link name="left_upper_arm">
    <inertial>
      <origin xyz="0.142136 0 0" rpy="0 0 0"/>
      <mass value="2.1"/>
      <inertia ixx="0.00212625" iyy="0.0231402" izz="0.0231402" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="left_upper_arm_visual">
      <origin xyz="0.163 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.045" length="0.286"/></geometry>
      <material name="shirt"/>
    </visual>
    <collision name="left_upper_arm_collision">
      <origin xyz="0.163 0 0" rpy="0 0 0"/>
      <geometry><box size="0.266 0.09 0.09"/></geometry>
    </collision>
  </link>
  <joint name="left_elbow" type="revolute">
    <parent link="left_upper_arm"/>
    <child link="left_forearm"/>
    <origin xyz="0.326 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.618" upper="0.0349" effort="40" velocity="10"/>
  </joint>
  <link name="left_forearm">
    <inertial>
      <origin xyz="0.11008 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.000735" iyy="0.00722015" izz="0.00722015" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="left_forearm_visual">
      <origin xyz="0.128 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.035" length="0.256"/></geometry>
      <material name="skin"/>
    </visual>
    <collision name="left_forearm_collision">
      <origin xyz="0.128 0 0" rpy="0 0 0"/>
      <geometry><box size="0.216 0.07 0.07"/></geometry>
    </collision>
  </link>
  <joint name="left_wrist" type="fixed">
    <parent link="left_forearm"/>
    <child link="left_palm"/>
    <origin xyz="0.256 0 0" rpy="0 0 0"/>
  </joint>
  <link name="left_palm">
    <inertial>
      <origin xyz="0.08 0 0" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="0.0003" iyy="0.00141791" izz="0.00141791" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="left_palm_visual">
      <origin xyz="0.0945 0 0" rpy="0 0 0"/>
      <geometry><box size="0.189 0.08 0.03"/></geometry>
      <material name="skin"/>
    </visual>
    <collision name="left_palm_collision">
      <origin xyz="0.1045 0 0" rpy="0 0 0"/>
      <geometry><box size="0.169 0.08 0.03"/></geometry>
    </collision>
  </link>
  <joint name="left_fingertip" type="fixed">
    <parent link="left_palm"/>
    <child link="left_hand"/>
    <origin xyz="0.189 0 0" rpy="0 0 0"/>
  </joint>
  <link name="left_hand"/>
  <joint name="right_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="right_shoulder_link"/>
    <origin xyz="0 -0.185 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="2.618" effort="60" velocity="10"/>
  </joint>
  <link name="right_shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="2e-05" iyy="2e-05" izz="2e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="right_shoulder_visual">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="shirt"/>
    </visual>
  </link>
  <joint name="right_shoulder_roll" type="revolute">
    <parent link="right_shoulder_link"/>
    <child link="right_shoulder_bracket"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="0.8727" effort="60" velocity="10"/>
  </joint>
  <link name="right_shoulder_bracket">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="2e-05" iyy="2e-05" izz="2e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="right_humeral_rotation" type="revolute">
    <parent link="right_shoulder_bracket"/>
    <child link="right_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="60" velocity="10"/>
  </joint>
  <link name="right_upper_arm">
    <inertial>
      <origin xyz="0.142136 0 0" rpy="0 0 0"/>
      <mass value="2.1"/>
      <inertia ixx="0.00212625" iyy="0.0231402" izz="0.0231402" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="right_upper_arm_visual">
      <origin xyz="0.163 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.045" length="0.286"/></geometry>
      <material name="shirt"/>
    </visual>
    <collision name="right_upper_arm_collision">
      <origin xyz="0.163 0 0" rpy="0 0 0"/>
      <geometry><box size="0.266 0.09 0.09"/></geometry>
    </collision>
  </link>
  <joint name="right_elbow" type="revolute">
    <parent link="right_upper_arm"/>
    <child link="right_forearm"/>
    <origin xyz="0.326 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.618" upper="0.0349" effort="40" velocity="10"/>
  </joint>
  <link name="right_forearm">
    <inertial>
      <origin xyz="0.11008 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.000735" iyy="0.00722015" izz="0.00722015" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="right_forearm_visual">
      <origin xyz="0.128 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.035" length="0.256"/></geometry>
      <material name="skin"/>
    </visual>
    <collision name="right_forearm_collision">
      <origin xyz="0.128 0 0" rpy="0 0 0"/>
      <geometry><box size="0.216 0.07 0.07"/></geometry>
    </collision>
  </link>
  <joint name="right_wrist" type="fixed">
    <parent link="right_forearm"/>
    <child link="right_palm"/>
    <origin xyz="0.256 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_palm">
    <inertial>
      <origin xyz="0.08 0 0" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="0.0003" iyy="0.00141791" izz="0.00141791" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="right_palm_visual">
      <origin xyz="0.0945 0 0" rpy="0 0 0"/>
      <geometry><box size="0.189 0.08 0.03"/></geometry>
      <material name="skin"/>
    </visual>
    <collision name="right_palm_collision">
      <origin xyz="0.1045 0 0" rpy="0 0 0"/>
      <geometry><box size="0.169 0.08 0.03"/></geometry>
    </collision>
  </link>
  <joint name="right_fingertip" type="fixed">
    <parent link="right_palm"/>
    <child link="right_hand"/>
    <origin xyz="0.189 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_hand"/>
  <transmission name="left_shoulder_pitch_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_shoulder_pitch">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="left_shoulder_pitch_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="left_shoulder_roll_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_shoulder_roll">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="left_shoulder_roll_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="left_humeral_rotation_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_humeral_rotation">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="left_humeral_rotation_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="left_elbow_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_elbow">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="left_elbow_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="right_shoulder_pitch_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_shoulder_pitch">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="right_shoulder_pitch_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="right_shoulder_roll_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_shoulder_roll">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="right_shoulder_roll_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="right_humeral_rotation_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_humeral_rotation">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="right_humeral_rotation_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="right_elbow_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_elbow">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="right_elbow_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
</robot>
