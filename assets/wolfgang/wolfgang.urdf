<?xml version="1.0"?>
<!--
  Wolfgang-OP (Hamburg Bit-Bots), DeepKick-RS robot description.

  Compact description with primitive shapes only (no meshes). Numbers are taken from the
  upstream wolfgang_description URDF (bit-bots/bitbots_main @ 5f81e126, file last changed
  in dbf49136 "Fix r ankle roll angle", 2026-03-13; MIT licence, Hamburg Bit-Bots):
   * kinematics: 2026 revision, i.e. the thesis-era 2021 model (bit-bots/wolfgang_robot
     @ 5ca734f0) with the right-ankle roll origin pitch fixed (1.54833 -> 1.5708), so both
     legs are mirror images; frame names as in 2021 (imu_frame, not imu_frame_uncalibrated);
   * joint limits: 2026 values; <limit> effort/velocity and <dynamics> damping/friction:
     the 2023+ servo parameters (MX-64 7.3 Nm 8.17 rad/s, MX-106 10 Nm 5.76 rad/s,
     XH540-W270 12.9 Nm 3.87 rad/s; damping / static friction from the Webots proto);
   * masses, COMs and inertias as upstream, except the torso: 3.0839 kg (+1 kg, as in the
     upstream MJCFs, to get closer to the real 7.5 kg robot), its inertia scaled by
     3.0839/2.0839. Total 7.1166 kg.
  CAD-export noise (|value| < 1e-12) is written as 0; everything else is the upstream string.
  Pure frames (soles, toes, IMU, camera, wrists, cleat frames) carry no <inertial>.

  Collision elements are named so that the MJCF generator can pick the ones that collide:
  <side>_foot_plate, <cleat>_cleat (llb ... rrb), <side>_shin, <side>_thigh, torso, head,
  <side>_shoulder, <side>_upper_arm, <side>_lower_arm. Visual elements are named <...>_vis;
  MuJoCo's URDF importer makes them collidable too, so a generator must switch them off.
  Boxes are bounding boxes of the upstream collision shapes, so thigh boxes can touch the
  torso box at large hip yaw/roll: exclude torso-thigh pairs.
  See docs/robot_model.md.
