<?xml version="1.0"?>
<!--
  The 19-DoF Bioloid (ROBOTIS Type A humanoid plus a head-pan servo, ID 19) of the paper
  "Evolution of Biped Walking Using Neural Oscillators and Physical Simulation".
  Sources of every number: sim-harness/README.md, section "Robot model".
  Summary:
  - Frames: every link frame is parallel to the robot frame (x forward, y left, z up) at q = 0,
    which is standing straight with the arms hanging: the angle convention of the controller's
    BIOLOID_19 layout (pitch about +y, roll about +x, yaw about +z).
  - Joint order, axes and leg offsets: the public Type A xacro (verlab/bioloid_common,
    jsweaffordjr/bioloidsim): hip yaw 65.5 mm below and 38.5 mm beside the torso origin,
    hip roll/pitch 50 mm below the yaw, knee (14.5 mm forward, 75 mm down), ankle
    (14.5 mm back, 71 mm down), foot box 101 x 61 x 9 mm centred 27.7 mm below the ankle.
  - Shoulder pitch axis 45 mm above the torso origin, so that the shoulder stands 0.339 m
    above the floor: the paper's "shoulder height of 34cm".
  - Masses: a budget of 19 AX-12 servos (54.6 g each, ROBOTIS e-manual) plus brackets,
    controller and battery that adds up to the paper's "approx. 2.2kg"; inertias are those
    of uniform boxes of the collision shapes.
  - Limits: the controller's BIOLOID_19 limits (a test compares them). Effort and velocity
    are the AX-12 datasheet stall torque (1.5 N m) and no-load speed (59 rpm); rapier ignores them.
  Joint names carry the servo ID: id13_r_knee is servo 13.
