<mujoco model="wolfgang_kick">
  <compiler angle="radian"/>

  <option timestep="0.00416667" iterations="3" ls_iterations="5"/>

  <worldbody>
    <geom name="floor" size="0 0 0.05" type="plane" conaffinity="0" friction="1 0 0" rgba="0.3 0.5 0.3 1"/>
    <light name="sun" pos="0 0 3" type="directional"/>
    <body name="base_link" pos="0 0 0.45">
      <inertial pos="-0.00564376 -0.0026297 0.109553" quat="0.997756 0.00472746 0.0649966 -0.0153335" mass="3.0839" diaginertia="0.0274903 0.0234942 0.0112736"/>
      <joint name="root" type="free"/>
      <geom name="torso" size="0.065 0.075 0.115" pos="-0.002 0 0.118" type="box" contype="0" conaffinity="0" group="3"/>
      <geom name="torso_vis" size="0.065 0.075 0.115" pos="-0.002 0 0.118" type="box" contype="0" conaffinity="0" group="2" rgba="0.2 0.35 0.75 1" density="0"/>
      <body name="neck" pos="-0.0095 0 0.2345" quat="1.32679e-06 -1 0 0">
        <inertial pos="0.0186912 -7.75177e-05 -0.0220143" quat="-0.0168892 0.773726 -5.81145e-05 0.633295" mass="0.148233" diaginertia="6.35428e-05 5.76425e-05 3.79234e-05"/>
        <joint name="HeadPan" range="-2.35619 2.35619" actuatorfrcrange="-7.3 7.3" armature="0.012" damping="0.66" frictionloss="0.09" axis="0 0 -1" actuatorfrclimited="false"/>
        <geom name="neck_vis" size="0.032 0.0205 0.022" pos="0.0175 0 -0.022" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
        <body name="head" pos="0.036 0.0235 -0.024" quat="0.707105 -0.707108 0 0">
          <inertial pos="0.000411708 0.0674937 -0.0200647" quat="0.637844 0.233437 -0.515718 0.522204" mass="0.301358" diaginertia="0.000445949 0.000352444 0.000301483"/>
          <joint name="HeadTilt" range="-1.923 1.24" actuatorfrcrange="-7.3 7.3" armature="0.012" damping="0.66" frictionloss="0.09" actuatorfrclimited="false"/>
          <geom name="head" size="0.0635 0.065 0.0365" pos="0.001 0.04 -0.017" type="box" contype="0" conaffinity="0" group="3"/>
          <geom name="head_vis" size="0.0635 0.065 0.0365" pos="0.001 0.04 -0.017" type="box" contype="0" conaffinity="0" group="2" rgba="0.9 0.9 0.9 1" density="0"/>
          <site name="head" group="2"/>
          <frame pos="0.0437 0.0795 -0.0235" quat="0.707105 -0.707108 0 0">
            <site name="camera" group="2" rgba="1 0.2 0.2 1"/>
          </frame>
        </body>
      </body>
      <body name="l_shoulder" pos="-0.0015 0.0765 0.2035" quat="1.76038e-12 -1.32679e-06 -1 1.32679e-06">
        <inertial pos="-0.0135397 0.0284022 1.54699e-06" quat="0.180422 0.683703 -0.180501 0.68368" mass="0.041445" diaginertia="3.49573e-05 3.19948e-05 1.42174e-05"/>
        <joint name="LShoulderPitch" range="-3.14159 3.14159" actuatorfrcrange="-7.3 7.3" armature="0.012" damping="0.66" frictionloss="0.09" axis="0 1 0" actuatorfrclimited="false"/>
        <geom name="l_shoulder" size="0.032 0.0335 0.025" pos="0 0.0335 0" type="box" contype="0" conaffinity="0" group="3"/>
        <geom name="l_shoulder_vis" size="0.032 0.0335 0.025" pos="0 0.0335 0" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
        <body name="l_upper_arm" pos="-0.01695 0.042 0" quat="0.499998 -0.5 -0.500002 0.5">
          <inertial pos="9.77435e-05 -0.0325821 -0.0239229" quat="0.493157 0.506993 -0.500259 0.499495" mass="0.228498" diaginertia="0.000371168 0.000241466 0.00017944"/>
          <joint name="LShoulderRoll" range="-3.1416 0.33" actuatorfrcrange="-7.3 7.3" armature="0.012" damping="0.66" frictionloss="0.09" axis="0 0 -1" actuatorfrclimited="false"/>
          <geom name="l_upper_arm" size="0.0265 0.0885 0.0205" pos="0 -0.0755 -0.0235" type="box" contype="0" conaffinity="0" group="3"/>
          <geom name="l_upper_arm_vis" size="0.0265 0.0885 0.0205" pos="0 -0.0755 -0.0235" type="box" contype="0" conaffinity="0" group="2" rgba="0.6 0.6 0.62 1" density="0"/>
          <body name="l_lower_arm" pos="-0.024 -0.144 -0.0235" quat="0.499998 -0.5 -0.500002 0.5">
            <inertial pos="-0.000436306 -0.0605126 -0.0235553" quat="0.502963 0.497233 -0.502767 0.497003" mass="0.207774" diaginertia="0.00110076 0.00108813 8.89004e-05"/>
            <joint name="LElbow" range="-1.5708 0.78" actuatorfrcrange="-7.3 7.3" armature="0.012" damping="0.66" frictionloss="0.09" actuatorfrclimited="false"/>
            <geom name="l_lower_arm" size="0.022 0.11935 0.0205" pos="0 -0.1063 -0.0235" type="box" contype="0" conaffinity="0" group="3"/>
            <geom name="l_lower_arm_vis" size="0.022 0.11935 0.0205" pos="0 -0.1063 -0.0235" type="box" contype="0" conaffinity="0" group="2" rgba="0.9 0.9 0.9 1" density="0"/>
            <frame pos="0 -0.225182 -0.0235" quat="0.499998 -0.5 0.500002 -0.5">
              <site name="l_wrist" group="2" rgba="1 0.2 0.2 1"/>
            </frame>
          </body>
        </body>
      </body>
      <body name="r_shoulder" pos="-0.0015 -0.0765 0.2035" quat="1.32679e-06 0 0 -1">
        <inertial pos="-0.0135397 0.0284022 -1.54699e-06" quat="0.180501 0.68368 -0.180422 0.683703" mass="0.041445" diaginertia="3.49573e-05 3.19948e-05 1.42174e-05"/>
        <joint name="RShoulderPitch" range="-3.14159 3.14159" actuatorfrcrange="-7.3 7.3" armature="0.012" damping="0.66" frictionloss="0.09" axis="0 1 0" actuatorfrclimited="false"/>
        <geom name="r_shoulder" size="0.032 0.0335 0.025" pos="0 0.0335 0" type="box" contype="0" conaffinity="0" group="3"/>
        <geom name="r_shoulder_vis" size="0.032 0.0335 0.025" pos="0 0.0335 0" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
        <body name="r_upper_arm" pos="-0.01695 0.042 0" quat="0.499998 0.5 -0.500002 -0.5">
          <inertial pos="9.77435e-05 -0.0325821 -0.0239229" quat="0.493157 0.506993 -0.500259 0.499495" mass="0.228498" diaginertia="0.000371168 0.000241466 0.00017944"/>
          <joint name="RShoulderRoll" range="-0.33 3.1416" actuatorfrcrange="-7.3 7.3" armature="0.012" damping="0.66" frictionloss="0.09" axis="0 0 -1" actuatorfrclimited="false"/>
          <geom name="r_upper_arm" size="0.0265 0.0885 0.0205" pos="0 -0.0755 -0.0235" type="box" contype="0" conaffinity="0" group="3"/>
          <geom name="r_upper_arm_vis" size="0.0265 0.0885 0.0205" pos="0 -0.0755 -0.0235" type="box" contype="0" conaffinity="0" group="2" rgba="0.6 0.6 0.62 1" density="0"/>
          <body name="r_lower_arm" pos="0.024 -0.144 -0.0235" quat="0.499998 -0.5 0.500002 -0.5">
            <inertial pos="0.000436307 -0.0605126 -0.0235553" quat="0.500185 0.49962 -0.500396 0.499799" mass="0.207774" diaginertia="0.00110076 0.001088 8.9031e-05"/>
            <joint name="RElbow" range="-0.78 1.5708" actuatorfrcrange="-7.3 7.3" armature="0.012" damping="0.66" frictionloss="0.09" actuatorfrclimited="false"/>
            <geom name="r_lower_arm" size="0.022 0.11935 0.0205" pos="0 -0.1063 -0.0235" type="box" contype="0" conaffinity="0" group="3"/>
            <geom name="r_lower_arm_vis" size="0.022 0.11935 0.0205" pos="0 -0.1063 -0.0235" type="box" contype="0" conaffinity="0" group="2" rgba="0.9 0.9 0.9 1" density="0"/>
            <frame pos="0 -0.226182 -0.0235" quat="0.499998 0.5 -0.500002 -0.5">
              <site name="r_wrist" group="2" rgba="1 0.2 0.2 1"/>
            </frame>
          </body>
        </body>
      </body>
      <body name="l_hip_1" pos="0 0.055 0" quat="0.707105 -0.707108 0 0">
        <inertial pos="1.20984e-11 0.010315 -1.06799e-07" quat="-6.86297e-06 0.707107 -6.86297e-06 0.707107" mass="0.0689735" diaginertia="0.000110523 0.00010714 2.18955e-05"/>
        <joint name="LHipYaw" range="-1.5708 1.5708" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 1 0" actuatorfrclimited="false"/>
        <geom name="l_hip_1_vis" size="0.05 0.0275 0.025" pos="0 0.025 0.002" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
        <body name="l_hip_2" pos="-0.046 0.0414 0" quat="9.38184e-07 0.707105 9.38187e-07 -0.707108">
          <inertial pos="-3.60783e-06 -0.0155281 -0.0486443" quat="0.995779 0.0129709 0.00328253 -0.0908053" mass="0.319807" diaginertia="0.000268692 0.000268184 0.000121228"/>
          <joint name="LHipRoll" range="-1.6 1.9" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 0 -1" actuatorfrclimited="false"/>
          <geom name="l_hip_2_vis" size="0.023 0.0325 0.043" pos="0 -0.018 -0.046" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
          <body name="l_upper_leg" pos="0.026 0 -0.0691" quat="0.707105 0 -0.707108 0">
            <inertial pos="-0.00463142 -0.132966 0.0263223" quat="0.711791 0.700947 -0.0442682 -0.00815018" mass="0.242311" diaginertia="0.000497319 0.000454544 0.000118674"/>
            <joint name="LHipPitch" range="-0.79 2.77" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 0 -1" actuatorfrclimited="false"/>
            <geom name="l_thigh" size="0.0345 0.0945 0.0395" pos="-0.004 -0.0945 0.0355" type="box" contype="0" conaffinity="0" group="3"/>
            <geom name="l_thigh_vis" size="0.0345 0.0945 0.0395" pos="-0.004 -0.0945 0.0355" type="box" contype="0" conaffinity="0" group="2" rgba="0.6 0.6 0.62 1" density="0"/>
            <body name="l_lower_leg" pos="0.00435596 -0.168793 0.049" quat="0.0922969 0.0922973 0.701059 0.701056">
              <inertial pos="0.00142428 -0.0188696 -0.0617069" quat="0.996912 -0.0755929 0.0212085 0.00123264" mass="0.0880635" diaginertia="0.000285346 0.000242808 7.1906e-05"/>
              <joint name="LKnee" range="-0.2 2.8" actuatorfrcrange="-12.9 12.9" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 1 0" actuatorfrclimited="false"/>
              <geom name="l_shin" size="0.024 0.039 0.094" pos="0 -0.0135 -0.076" type="box" contype="0" conaffinity="2" group="3" friction="1 0 0"/>
              <geom name="l_shin_vis" size="0.024 0.039 0.094" pos="0 -0.0135 -0.076" type="box" contype="0" conaffinity="0" group="2" rgba="0.9 0.9 0.9 1" density="0"/>
              <body name="l_ankle" pos="0 -0.0505 -0.17" quat="9.38184e-07 -9.38187e-07 -0.707108 0.707105">
                <inertial pos="0.0204593 -0.0155281 -0.0260139" quat="-0.0489913 0.702167 -0.0697898 0.706888" mass="0.319807" diaginertia="0.000272939 0.000268433 0.000116635"/>
                <joint name="LAnklePitch" range="-1.42 0.37" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 0 -1" actuatorfrclimited="false"/>
                <geom name="l_ankle_vis" size="0.043 0.0325 0.023" pos="0.023 -0.018 -0.026" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
                <body name="l_foot" pos="0.0691 0 -0.026" quat="0.499998 0.5 -0.5 0.500002">
                  <inertial pos="-0.0121076 0.0909614 -0.0301459" quat="0.476206 0.512458 -0.497419 0.51302" mass="0.274879" diaginertia="0.00122374 0.000943172 0.000329929"/>
                  <joint name="LAnkleRoll" range="-1.58 1.4" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 -1 0" actuatorfrclimited="false"/>
                  <geom name="l_foot_plate" size="0.053 0.077 0.00175" pos="-0.015 0.092 -0.03775" type="box" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                  <geom name="l_foot_plate_vis" size="0.053 0.077 0.00175" pos="-0.015 0.092 -0.03775" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
                  <geom name="l_foot_top_vis" size="0.053 0.02 0.0095" pos="-0.015 0.120225 -0.0192245" type="box" contype="0" conaffinity="0" group="2" rgba="0.6 0.6 0.62 1" density="0"/>
                  <frame pos="-0.0152219 0.0907683 -0.0529" quat="0.707105 0 0 0.707108">
                    <site name="l_sole" group="2" rgba="1 0.2 0.2 1"/>
                  </frame>
                  <frame pos="-0.015 0.1845 -0.03775" quat="0.707105 0 0 0.707108">
                    <site name="l_toe" group="2" rgba="1 0.2 0.2 1"/>
                  </frame>
                  <frame pos="-0.06 -0.007 -0.034" quat="0.707105 0 0 -0.707108">
                    <geom name="llb_cleat" size="0.006" pos="0 0 -0.01" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                    <geom name="llb_cleat_vis" size="0.006 0.008" pos="0 0 -0.008" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.95 0.55 0.15 1" density="0"/>
                    <frame pos="0 -0.0005 -0.014" quat="1.32679e-06 0 0 1">
                      <site name="l_cleat_l_back" group="2" rgba="1 0.2 0.2 1"/>
                    </frame>
                  </frame>
                  <frame pos="-0.06 0.177 -0.034" quat="0.707105 0 0 -0.707108">
                    <geom name="llf_cleat" size="0.006" pos="0 0 -0.01" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                    <geom name="llf_cleat_vis" size="0.006 0.008" pos="0 0 -0.008" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.95 0.55 0.15 1" density="0"/>
                    <frame pos="0 -0.0005 -0.014" quat="1.32679e-06 0 0 -1">
                      <site name="l_cleat_l_front" group="2" rgba="1 0.2 0.2 1"/>
                    </frame>
                  </frame>
                  <frame pos="0.03 0.177 -0.034" quat="0.707105 0 0 -0.707108">
                    <geom name="lrf_cleat" size="0.006" pos="0 0 -0.01" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                    <geom name="lrf_cleat_vis" size="0.006 0.008" pos="0 0 -0.008" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.95 0.55 0.15 1" density="0"/>
                    <frame pos="0 -0.0005 -0.014" quat="1.32679e-06 0 0 -1">
                      <site name="l_cleat_r_front" group="2" rgba="1 0.2 0.2 1"/>
                    </frame>
                  </frame>
                  <frame pos="0.03 -0.007 -0.034" quat="0.707105 0 0 -0.707108">
                    <geom name="lrb_cleat" size="0.006" pos="0 0 -0.01" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                    <geom name="lrb_cleat_vis" size="0.006 0.008" pos="0 0 -0.008" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.95 0.55 0.15 1" density="0"/>
                    <frame pos="0 -0.0005 -0.014" quat="1.32679e-06 0 0 -1">
                      <site name="l_cleat_r_back" group="2" rgba="1 0.2 0.2 1"/>
                    </frame>
                  </frame>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="r_hip_1" pos="0 -0.055 0" quat="0.707105 -0.707108 0 0">
        <inertial pos="1.20984e-11 0.010315 -1.06799e-07" quat="-6.86297e-06 0.707107 -6.86297e-06 0.707107" mass="0.0689735" diaginertia="0.000110523 0.00010714 2.18955e-05"/>
        <joint name="RHipYaw" range="-1.5708 1.5708" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 1 0" actuatorfrclimited="false"/>
        <geom name="r_hip_1_vis" size="0.05 0.0275 0.025" pos="0 0.025 0.002" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
        <body name="r_hip_2" pos="-0.046 0.0414 0" quat="9.38184e-07 -0.707105 9.38187e-07 0.707108">
          <inertial pos="1.38724e-05 -0.0155281 -0.0486407" quat="0.99678 0.0129755 -0.00329357 0.0790604" mass="0.319807" diaginertia="0.000268643 0.000268139 0.000121226"/>
          <joint name="RHipRoll" range="-1.9 1.6" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 0 -1" actuatorfrclimited="false"/>
          <geom name="r_hip_2_vis" size="0.023 0.0325 0.043" pos="0 -0.018 -0.046" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
          <body name="r_upper_leg" pos="-0.0265 0 -0.0691" quat="0.499998 -0.5 0.5 0.500002">
            <inertial pos="0.00493985 -0.0283223 -0.133144" quat="0.995752 -0.00919323 -0.0209573 0.0891915" mass="0.242311" diaginertia="0.000503914 0.000457532 0.000112612"/>
            <joint name="RHipPitch" range="-2.77 0.79" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 1 0" actuatorfrclimited="false"/>
            <geom name="r_thigh" size="0.0345 0.0395 0.0945" pos="0.004 -0.0375 -0.0945" type="box" contype="0" conaffinity="0" group="3"/>
            <geom name="r_thigh_vis" size="0.0345 0.0395 0.0945" pos="0.004 -0.0375 -0.0945" type="box" contype="0" conaffinity="0" group="2" rgba="0.6 0.6 0.62 1" density="0"/>
            <body name="r_lower_leg" pos="-0.00392295 -0.051 -0.169043" quat="0.991445 0 -0.130526 0">
              <inertial pos="0.00142428 0.0183569 -0.0617082" quat="0.996507 0.0805308 0.0213013 -0.00583843" mass="0.0880635" diaginertia="0.000284834 0.000243363 7.08604e-05"/>
              <joint name="RKnee" range="-2.8 0.2" actuatorfrcrange="-12.9 12.9" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 -1 0" actuatorfrclimited="false"/>
              <geom name="r_shin" size="0.024 0.039 0.094" pos="0 0.0135 -0.076" type="box" contype="0" conaffinity="2" group="3" friction="1 0 0"/>
              <geom name="r_shin_vis" size="0.024 0.039 0.094" pos="0 0.0135 -0.076" type="box" contype="0" conaffinity="0" group="2" rgba="0.9 0.9 0.9 1" density="0"/>
              <body name="r_ankle" pos="0 0.0505 -0.17" quat="0.707105 -0.707108 0 0">
                <inertial pos="-0.0204557 -0.0155281 -0.0260036" quat="-0.0712448 0.706639 -0.050439 0.702169" mass="0.319807" diaginertia="0.000272991 0.000268476 0.000116637"/>
                <joint name="RAnklePitch" range="-0.37 1.42" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 0 -1" actuatorfrclimited="false"/>
                <geom name="r_ankle_vis" size="0.043 0.0325 0.023" pos="-0.023 -0.018 -0.026" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
                <body name="r_foot" pos="-0.0691 0 -0.026" quat="0.499998 0.500002 0.5 -0.5">
                  <inertial pos="0.0120466 0.0909614 -0.0301459" quat="0.51331 0.497032 -0.512829 0.475898" mass="0.274879" diaginertia="0.0012242 0.000943261 0.000330309"/>
                  <joint name="RAnkleRoll" range="-1.4 1.58" actuatorfrcrange="-10 10" armature="0.025" damping="1.7" frictionloss="0.1" axis="0 -1 0" actuatorfrclimited="false"/>
                  <geom name="r_foot_plate" size="0.053 0.077 0.00175" pos="0.015 0.092 -0.03775" type="box" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                  <geom name="r_foot_plate_vis" size="0.053 0.077 0.00175" pos="0.015 0.092 -0.03775" type="box" contype="0" conaffinity="0" group="2" rgba="0.25 0.25 0.28 1" density="0"/>
                  <geom name="r_foot_top_vis" size="0.053 0.02 0.0095" pos="0.015 0.120225 -0.0192245" type="box" contype="0" conaffinity="0" group="2" rgba="0.6 0.6 0.62 1" density="0"/>
                  <frame pos="0.0152219 0.0907683 -0.0529" quat="0.707105 0 0 0.707108">
                    <site name="r_sole" group="2" rgba="1 0.2 0.2 1"/>
                  </frame>
                  <frame pos="0.015 0.1845 -0.03775" quat="0.707105 0 0 0.707108">
                    <site name="r_toe" group="2" rgba="1 0.2 0.2 1"/>
                  </frame>
                  <frame pos="-0.03 -0.007 -0.034" quat="0.707105 0 0 -0.707108">
                    <geom name="rlb_cleat" size="0.006" pos="0 0 -0.01" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                    <geom name="rlb_cleat_vis" size="0.006 0.008" pos="0 0 -0.008" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.95 0.55 0.15 1" density="0"/>
                    <frame pos="0 -0.0005 -0.014" quat="1.32679e-06 0 0 -1">
                      <site name="r_cleat_l_back" group="2" rgba="1 0.2 0.2 1"/>
                    </frame>
                  </frame>
                  <frame pos="-0.03 0.177 -0.034" quat="0.707105 0 0 -0.707108">
                    <geom name="rlf_cleat" size="0.006" pos="0 0 -0.01" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                    <geom name="rlf_cleat_vis" size="0.006 0.008" pos="0 0 -0.008" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.95 0.55 0.15 1" density="0"/>
                    <frame pos="0 -0.0005 -0.014" quat="1.32679e-06 0 0 -1">
                      <site name="r_cleat_l_front" group="2" rgba="1 0.2 0.2 1"/>
                    </frame>
                  </frame>
                  <frame pos="0.06 0.177 -0.034" quat="0.707105 0 0 -0.707108">
                    <geom name="rrf_cleat" size="0.006" pos="0 0 -0.01" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                    <geom name="rrf_cleat_vis" size="0.006 0.008" pos="0 0 -0.008" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.95 0.55 0.15 1" density="0"/>
                    <frame pos="0 -0.0005 -0.014" quat="1.32679e-06 0 0 -1">
                      <site name="r_cleat_r_front" group="2" rgba="1 0.2 0.2 1"/>
                    </frame>
                  </frame>
                  <frame pos="0.06 -0.007 -0.034" quat="0.707105 0 0 -0.707108">
                    <geom name="rrb_cleat" size="0.006" pos="0 0 -0.01" contype="0" conaffinity="3" group="3" friction="1 0 0"/>
                    <geom name="rrb_cleat_vis" size="0.006 0.008" pos="0 0 -0.008" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.95 0.55 0.15 1" density="0"/>
                    <frame pos="0 -0.0005 -0.014" quat="1.32679e-06 0 0 1">
                      <site name="r_cleat_r_back" group="2" rgba="1 0.2 0.2 1"/>
                    </frame>
                  </frame>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <frame pos="-0.0369749 -0.0474614 0.224">
        <site name="imu_frame" group="2" rgba="1 0.2 0.2 1"/>
      </frame>
    </body>
    <body name="ball" pos="0.25 0.1 0.07">
      <inertial pos="0 0 0" mass="0.25" diaginertia="0.000816667 0.000816667 0.000816667"/>
      <joint name="ball" type="free"/>
      <geom name="ball" size="0.07" contype="2" condim="6" priority="1" friction="0.5 0.005 0.015" rgba="0.95 0.95 0.95 1"/>
    </body>
  </worldbody>

  <actuator>
    <general name="LHipYaw" joint="LHipYaw" ctrlrange="-1.5708 1.5708" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="LHipRoll" joint="LHipRoll" ctrlrange="-1.6 1.9" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="LHipPitch" joint="LHipPitch" ctrlrange="-0.79 2.77" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="LKnee" joint="LKnee" ctrlrange="-0.2 2.8" ctrllimited="true" forcelimited="true" forcerange="-12.9 12.9" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="LAnklePitch" joint="LAnklePitch" ctrlrange="-1.42 0.37" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="LAnkleRoll" joint="LAnkleRoll" ctrlrange="-1.58 1.4" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="RHipYaw" joint="RHipYaw" ctrlrange="-1.5708 1.5708" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="RHipRoll" joint="RHipRoll" ctrlrange="-1.9 1.6" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="RHipPitch" joint="RHipPitch" ctrlrange="-2.77 0.79" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="RKnee" joint="RKnee" ctrlrange="-2.8 0.2" ctrllimited="true" forcelimited="true" forcerange="-12.9 12.9" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="RAnklePitch" joint="RAnklePitch" ctrlrange="-0.37 1.42" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="RAnkleRoll" joint="RAnkleRoll" ctrlrange="-1.4 1.58" ctrllimited="true" forcelimited="true" forcerange="-10 10" input="pos" biastype="affine" gainprm="100" biasprm="0 -100"/>
    <general name="LShoulderPitch" joint="LShoulderPitch" ctrlrange="-3.14159 3.14159" ctrllimited="true" forcelimited="true" forcerange="-7.3 7.3" input="pos" biastype="affine" gainprm="25.5" biasprm="0 -25.5"/>
    <general name="LShoulderRoll" joint="LShoulderRoll" ctrlrange="-3.1416 0.33" ctrllimited="true" forcelimited="true" forcerange="-7.3 7.3" input="pos" biastype="affine" gainprm="25.5" biasprm="0 -25.5"/>
    <general name="LElbow" joint="LElbow" ctrlrange="-1.5708 0.78" ctrllimited="true" forcelimited="true" forcerange="-7.3 7.3" input="pos" biastype="affine" gainprm="25.5" biasprm="0 -25.5"/>
    <general name="RShoulderPitch" joint="RShoulderPitch" ctrlrange="-3.14159 3.14159" ctrllimited="true" forcelimited="true" forcerange="-7.3 7.3" input="pos" biastype="affine" gainprm="25.5" biasprm="0 -25.5"/>
    <general name="RShoulderRoll" joint="RShoulderRoll" ctrlrange="-0.33 3.1416" ctrllimited="true" forcelimited="true" forcerange="-7.3 7.3" input="pos" biastype="affine" gainprm="25.5" biasprm="0 -25.5"/>
    <general name="RElbow" joint="RElbow" ctrlrange="-0.78 1.5708" ctrllimited="true" forcelimited="true" forcerange="-7.3 7.3" input="pos" biastype="affine" gainprm="25.5" biasprm="0 -25.5"/>
    <general name="HeadPan" joint="HeadPan" ctrlrange="-2.35619 2.35619" ctrllimited="true" forcelimited="true" forcerange="-7.3 7.3" input="pos" biastype="affine" gainprm="25.5" biasprm="0 -25.5"/>
    <general name="HeadTilt" joint="HeadTilt" ctrlrange="-1.923 1.24" ctrllimited="true" forcelimited="true" forcerange="-7.3 7.3" input="pos" biastype="affine" gainprm="25.5" biasprm="0 -25.5"/>
  </actuator>

  <sensor>
    <gyro site="imu_frame" name="imu_gyro"/>
    <framequat objtype="site" objname="imu_frame" name="imu_quat"/>
    <contact geom1="llb_cleat" geom2="floor" data="force" name="llb_force"/>
    <contact geom1="llf_cleat" geom2="floor" data="force" name="llf_force"/>
    <contact geom1="lrf_cleat" geom2="floor" data="force" name="lrf_force"/>
    <contact geom1="lrb_cleat" geom2="floor" data="force" name="lrb_force"/>
    <contact geom1="rlb_cleat" geom2="floor" data="force" name="rlb_force"/>
    <contact geom1="rlf_cleat" geom2="floor" data="force" name="rlf_force"/>
    <contact geom1="rrf_cleat" geom2="floor" data="force" name="rrf_force"/>
    <contact geom1="rrb_cleat" geom2="floor" data="force" name="rrb_force"/>
  </sensor>
</mujoco>
