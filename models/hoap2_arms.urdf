<?xml version="1.0"?>
<!--
  Fujitsu HOAP-2: chest (torso) link and two 4-DOF arms, for drake-imit.

  Source: the fact sheet docs/hoap2_arm_facts.md (Webots Hoap2.proto,
  sections 2-5). SI units (m, kg, kg m^2, rad).

  Root link: `chest`, origin on the waist-pitch axis (the Webots robot root). The
  URDF does not weld it to the world: drake_imit.robot_model.build_arms applies
  the base pose in code. Frames: x forward, y to the robot's left, z up.

  Joint zero follows the Webots / real-robot convention: all joints at zero = arm
  pointing straight forward, horizontal; every link frame is then parallel to
  the chest frame and the arm runs along +x. The arm hangs at shoulder_pitch =
  +pi/2. The anatomical convention of the code (zero = hanging) is mapped onto
  these joints by drake_imit.robot_model.SIGN_TABLE, in one place.

  Joints per arm (<side> = left | right), Webots motor name in brackets:
    <side>_shoulder_pitch    axis (0 1 0)  [larm_joint_1 / rarm_joint_1]  at (-0.034, +-0.0995, 0.090)
    <side>_shoulder_roll     axis (0 0 1)  [larm_joint_2 / rarm_joint_2]  same point
    <side>_humeral_rotation  axis (1 0 0)  [larm_joint_3 / rarm_joint_3]  same point
    <side>_elbow             axis (0 1 0)  [larm_joint_4 / rarm_joint_4]  0.101 m along the upper arm
  Fixed: <side>_wrist (the Webots hand joint 5, not driven) 0.100 m past the
  elbow; <side>_hand = fingertip frame, 0.047 m past the wrist.
  Limits as in the fact sheet, section 3 (roll mirrored for the right arm);
  velocity 5 rad/s and effort 9 N m for every joint (the Webots values, placeholders).
  One <transmission> per arm joint, so Drake makes 8 actuators.

  Masses, CoMs and inertias (about the CoM, link frame) from section 5; the right
  arm uses its own Webots masses / CoMs, with the inertia products xy, yz mirrored.
  Choices not in the source: shoulder_link (Webots gives its mass only) gets a
  small cube-like inertia of 5.3e-5 kg m^2; the palm's CoM is put at the hand's
  geometric centre, 0.018 m past the wrist (Webots' (0,0,0) is a placeholder).
  Collision geometry: the chest's three boxes, the upper-arm box, the two forearm
  boxes and a palm box (hand mesh extent -0.012 ... +0.048 m from the wrist).
-->
<robot name="hoap2_arms">
  <material name="body_grey"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="joint_dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="arm_blue"><color rgba="0.20 0.35 0.75 1"/></material>
  <material name="hand_white"><color rgba="0.92 0.92 0.92 1"/></material>
  <link name="chest">
    <inertial>
      <origin xyz="-0.03 0.00028 0.0672" rpy="0 0 0"/>
      <mass value="2.37622"/>
      <inertia ixx="0.008602" iyy="0.011272" izz="0.009781" ixy="-1.6e-05" ixz="0.000478" iyz="-3e-06"/>
    </inertial>
    <visual name="chest_visual">
      <origin xyz="-0.021 0 0.056" rpy="0 0 0"/>
      <geometry><box size="0.1 0.134 0.135"/></geometry>
      <material name="body_grey"/>
    </visual>
    <visual name="backpack_visual">
      <origin xyz="-0.099 0 0.09" rpy="0 0 0"/>
      <geometry><box size="0.063 0.134 0.133"/></geometry>
      <material name="body_grey"/>
    </visual>
    <visual name="lower_rear_visual">
      <origin xyz="-0.089 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.043 0.134 0.053"/></geometry>
      <material name="body_grey"/>
    </visual>
    <collision name="chest_collision">
      <origin xyz="-0.021 0 0.056" rpy="0 0 0"/>
      <geometry><box size="0.1 0.134 0.135"/></geometry>
    </collision>
    <collision name="backpack_collision">
      <origin xyz="-0.099 0 0.09" rpy="0 0 0"/>
      <geometry><box size="0.063 0.134 0.133"/></geometry>
    </collision>
    <collision name="lower_rear_collision">
      <origin xyz="-0.089 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.043 0.134 0.053"/></geometry>
    </collision>
  </link>
  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="chest"/>
    <child link="left_shoulder_link"/>
    <origin xyz="-0.034 0.0995 0.09" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5882" upper="2.6354" effort="9" velocity="5"/>
  </joint>
  <link name="left_shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.199031"/>
      <inertia ixx="5.3e-05" iyy="5.3e-05" izz="5.3e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="left_shoulder_visual">
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.014" length="0.03"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="left_shoulder_roll" type="revolute">
    <parent link="left_shoulder_link"/>
    <child link="left_shoulder_bracket"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="1.6755" effort="9" velocity="5"/>
  </joint>
  <link name="left_shoulder_bracket">
    <inertial>
      <origin xyz="0.00991 -0.0001 -0.00228" rpy="0 0 0"/>
      <mass value="0.201439"/>
      <inertia ixx="0.000258" iyy="0.000278" izz="8.6e-05" ixy="0" ixz="-2e-05" iyz="0"/>
    </inertial>
    <visual name="left_bracket_visual">
      <origin xyz="0.0045 0 -0.021" rpy="0 0 0"/>
      <geometry><box size="0.053 0.044 0.096"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="left_humeral_rotation" type="revolute">
    <parent link="left_shoulder_bracket"/>
    <child link="left_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5882" upper="1.5882" effort="9" velocity="5"/>
  </joint>
  <link name="left_upper_arm">
    <inertial>
      <origin xyz="0.06836 -0.00295 -0.00003" rpy="0 0 0"/>
      <mass value="0.218287"/>
      <inertia ixx="5.6e-05" iyy="0.000105" izz="0.000117" ixy="2e-06" ixz="0" iyz="0"/>
    </inertial>
    <visual name="left_upper_arm_visual">
      <origin xyz="0.066 0 0" rpy="0 0 0"/>
      <geometry><box size="0.067 0.042 0.035"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <collision name="left_upper_arm_collision">
      <origin xyz="0.066 0 0" rpy="0 0 0"/>
      <geometry><box size="0.067 0.042 0.035"/></geometry>
    </collision>
  </link>
  <joint name="left_elbow" type="revolute">
    <parent link="left_upper_arm"/>
    <child link="left_forearm"/>
    <origin xyz="0.101 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0071" upper="0.01745" effort="9" velocity="5"/>
  </joint>
  <link name="left_forearm">
    <inertial>
      <origin xyz="0.04625 -0.00507 -0.0053" rpy="0 0 0"/>
      <mass value="0.167592"/>
      <inertia ixx="4.3e-05" iyy="0.000105" izz="0.00012" ixy="4e-06" ixz="9e-06" iyz="-3e-06"/>
    </inertial>
    <visual name="left_elbow_visual">
      <origin xyz="0.008 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.041 0.022"/></geometry>
      <material name="joint_dark"/>
    </visual>
    <visual name="left_forearm_visual">
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.042 0.03"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <collision name="left_elbow_collision">
      <origin xyz="0.008 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.041 0.022"/></geometry>
    </collision>
    <collision name="left_forearm_collision">
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.042 0.03"/></geometry>
    </collision>
  </link>
  <joint name="left_wrist" type="fixed">
    <parent link="left_forearm"/>
    <child link="left_palm"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="left_palm">
    <inertial>
      <origin xyz="0.018 0 0" rpy="0 0 0"/>
      <mass value="0.0472"/>
      <inertia ixx="6e-06" iyy="2.7e-05" izz="3.1e-05" ixy="-7e-06" ixz="0" iyz="0"/>
    </inertial>
    <visual name="left_palm_visual">
      <origin xyz="0.018 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.03 0.027"/></geometry>
      <material name="hand_white"/>
    </visual>
    <collision name="left_palm_collision">
      <origin xyz="0.018 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.03 0.027"/></geometry>
    </collision>
  </link>
  <joint name="left_fingertip" type="fixed">
    <parent link="left_palm"/>
    <child link="left_hand"/>
    <origin xyz="0.047 0 0" rpy="0 0 0"/>
  </joint>
  <link name="left_hand"/>
  <joint name="right_shoulder_pitch" type="revolute">
    <parent link="chest"/>
    <child link="right_shoulder_link"/>
    <origin xyz="-0.034 -0.0995 0.09" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5882" upper="2.6354" effort="9" velocity="5"/>
  </joint>
  <link name="right_shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.199031"/>
      <inertia ixx="5.3e-05" iyy="5.3e-05" izz="5.3e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="right_shoulder_visual">
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.014" length="0.03"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="right_shoulder_roll" type="revolute">
    <parent link="right_shoulder_link"/>
    <child link="right_shoulder_bracket"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6755" upper="0.0175" effort="9" velocity="5"/>
  </joint>
  <link name="right_shoulder_bracket">
    <inertial>
      <origin xyz="0.00991 0.0001 -0.00228" rpy="0 0 0"/>
      <mass value="0.201439"/>
      <inertia ixx="0.000258" iyy="0.000278" izz="8.6e-05" ixy="0" ixz="-2e-05" iyz="0"/>
    </inertial>
    <visual name="right_bracket_visual">
      <origin xyz="0.0045 0 -0.021" rpy="0 0 0"/>
      <geometry><box size="0.053 0.044 0.096"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="right_humeral_rotation" type="revolute">
    <parent link="right_shoulder_bracket"/>
    <child link="right_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5882" upper="1.5882" effort="9" velocity="5"/>
  </joint>
  <link name="right_upper_arm">
    <inertial>
      <origin xyz="0.06863 0.00297 0.00008" rpy="0 0 0"/>
      <mass value="0.220645"/>
      <inertia ixx="5.6e-05" iyy="0.000105" izz="0.000117" ixy="-2e-06" ixz="0" iyz="0"/>
    </inertial>
    <visual name="right_upper_arm_visual">
      <origin xyz="0.066 0 0" rpy="0 0 0"/>
      <geometry><box size="0.067 0.042 0.035"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <collision name="right_upper_arm_collision">
      <origin xyz="0.066 0 0" rpy="0 0 0"/>
      <geometry><box size="0.067 0.042 0.035"/></geometry>
    </collision>
  </link>
  <joint name="right_elbow" type="revolute">
    <parent link="right_upper_arm"/>
    <child link="right_forearm"/>
    <origin xyz="0.101 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0071" upper="0.01745" effort="9" velocity="5"/>
  </joint>
  <link name="right_forearm">
    <inertial>
      <origin xyz="0.04624 0.00506 -0.0053" rpy="0 0 0"/>
      <mass value="0.167552"/>
      <inertia ixx="4.3e-05" iyy="0.000105" izz="0.00012" ixy="-4e-06" ixz="9e-06" iyz="3e-06"/>
    </inertial>
    <visual name="right_elbow_visual">
      <origin xyz="0.008 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.041 0.022"/></geometry>
      <material name="joint_dark"/>
    </visual>
    <visual name="right_forearm_visual">
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.042 0.03"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <collision name="right_elbow_collision">
      <origin xyz="0.008 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.041 0.022"/></geometry>
    </collision>
    <collision name="right_forearm_collision">
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.042 0.03"/></geometry>
    </collision>
  </link>
  <joint name="right_wrist" type="fixed">
    <parent link="right_forearm"/>
    <child link="right_palm"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_palm">
    <inertial>
      <origin xyz="0.018 0 0" rpy="0 0 0"/>
      <mass value="0.0472"/>
      <inertia ixx="6e-06" iyy="2.7e-05" izz="3.1e-05" ixy="7e-06" ixz="0" iyz="0"/>
    </inertial>
    <visual name="right_palm_visual">
      <origin xyz="0.018 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.03 0.027"/></geometry>
      <material name="hand_white"/>
    </visual>
    <collision name="right_palm_collision">
      <origin xyz="0.018 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.03 0.027"/></geometry>
    </collision>
  </link>
  <joint name="right_fingertip" type="fixed">
    <parent link="right_palm"/>
    <child link="right_hand"/>
    <origin xyz="0.047 0 0" rpy="0 0 0"/>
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