-->
<robot name="bioloid19">
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.87"/>
      <inertia ixx="1.7690e-03" ixy="0" ixz="0" iyy="1.3992e-03" iyz="0" izz="1.0803e-03"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><box size="0.07 0.1 0.12"/></geometry>
    </collision>
  </link>
  <link name="head">
    <inertial>
      <origin xyz="0 0 0.0275" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1.6875e-05" ixy="0" ixz="0" iyy="1.6875e-05" iyz="0" izz="1.6875e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0275" rpy="0 0 0"/>
      <geometry><box size="0.045 0.045 0.045"/></geometry>
    </collision>
  </link>
  <link name="r_shoulder">
    <inertial>
      <origin xyz="0 -0.012 -0.005" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="1.5173e-05" ixy="0" ixz="0" iyy="1.8958e-05" iyz="0" izz="1.0506e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.012 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.035 0.024 0.045"/></geometry>
    </collision>
  </link>
  <link name="r_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.034" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="3.2551e-05" ixy="0" ixz="0" iyy="3.2551e-05" iyz="0" izz="1.1947e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.034" rpy="0 0 0"/>
      <geometry><box size="0.032 0.032 0.0675"/></geometry>
    </collision>
  </link>
  <link name="r_forearm">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="2.3947e-05" ixy="0" ixz="0" iyy="2.3947e-05" iyz="0" izz="5.2267e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><box size="0.028 0.028 0.08"/></geometry>
    </collision>
  </link>
  <link name="r_hip_yaw">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="1.4292e-05" ixy="0" ixz="0" iyy="1.6479e-05" iyz="0" izz="1.6479e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.04 0.035 0.035"/></geometry>
    </collision>
  </link>
  <link name="r_hip_roll">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1.4167e-05" ixy="0" ixz="0" iyy="1.4167e-05" iyz="0" izz="1.6333e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.035 0.03"/></geometry>
    </collision>
  </link>
  <link name="r_thigh">
    <inertial>
      <origin xyz="0.007 0 -0.04" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="2.8470e-05" ixy="0" ixz="0" iyy="2.7938e-05" iyz="0" izz="1.8907e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.007 0 -0.04" rpy="0 0 0"/>
      <geometry><box size="0.035 0.036 0.05"/></geometry>
    </collision>
  </link>
  <link name="r_shank">
    <inertial>
      <origin xyz="-0.007 0 -0.038" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="2.5307e-05" ixy="0" ixz="0" iyy="2.4833e-05" iyz="0" izz="1.6807e-05"/>
    </inertial>
    <collision>
      <origin xyz="-0.007 0 -0.038" rpy="0 0 0"/>
      <geometry><box size="0.035 0.036 0.05"/></geometry>
    </collision>
  </link>
  <link name="r_ankle">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="8.8958e-06" ixy="0" ixz="0" iyy="8.8958e-06" iyz="0" izz="1.0500e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.025"/></geometry>
    </collision>
  </link>
  <link name="r_foot">
    <inertial>
      <origin xyz="0.005 -0.004 -0.0277" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="2.2178e-05" ixy="0" ixz="0" iyy="5.9978e-05" iyz="0" izz="8.1212e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.005 -0.004 -0.0277" rpy="0 0 0"/>
      <geometry><box size="0.101 0.061 0.009"/></geometry>
    </collision>
  </link>
  <link name="l_shoulder">
    <inertial>
      <origin xyz="0 0.012 -0.005" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="1.5173e-05" ixy="0" ixz="0" iyy="1.8958e-05" iyz="0" izz="1.0506e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0.012 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.035 0.024 0.045"/></geometry>
    </collision>
  </link>
  <link name="l_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.034" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="3.2551e-05" ixy="0" ixz="0" iyy="3.2551e-05" iyz="0" izz="1.1947e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.034" rpy="0 0 0"/>
      <geometry><box size="0.032 0.032 0.0675"/></geometry>
    </collision>
  </link>
  <link name="l_forearm">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="2.3947e-05" ixy="0" ixz="0" iyy="2.3947e-05" iyz="0" izz="5.2267e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><box size="0.028 0.028 0.08"/></geometry>
    </collision>
  </link>
  <link name="l_hip_yaw">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="1.4292e-05" ixy="0" ixz="0" iyy="1.6479e-05" iyz="0" izz="1.6479e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.04 0.035 0.035"/></geometry>
    </collision>
  </link>
  <link name="l_hip_roll">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1.4167e-05" ixy="0" ixz="0" iyy="1.4167e-05" iyz="0" izz="1.6333e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.035 0.03"/></geometry>
    </collision>
  </link>
  <link name="l_thigh">
    <inertial>
      <origin xyz="0.007 0 -0.04" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="2.8470e-05" ixy="0" ixz="0" iyy="2.7938e-05" iyz="0" izz="1.8907e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.007 0 -0.04" rpy="0 0 0"/>
      <geometry><box size="0.035 0.036 0.05"/></geometry>
    </collision>
  </link>
  <link name="l_shank">
    <inertial>
      <origin xyz="-0.007 0 -0.038" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="2.5307e-05" ixy="0" ixz="0" iyy="2.4833e-05" iyz="0" izz="1.6807e-05"/>
    </inertial>
    <collision>
      <origin xyz="-0.007 0 -0.038" rpy="0 0 0"/>
      <geometry><box size="0.035 0.036 0.05"/></geometry>
    </collision>
  </link>
  <link name="l_ankle">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="8.8958e-06" ixy="0" ixz="0" iyy="8.8958e-06" iyz="0" izz="1.0500e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.025"/></geometry>
    </collision>
  </link>
  <link name="l_foot">
    <inertial>
      <origin xyz="0.005 0.004 -0.0277" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="2.2178e-05" ixy="0" ixz="0" iyy="5.9978e-05" iyz="0" izz="8.1212e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.005 0.004 -0.0277" rpy="0 0 0"/>
      <geometry><box size="0.101 0.061 0.009"/></geometry>
    </collision>
  </link>
  <joint name="id19_head_pan" type="revolute">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id1_r_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="r_shoulder"/>
    <origin xyz="0 -0.06 0.045" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id3_r_shoulder_roll" type="revolute">
    <parent link="r_shoulder"/>
    <child link="r_upper_arm"/>
    <origin xyz="0 -0.014 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.6" upper="0.1" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id5_r_elbow" type="revolute">
    <parent link="r_upper_arm"/>
    <child link="r_forearm"/>
    <origin xyz="0 0 -0.0675" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.77" upper="1.77" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id7_r_hip_yaw" type="revolute">
    <parent link="torso"/>
    <child link="r_hip_yaw"/>
    <origin xyz="0 -0.0385 -0.0655" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id9_r_hip_roll" type="revolute">
    <parent link="r_hip_yaw"/>
    <child link="r_hip_roll"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id11_r_hip_pitch" type="revolute">
    <parent link="r_hip_roll"/>
    <child link="r_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="0.4" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id13_r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_shank"/>
    <origin xyz="0.0145 0 -0.075" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id15_r_ankle_pitch" type="revolute">
    <parent link="r_shank"/>
    <child link="r_ankle"/>
    <origin xyz="-0.0145 0 -0.071" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.4" upper="2" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id17_r_ankle_roll" type="revolute">
    <parent link="r_ankle"/>
    <child link="r_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id2_l_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="l_shoulder"/>
    <origin xyz="0 0.06 0.045" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id4_l_shoulder_roll" type="revolute">
    <parent link="l_shoulder"/>
    <child link="l_upper_arm"/>
    <origin xyz="0 0.014 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="1.6" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id6_l_elbow" type="revolute">
    <parent link="l_upper_arm"/>
    <child link="l_forearm"/>
    <origin xyz="0 0 -0.0675" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.77" upper="1.77" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id8_l_hip_yaw" type="revolute">
    <parent link="torso"/>
    <child link="l_hip_yaw"/>
    <origin xyz="0 0.0385 -0.0655" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id10_l_hip_roll" type="revolute">
    <parent link="l_hip_yaw"/>
    <child link="l_hip_roll"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id12_l_hip_pitch" type="revolute">
    <parent link="l_hip_roll"/>
    <child link="l_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="0.4" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id14_l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_shank"/>
    <origin xyz="0.0145 0 -0.075" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id16_l_ankle_pitch" type="revolute">
    <parent link="l_shank"/>
    <child link="l_ankle"/>
    <origin xyz="-0.0145 0 -0.071" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.4" upper="2" effort="1.5" velocity="6.18"/>
  </joint>
  <joint name="id18_l_ankle_roll" type="revolute">
    <parent link="l_ankle"/>
    <child link="l_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1.5" velocity="6.18"/>
  </joint>
</robot>