-->
<robot name="wolfgang">
  <!-- Tells MuJoCo's URDF importer to keep the fixed frames as bodies. Other URDF readers ignore it. -->
  <mujoco>
    <compiler discardvisual="false" fusestatic="false"/>
  </mujoco>

  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="grey"><color rgba="0.6 0.6 0.62 1"/></material>
  <material name="white"><color rgba="0.9 0.9 0.9 1"/></material>
  <material name="blue"><color rgba="0.2 0.35 0.75 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>

  <!-- ===================== trunk ===================== -->
  <!-- Massless root; coincides with torso (fixed joint), as upstream. -->
  <link name="base_link"/>
  <joint name="base_link_to_base" type="fixed">
    <parent link="base_link"/>
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- Trunk: main electronics box, battery, shoulder servos. One box, bumpers/handles left out. -->
  <link name="torso">
    <inertial>
      <origin xyz="-0.00564376 -0.0026297 0.109553" rpy="0 0 0"/>
      <mass value="3.0839"/>
      <inertia ixx="0.0272142" ixy="-0.000100657" ixz="-0.00208406" iyy="0.0234962" iyz="0.000154016" izz="0.0115477"/>
    </inertial>
    <collision name="torso">
      <origin xyz="-0.002 0 0.118" rpy="0 0 0"/>
      <geometry><box size="0.13 0.15 0.23"/></geometry>
    </collision>
    <visual name="torso_vis">
      <origin xyz="-0.002 0 0.118" rpy="0 0 0"/>
      <geometry><box size="0.13 0.15 0.23"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <!-- IMU on the torso board (upstream 2026 "imu_frame_uncalibrated" pose). -->
  <joint name="imu_frame_frame" type="fixed">
    <parent link="torso"/>
    <child link="imu_frame"/>
    <origin xyz="-0.0369749 -0.0474614 0.224" rpy="0 0 0"/>
  </joint>
  <link name="imu_frame"/>

  <!-- ===================== head ===================== -->
  <!-- Head pan, MX-64. -->
  <joint name="HeadPan" type="revolute">
    <parent link="torso"/>
    <child link="neck"/>
    <origin xyz="-0.0095 0 0.2345" rpy="-3.14159 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.35619" upper="2.35619" effort="7.3" velocity="8.17"/>
    <dynamics damping="0.65" friction="1.73"/>
  </joint>
  <link name="neck">
    <inertial>
      <origin xyz="0.0186912 -7.75177e-05 -0.0220143" rpy="0 0 0"/>
      <mass value="0.148233"/>
      <inertia ixx="3.89355e-05" ixy="-5.28709e-07" ixz="4.95698e-06" iyy="5.76318e-05" iyz="-2.28158e-08" izz="6.25414e-05"/>
    </inertial>
    <visual name="neck_vis">
      <origin xyz="0.0175 0 -0.022" rpy="0 0 0"/>
      <geometry><box size="0.064 0.041 0.044"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Head tilt, MX-64. -->
  <joint name="HeadTilt" type="revolute">
    <parent link="neck"/>
    <child link="head"/>
    <origin xyz="0.036 0.0235 -0.024" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.923" upper="1.24" effort="7.3" velocity="8.17"/>
    <dynamics damping="0.65" friction="1.73"/>
  </joint>
  <link name="head">
    <inertial>
      <origin xyz="0.000411708 0.0674937 -0.0200647" rpy="0 0 0"/>
      <mass value="0.301358"/>
      <inertia ixx="0.000344265" ixy="-2.07263e-05" ixz="1.05826e-06" iyy="0.000333713" iyz="5.11722e-05" izz="0.000421898"/>
    </inertial>
    <collision name="head">
      <origin xyz="0.001 0.04 -0.017" rpy="0 0 0"/>
      <geometry><box size="0.127 0.13 0.073"/></geometry>
    </collision>
    <visual name="head_vis">
      <origin xyz="0.001 0.04 -0.017" rpy="0 0 0"/>
      <geometry><box size="0.127 0.13 0.073"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <!-- Camera body frame (optical frames are left out). -->
  <joint name="camera_frame" type="fixed">
    <parent link="head"/>
    <child link="camera"/>
    <origin xyz="0.0437 0.0795 -0.0235" rpy="-1.5708 0 0"/>
  </joint>
  <link name="camera"/>

  <!-- ===================== left arm ===================== -->
  <!-- Left shoulder pitch, MX-64. -->
  <joint name="LShoulderPitch" type="revolute">
    <parent link="torso"/>
    <child link="l_shoulder"/>
    <origin xyz="-0.0015 0.0765 0.2035" rpy="-3.14159 0 3.14159"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="7.3" velocity="8.17"/>
    <dynamics damping="0.65" friction="1.73"/>
  </joint>
  <link name="l_shoulder">
    <inertial>
      <origin xyz="-0.0135397 0.0284022 1.54699e-06" rpy="0 0 0"/>
      <mass value="0.041445"/>
      <inertia ixx="1.85473e-05" ixy="7.63058e-06" ixz="9.41386e-10" iyy="2.76649e-05" iyz="-8.71825e-10" izz="3.49573e-05"/>
    </inertial>
    <collision name="l_shoulder">
      <origin xyz="0 0.0335 0" rpy="0 0 0"/>
      <geometry><box size="0.064 0.067 0.05"/></geometry>
    </collision>
    <visual name="l_shoulder_vis">
      <origin xyz="0 0.0335 0" rpy="0 0 0"/>
      <geometry><box size="0.064 0.067 0.05"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Left shoulder roll, MX-64. -->
  <joint name="LShoulderRoll" type="revolute">
    <parent link="l_shoulder"/>
    <child link="l_upper_arm"/>
    <origin xyz="-0.01695 0.042 0" rpy="-1.5708 0 1.5708"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.1416" upper="0.33" effort="7.3" velocity="8.17"/>
    <dynamics damping="0.65" friction="1.73"/>
  </joint>
  <link name="l_upper_arm">
    <inertial>
      <origin xyz="9.77435e-05 -0.0325821 -0.0239229" rpy="0 0 0"/>
      <mass value="0.228498"/>
      <inertia ixx="0.000241455" ixy="8.09479e-07" ixz="7.57095e-08" iyy="0.000179491" iyz="-2.7985e-06" izz="0.000371127"/>
    </inertial>
    <collision name="l_upper_arm">
      <origin xyz="0 -0.0755 -0.0235" rpy="0 0 0"/>
      <geometry><box size="0.053 0.177 0.041"/></geometry>
    </collision>
    <visual name="l_upper_arm_vis">
      <origin xyz="0 -0.0755 -0.0235" rpy="0 0 0"/>
      <geometry><box size="0.053 0.177 0.041"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <!-- Left elbow, MX-64. -->
  <joint name="LElbow" type="revolute">
    <parent link="l_upper_arm"/>
    <child link="l_lower_arm"/>
    <origin xyz="-0.024 -0.144 -0.0235" rpy="-1.5708 0 1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="0.78" effort="7.3" velocity="8.17"/>
    <dynamics damping="0.65" friction="1.73"/>
  </joint>
  <!-- Forearm box is as wide as the forearm plates (0.044), not the hand (0.08), so that it clears the shoulder at the DeepKick walkready elbow of 60 deg. -->
  <link name="l_lower_arm">
    <inertial>
      <origin xyz="-0.000436306 -0.0605126 -0.0235553" rpy="0 0 0"/>
      <mass value="0.207774"/>
      <inertia ixx="0.001088" ixy="-1.14836e-05" ixz="5.01178e-09" iyy="8.90324e-05" iyz="-3.22666e-08" izz="0.00110076"/>
    </inertial>
    <collision name="l_lower_arm">
      <origin xyz="0 -0.1063 -0.0235" rpy="0 0 0"/>
      <geometry><box size="0.044 0.2387 0.041"/></geometry>
    </collision>
    <visual name="l_lower_arm_vis">
      <origin xyz="0 -0.1063 -0.0235" rpy="0 0 0"/>
      <geometry><box size="0.044 0.2387 0.041"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <joint name="l_wrist_frame" type="fixed">
    <parent link="l_lower_arm"/>
    <child link="l_wrist"/>
    <origin xyz="0 -0.225182 -0.0235" rpy="-1.5708 0 -1.5708"/>
  </joint>
  <link name="l_wrist"/>

  <!-- ===================== right arm ===================== -->
  <!-- Right shoulder pitch, MX-64. -->
  <joint name="RShoulderPitch" type="revolute">
    <parent link="torso"/>
    <child link="r_shoulder"/>
    <origin xyz="-0.0015 -0.0765 0.2035" rpy="0 0 -3.14159"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="7.3" velocity="8.17"/>
    <dynamics damping="0.65" friction="1.73"/>
  </joint>
  <link name="r_shoulder">
    <inertial>
      <origin xyz="-0.0135397 0.0284022 -1.54699e-06" rpy="0 0 0"/>
      <mass value="0.041445"/>
      <inertia ixx="1.85473e-05" ixy="7.63058e-06" ixz="-9.41386e-10" iyy="2.76649e-05" iyz="8.71825e-10" izz="3.49573e-05"/>
    </inertial>
    <collision name="r_shoulder">
      <origin xyz="0 0.0335 0" rpy="0 0 0"/>
      <geometry><box size="0.064 0.067 0.05"/></geometry>
    </collision>
    <visual name="r_shoulder_vis">
      <origin xyz="0 0.0335 0" rpy="0 0 0"/>
      <geometry><box size="0.064 0.067 0.05"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Right shoulder roll, MX-64. -->
  <joint name="RShoulderRoll" type="revolute">
    <parent link="r_shoulder"/>
    <child link="r_upper_arm"/>
    <origin xyz="-0.01695 0.042 0" rpy="1.5708 0 -1.5708"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.33" upper="3.1416" effort="7.3" velocity="8.17"/>
    <dynamics damping="0.65" friction="1.73"/>
  </joint>
  <link name="r_upper_arm">
    <inertial>
      <origin xyz="9.77435e-05 -0.0325821 -0.0239229" rpy="0 0 0"/>
      <mass value="0.228498"/>
      <inertia ixx="0.000241455" ixy="8.09479e-07" ixz="7.57095e-08" iyy="0.000179491" iyz="-2.7985e-06" izz="0.000371127"/>
    </inertial>
    <collision name="r_upper_arm">
      <origin xyz="0 -0.0755 -0.0235" rpy="0 0 0"/>
      <geometry><box size="0.053 0.177 0.041"/></geometry>
    </collision>
    <visual name="r_upper_arm_vis">
      <origin xyz="0 -0.0755 -0.0235" rpy="0 0 0"/>
      <geometry><box size="0.053 0.177 0.041"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <!-- Right elbow, MX-64. -->
  <joint name="RElbow" type="revolute">
    <parent link="r_upper_arm"/>
    <child link="r_lower_arm"/>
    <origin xyz="0.024 -0.144 -0.0235" rpy="-1.5708 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.78" upper="1.5708" effort="7.3" velocity="8.17"/>
    <dynamics damping="0.65" friction="1.73"/>
  </joint>
  <!-- Forearm box is as wide as the forearm plates (0.044), not the hand (0.08), so that it clears the shoulder at the DeepKick walkready elbow of 60 deg. -->
  <link name="r_lower_arm">
    <inertial>
      <origin xyz="0.000436307 -0.0605126 -0.0235553" rpy="0 0 0"/>
      <mass value="0.207774"/>
      <inertia ixx="0.001088" ixy="-1.16188e-06" ixz="-5.01515e-09" iyy="8.90324e-05" iyz="-3.22666e-08" izz="0.00110076"/>
    </inertial>
    <collision name="r_lower_arm">
      <origin xyz="0 -0.1063 -0.0235" rpy="0 0 0"/>
      <geometry><box size="0.044 0.2387 0.041"/></geometry>
    </collision>
    <visual name="r_lower_arm_vis">
      <origin xyz="0 -0.1063 -0.0235" rpy="0 0 0"/>
      <geometry><box size="0.044 0.2387 0.041"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <joint name="r_wrist_frame" type="fixed">
    <parent link="r_lower_arm"/>
    <child link="r_wrist"/>
    <origin xyz="0 -0.226182 -0.0235" rpy="1.5708 0 -1.5708"/>
  </joint>
  <link name="r_wrist"/>

  <!-- ===================== left leg ===================== -->
  <!-- Left hip yaw, MX-106. -->
  <joint name="LHipYaw" type="revolute">
    <parent link="torso"/>
    <child link="l_hip_1"/>
    <origin xyz="0 0.055 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <link name="l_hip_1">
    <inertial>
      <origin xyz="1.20984e-11 0.010315 -1.06799e-07" rpy="0 0 0"/>
      <mass value="0.0689735"/>
      <inertia ixx="2.18955e-05" ixy="0" ixz="0" iyy="0.00010714" iyz="-6.56688e-11" izz="0.000110523"/>
    </inertial>
    <visual name="l_hip_1_vis">
      <origin xyz="0 0.025 0.002" rpy="0 0 0"/>
      <geometry><box size="0.1 0.055 0.05"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Left hip roll, MX-106. -->
  <joint name="LHipRoll" type="revolute">
    <parent link="l_hip_1"/>
    <child link="l_hip_2"/>
    <origin xyz="-0.046 0.0414 0" rpy="3.14159 1.5708 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.6" upper="1.9" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <link name="l_hip_2">
    <inertial>
      <origin xyz="-3.60783e-06 -0.0155281 -0.0486443" rpy="0 0 0"/>
      <mass value="0.319807"/>
      <inertia ixx="0.000268673" ixy="-7.40992e-08" ixz="-6.18751e-07" iyy="0.000268098" iyz="3.88325e-06" izz="0.000121333"/>
    </inertial>
    <visual name="l_hip_2_vis">
      <origin xyz="0 -0.018 -0.046" rpy="0 0 0"/>
      <geometry><box size="0.046 0.065 0.086"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Left hip pitch, MX-106. -->
  <joint name="LHipPitch" type="revolute">
    <parent link="l_hip_2"/>
    <child link="l_upper_leg"/>
    <origin xyz="0.026 0 -0.0691" rpy="0 -1.5708 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.79" upper="2.77" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <!-- Thigh box: from the hip-pitch axis down to just below the knee axis (keeps it off the torso). -->
  <link name="l_upper_leg">
    <inertial>
      <origin xyz="-0.00463142 -0.132966 0.0263223" rpy="0 0 0"/>
      <mass value="0.242311"/>
      <inertia ixx="0.000495112" ixy="-2.80704e-05" ixz="2.53373e-06" iyy="0.000120828" iyz="4.33405e-06" izz="0.000454597"/>
    </inertial>
    <collision name="l_thigh">
      <origin xyz="-0.004 -0.0945 0.0355" rpy="0 0 0"/>
      <geometry><box size="0.069 0.189 0.079"/></geometry>
    </collision>
    <visual name="l_thigh_vis">
      <origin xyz="-0.004 -0.0945 0.0355" rpy="0 0 0"/>
      <geometry><box size="0.069 0.189 0.079"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <!-- Left knee, XH540-W270. -->
  <joint name="LKnee" type="revolute">
    <parent link="l_upper_leg"/>
    <child link="l_lower_leg"/>
    <origin xyz="0.00435596 -0.168793 0.049" rpy="1.5708 0 2.87979"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="2.8" effort="12.9" velocity="3.87"/>
    <dynamics damping="2.92" friction="1.49"/>
  </joint>
  <!-- Shin box: from the knee servo horn down to the ankle-pitch axis (keeps it off the foot plate). -->
  <link name="l_lower_leg">
    <inertial>
      <origin xyz="0.00142428 -0.0188696 -0.0617069" rpy="0 0 0"/>
      <mass value="0.0880635"/>
      <inertia ixx="0.000284966" ixy="-1.11661e-06" ixz="-8.91127e-06" iyy="0.000238923" iyz="-2.54481e-05" izz="7.61706e-05"/>
    </inertial>
    <collision name="l_shin">
      <origin xyz="0 -0.0135 -0.076" rpy="0 0 0"/>
      <geometry><box size="0.048 0.078 0.188"/></geometry>
    </collision>
    <visual name="l_shin_vis">
      <origin xyz="0 -0.0135 -0.076" rpy="0 0 0"/>
      <geometry><box size="0.048 0.078 0.188"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <!-- Left ankle pitch, MX-106. -->
  <joint name="LAnklePitch" type="revolute">
    <parent link="l_lower_leg"/>
    <child link="l_ankle"/>
    <origin xyz="0 -0.0505 -0.17" rpy="-1.5708 0 3.14159"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.42" upper="0.37" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <link name="l_ankle">
    <inertial>
      <origin xyz="0.0204593 -0.0155281 -0.0260139" rpy="0 0 0"/>
      <mass value="0.319807"/>
      <inertia ixx="0.000116773" ixy="4.53857e-06" ixz="-6.75013e-07" iyy="0.000268424" iyz="-7.24073e-07" izz="0.00027281"/>
    </inertial>
    <visual name="l_ankle_vis">
      <origin xyz="0.023 -0.018 -0.026" rpy="0 0 0"/>
      <geometry><box size="0.086 0.065 0.046"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Left ankle roll, MX-106. -->
  <joint name="LAnkleRoll" type="revolute">
    <parent link="l_ankle"/>
    <child link="l_foot"/>
    <origin xyz="0.0691 0 -0.026" rpy="1.5708 -1.5708 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.58" upper="1.4" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <link name="l_foot">
    <inertial>
      <origin xyz="-0.0120399 0.0911089 -0.0298585" rpy="0 0 0"/>
      <mass value="0.26824"/>
      <inertia ixx="0.000884107" ixy="3.21104e-05" ixz="-5.09223e-06" iyy="0.000317378" iyz="-1.77693e-05" izz="0.00115319"/>
    </inertial>
    <!-- Foot plate: bottom at z -0.0395, 13.4 mm above the sole frame. -->
    <collision name="l_foot_plate">
      <origin xyz="-0.015 0.092 -0.03775" rpy="0 0 0"/>
      <geometry><box size="0.106 0.154 0.0035"/></geometry>
    </collision>
    <visual name="l_foot_plate_vis">
      <origin xyz="-0.015 0.092 -0.03775" rpy="0 0 0"/>
      <geometry><box size="0.106 0.154 0.0035"/></geometry>
      <material name="dark"/>
    </visual>
    <visual name="l_foot_top_vis">
      <origin xyz="-0.015 0.120225 -0.0192245" rpy="0 0 0"/>
      <geometry><box size="0.106 0.04 0.019"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <!-- Sole frame: x forward, z up; the IK / kick-engine target. -->
  <joint name="l_sole_frame" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole"/>
    <origin xyz="-0.0152219 0.0907683 -0.0529" rpy="0 0 1.5708"/>
  </joint>
  <link name="l_sole"/>
  <joint name="l_toe_frame" type="fixed">
    <parent link="l_foot"/>
    <child link="l_toe"/>
    <origin xyz="-0.015 0.1845 -0.03775" rpy="0 0 1.5708"/>
  </joint>
  <link name="l_toe"/>
  <!-- Cleat LLB (foot-pressure sensor). -->
  <joint name="LLB" type="fixed">
    <parent link="l_foot"/>
    <child link="llb"/>
    <origin xyz="-0.06 -0.007 -0.034" rpy="0 0 -1.5708"/>
  </joint>
  <link name="llb">
    <inertial>
      <origin xyz="0 0.000155519 -0.00775879" rpy="0 0 0"/>
      <mass value="0.00165976"/>
      <inertia ixx="4.3352e-08" ixy="0" ixz="0" iyy="4.44049e-08" iyz="-1.0993e-09" izz="3.04397e-08"/>
    </inertial>
    <!-- Cleat tip: lowest point 16 mm below the cleat link, 2.9 mm above the sole frame. -->
    <collision name="llb_cleat">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
    </collision>
    <visual name="llb_cleat_vis">
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.016"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="l_cleat_l_back_frame" type="fixed">
    <parent link="llb"/>
    <child link="l_cleat_l_back"/>
    <origin xyz="0 -0.0005 -0.014" rpy="0 0 3.14159"/>
  </joint>
  <link name="l_cleat_l_back"/>
  <joint name="LLF" type="fixed">
    <parent link="l_foot"/>
    <child link="llf"/>
    <origin xyz="-0.06 0.177 -0.034" rpy="0 0 -1.5708"/>
  </joint>
  <link name="llf">
    <inertial>
      <origin xyz="0 0.000155519 -0.00775879" rpy="0 0 0"/>
      <mass value="0.00165976"/>
      <inertia ixx="4.3352e-08" ixy="0" ixz="0" iyy="4.44049e-08" iyz="-1.0993e-09" izz="3.04397e-08"/>
    </inertial>
    <collision name="llf_cleat">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
    </collision>
    <visual name="llf_cleat_vis">
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.016"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="l_cleat_l_front_frame" type="fixed">
    <parent link="llf"/>
    <child link="l_cleat_l_front"/>
    <origin xyz="0 -0.0005 -0.014" rpy="0 0 -3.14159"/>
  </joint>
  <link name="l_cleat_l_front"/>
  <joint name="LRF" type="fixed">
    <parent link="l_foot"/>
    <child link="lrf"/>
    <origin xyz="0.03 0.177 -0.034" rpy="0 0 -1.5708"/>
  </joint>
  <link name="lrf">
    <inertial>
      <origin xyz="0 0.000155519 -0.00775879" rpy="0 0 0"/>
      <mass value="0.00165976"/>
      <inertia ixx="4.3352e-08" ixy="0" ixz="0" iyy="4.44049e-08" iyz="-1.0993e-09" izz="3.04397e-08"/>
    </inertial>
    <collision name="lrf_cleat">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
    </collision>
    <visual name="lrf_cleat_vis">
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.016"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="l_cleat_r_front_frame" type="fixed">
    <parent link="lrf"/>
    <child link="l_cleat_r_front"/>
    <origin xyz="0 -0.0005 -0.014" rpy="0 0 -3.14159"/>
  </joint>
  <link name="l_cleat_r_front"/>
  <joint name="LRB" type="fixed">
    <parent link="l_foot"/>
    <child link="lrb"/>
    <origin xyz="0.03 -0.007 -0.034" rpy="0 0 -1.5708"/>
  </joint>
  <link name="lrb">
    <inertial>
      <origin xyz="0 0.000155519 -0.00775879" rpy="0 0 0"/>
      <mass value="0.00165976"/>
      <inertia ixx="4.3352e-08" ixy="0" ixz="0" iyy="4.44049e-08" iyz="-1.0993e-09" izz="3.04397e-08"/>
    </inertial>
    <collision name="lrb_cleat">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
    </collision>
    <visual name="lrb_cleat_vis">
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.016"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="l_cleat_r_back_frame" type="fixed">
    <parent link="lrb"/>
    <child link="l_cleat_r_back"/>
    <origin xyz="0 -0.0005 -0.014" rpy="0 0 -3.14159"/>
  </joint>
  <link name="l_cleat_r_back"/>

  <!-- ===================== right leg ===================== -->
  <!-- Right hip yaw, MX-106. -->
  <joint name="RHipYaw" type="revolute">
    <parent link="torso"/>
    <child link="r_hip_1"/>
    <origin xyz="0 -0.055 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <link name="r_hip_1">
    <inertial>
      <origin xyz="1.20984e-11 0.010315 -1.06799e-07" rpy="0 0 0"/>
      <mass value="0.0689735"/>
      <inertia ixx="2.18955e-05" ixy="0" ixz="0" iyy="0.00010714" iyz="-6.56688e-11" izz="0.000110523"/>
    </inertial>
    <visual name="r_hip_1_vis">
      <origin xyz="0 0.025 0.002" rpy="0 0 0"/>
      <geometry><box size="0.1 0.055 0.05"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Right hip roll, MX-106. -->
  <joint name="RHipRoll" type="revolute">
    <parent link="r_hip_1"/>
    <child link="r_hip_2"/>
    <origin xyz="-0.046 0.0414 0" rpy="-3.14159 1.5708 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.9" upper="1.6" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <link name="r_hip_2">
    <inertial>
      <origin xyz="1.38724e-05 -0.0155281 -0.0486407" rpy="0 0 0"/>
      <mass value="0.319807"/>
      <inertia ixx="0.000268627" ixy="6.08561e-08" ixz="6.67248e-07" iyy="0.000268049" iyz="3.87608e-06" izz="0.000121331"/>
    </inertial>
    <visual name="r_hip_2_vis">
      <origin xyz="0 -0.018 -0.046" rpy="0 0 0"/>
      <geometry><box size="0.046 0.065 0.086"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Right hip pitch, MX-106. -->
  <joint name="RHipPitch" type="revolute">
    <parent link="r_hip_2"/>
    <child link="r_upper_leg"/>
    <origin xyz="-0.0265 0 -0.0691" rpy="-1.5708 1.5708 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.77" upper="0.79" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <!-- Thigh box: from the hip-pitch axis down to just below the knee axis (keeps it off the torso). -->
  <link name="r_upper_leg">
    <inertial>
      <origin xyz="0.00493985 -0.0283223 -0.133144" rpy="0 0 0"/>
      <mass value="0.242311"/>
      <inertia ixx="0.000501721" ixy="8.33582e-06" ixz="1.67743e-05" iyy="0.000458929" iyz="-4.68914e-06" izz="0.000113409"/>
    </inertial>
    <collision name="r_thigh">
      <origin xyz="0.004 -0.0375 -0.0945" rpy="0 0 0"/>
      <geometry><box size="0.069 0.079 0.189"/></geometry>
    </collision>
    <visual name="r_thigh_vis">
      <origin xyz="0.004 -0.0375 -0.0945" rpy="0 0 0"/>
      <geometry><box size="0.069 0.079 0.189"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <!-- Right knee, XH540-W270. -->
  <joint name="RKnee" type="revolute">
    <parent link="r_upper_leg"/>
    <child link="r_lower_leg"/>
    <origin xyz="-0.00392295 -0.051 -0.169043" rpy="0 -0.261799 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="0.2" effort="12.9" velocity="3.87"/>
    <dynamics damping="2.92" friction="1.49"/>
  </joint>
  <!-- Shin box: from the knee servo horn down to the ankle-pitch axis (keeps it off the foot plate). -->
  <link name="r_lower_leg">
    <inertial>
      <origin xyz="0.00142428 0.0183569 -0.0617082" rpy="0 0 0"/>
      <mass value="0.0880635"/>
      <inertia ixx="0.000284456" ixy="8.11186e-07" ixz="-8.85963e-06" iyy="0.000238908" iyz="2.73593e-05" izz="7.56932e-05"/>
    </inertial>
    <collision name="r_shin">
      <origin xyz="0 0.0135 -0.076" rpy="0 0 0"/>
      <geometry><box size="0.048 0.078 0.188"/></geometry>
    </collision>
    <visual name="r_shin_vis">
      <origin xyz="0 0.0135 -0.076" rpy="0 0 0"/>
      <geometry><box size="0.048 0.078 0.188"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <!-- Right ankle pitch, MX-106. -->
  <joint name="RAnklePitch" type="revolute">
    <parent link="r_lower_leg"/>
    <child link="r_ankle"/>
    <origin xyz="0 0.0505 -0.17" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.37" upper="1.42" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <link name="r_ankle">
    <inertial>
      <origin xyz="-0.0204557 -0.0155281 -0.0260036" rpy="0 0 0"/>
      <mass value="0.319807"/>
      <inertia ixx="0.000116775" ixy="-4.53798e-06" ixz="6.10986e-07" iyy="0.000268473" iyz="-7.45081e-07" izz="0.000272856"/>
    </inertial>
    <visual name="r_ankle_vis">
      <origin xyz="-0.023 -0.018 -0.026" rpy="0 0 0"/>
      <geometry><box size="0.086 0.065 0.046"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <!-- Right ankle roll, MX-106. Origin pitch 1.5708 (2026 fix; 2021 and the MJCFs have 1.54833). -->
  <joint name="RAnkleRoll" type="revolute">
    <parent link="r_ankle"/>
    <child link="r_foot"/>
    <origin xyz="-0.0691 0 -0.026" rpy="0 1.5708 -1.5708"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.4" upper="1.58" effort="10" velocity="5.76"/>
    <dynamics damping="1.23" friction="2.55"/>
  </joint>
  <link name="r_foot">
    <inertial>
      <origin xyz="0.0119697 0.0911089 -0.0298585" rpy="0 0 0"/>
      <mass value="0.26824"/>
      <inertia ixx="0.000884107" ixy="-3.29345e-05" ixz="5.01436e-06" iyy="0.00031783" iyz="-1.77693e-05" izz="0.00115364"/>
    </inertial>
    <!-- Foot plate: bottom at z -0.0395, 13.4 mm above the sole frame. -->
    <collision name="r_foot_plate">
      <origin xyz="0.015 0.092 -0.03775" rpy="0 0 0"/>
      <geometry><box size="0.106 0.154 0.0035"/></geometry>
    </collision>
    <visual name="r_foot_plate_vis">
      <origin xyz="0.015 0.092 -0.03775" rpy="0 0 0"/>
      <geometry><box size="0.106 0.154 0.0035"/></geometry>
      <material name="dark"/>
    </visual>
    <visual name="r_foot_top_vis">
      <origin xyz="0.015 0.120225 -0.0192245" rpy="0 0 0"/>
      <geometry><box size="0.106 0.04 0.019"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <!-- Sole frame: x forward, z up; the IK / kick-engine target. -->
  <joint name="r_sole_frame" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole"/>
    <origin xyz="0.0152219 0.0907683 -0.0529" rpy="0 0 1.5708"/>
  </joint>
  <link name="r_sole"/>
  <joint name="r_toe_frame" type="fixed">
    <parent link="r_foot"/>
    <child link="r_toe"/>
    <origin xyz="0.015 0.1845 -0.03775" rpy="0 0 1.5708"/>
  </joint>
  <link name="r_toe"/>
  <!-- Cleat RLB (foot-pressure sensor). -->
  <joint name="RLB" type="fixed">
    <parent link="r_foot"/>
    <child link="rlb"/>
    <origin xyz="-0.03 -0.007 -0.034" rpy="0 0 -1.5708"/>
  </joint>
  <link name="rlb">
    <inertial>
      <origin xyz="0 0.000155519 -0.00775879" rpy="0 0 0"/>
      <mass value="0.00165976"/>
      <inertia ixx="4.3352e-08" ixy="0" ixz="0" iyy="4.44049e-08" iyz="-1.0993e-09" izz="3.04397e-08"/>
    </inertial>
    <!-- Cleat tip: lowest point 16 mm below the cleat link, 2.9 mm above the sole frame. -->
    <collision name="rlb_cleat">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
    </collision>
    <visual name="rlb_cleat_vis">
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.016"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="r_cleat_l_back_frame" type="fixed">
    <parent link="rlb"/>
    <child link="r_cleat_l_back"/>
    <origin xyz="0 -0.0005 -0.014" rpy="0 0 -3.14159"/>
  </joint>
  <link name="r_cleat_l_back"/>
  <joint name="RLF" type="fixed">
    <parent link="r_foot"/>
    <child link="rlf"/>
    <origin xyz="-0.03 0.177 -0.034" rpy="0 0 -1.5708"/>
  </joint>
  <link name="rlf">
    <inertial>
      <origin xyz="0 0.000155519 -0.00775879" rpy="0 0 0"/>
      <mass value="0.00165976"/>
      <inertia ixx="4.3352e-08" ixy="0" ixz="0" iyy="4.44049e-08" iyz="-1.0993e-09" izz="3.04397e-08"/>
    </inertial>
    <collision name="rlf_cleat">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
    </collision>
    <visual name="rlf_cleat_vis">
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.016"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="r_cleat_l_front_frame" type="fixed">
    <parent link="rlf"/>
    <child link="r_cleat_l_front"/>
    <origin xyz="0 -0.0005 -0.014" rpy="0 0 -3.14159"/>
  </joint>
  <link name="r_cleat_l_front"/>
  <joint name="RRF" type="fixed">
    <parent link="r_foot"/>
    <child link="rrf"/>
    <origin xyz="0.06 0.177 -0.034" rpy="0 0 -1.5708"/>
  </joint>
  <link name="rrf">
    <inertial>
      <origin xyz="0 0.000155519 -0.00775879" rpy="0 0 0"/>
      <mass value="0.00165976"/>
      <inertia ixx="4.3352e-08" ixy="0" ixz="0" iyy="4.44049e-08" iyz="-1.0993e-09" izz="3.04397e-08"/>
    </inertial>
    <collision name="rrf_cleat">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
    </collision>
    <visual name="rrf_cleat_vis">
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.016"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="r_cleat_r_front_frame" type="fixed">
    <parent link="rrf"/>
    <child link="r_cleat_r_front"/>
    <origin xyz="0 -0.0005 -0.014" rpy="0 0 -3.14159"/>
  </joint>
  <link name="r_cleat_r_front"/>
  <joint name="RRB" type="fixed">
    <parent link="r_foot"/>
    <child link="rrb"/>
    <origin xyz="0.06 -0.007 -0.034" rpy="0 0 -1.5708"/>
  </joint>
  <link name="rrb">
    <inertial>
      <origin xyz="0 0.000155519 -0.00775879" rpy="0 0 0"/>
      <mass value="0.00165976"/>
      <inertia ixx="4.3352e-08" ixy="0" ixz="0" iyy="4.44049e-08" iyz="-1.0993e-09" izz="3.04397e-08"/>
    </inertial>
    <collision name="rrb_cleat">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
    </collision>
    <visual name="rrb_cleat_vis">
      <origin xyz="0 0 -0.008" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.016"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="r_cleat_r_back_frame" type="fixed">
    <parent link="rrb"/>
    <child link="r_cleat_r_back"/>
    <origin xyz="0 -0.0005 -0.014" rpy="0 0 3.14159"/>
  </joint>
  <link name="r_cleat_r_back"/>
</robot>
