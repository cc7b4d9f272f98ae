<!--
  EVA humanoid: a free-floating torso with two mirrored 7-DOF arms and grippers
  (Ramon et al., "Trajectory optimization and control of a free-floating two arms humanoid robot").
  Robot only: no world, no gravity (space). Scenes include it through eva_gym.scene.
  Every number and every choice the paper leaves open is derived in README.md beside this file.
  Frames: torso z along its height (head up), x forward, y to the left. With all joints at zero
  each arm hangs straight down, every link frame parallel to the torso frame.
-->
<mujoco model="eva_humanoid">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 0" integrator="RK4"/>

  <!-- Robot constants used by the env, the latch and the planner; read from the compiled model,
       never restated in Python. Derivations in README.md. -->
  <custom>
    <!-- Eq. 13 kinematic box: half edge epsilon of each hand's box in the torso frame, m (x y z).
         The box centre p_bar_i is the grasp site in keyframe "nominal". -->
    <numeric name="workspace_half_extent" data="0.15 0.10 0.10"/>
    <!-- Eq. 20 safety distance sd: torso CoM height above the surface, m. -->
    <numeric name="safety_distance" data="0.45"/>
    <!-- Grasp latch: capture radius about a rail axis (m) and the largest hand speed (m/s). -->
    <numeric name="grasp_capture_distance" data="0.03"/>
    <numeric name="grasp_capture_speed" data="0.10"/>
    <!-- Gripper rating: a held load above these slips the grasp (N, N m). -->
    <numeric name="grip_force_limit" data="300"/>
    <numeric name="grip_torque_limit" data="40"/>
    <!-- ... for longer than this, s (a latch transient is not a slip). -->
    <numeric name="grip_slip_time" data="0.02"/>
    <!-- Contact that is not a grasp (a link, palm or finger on a rail or the surface): an impulse
         above this (N s) within the window (s) is a "collision" failure: NASA's crew-induced
         kick load, 125 lbf = 556 N, held for 20 ms (README.md, "Collisions"). -->
    <numeric name="collision_impulse_limit" data="11.1"/>
    <numeric name="collision_window" data="0.02"/>
  </custom>

  <default>
    <default class="eva">
      <geom contype="1" conaffinity="0" condim="3" friction="0.8 0.02 0.001" rgba="0.85 0.85 0.88 1"/>
      <site group="3" rgba="1 0.2 0.2 1"/>
      <default class="torso">
        <geom rgba="0.92 0.92 0.95 1"/>
      </default>
      <default class="link">
        <geom type="capsule" rgba="0.75 0.78 0.82 1"/>
      </default>
      <default class="gripper">
        <!-- grippers touch the surface but not the rails: a held rail is modelled by the latch -->
        <geom contype="2" conaffinity="0" rgba="0.25 0.25 0.28 1"/>
      </default>
      <default class="grasp">
        <site type="sphere" size="0.008" group="2" rgba="1 0.3 0.1 0.8"/>
      </default>
      <default class="arm_joint">
        <joint type="hinge" damping="0.5" armature="0.1" limited="true"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="torso" childclass="eva">
      <freejoint name="root"/>
      <!-- Table 2: 93 kg and the full inertia tensor about the torso CoM, in the torso frame. -->
      <inertial pos="0 0 0" mass="93" fullinertia="18.6 15.4 4.1 -0.008 -0.027 0.058"/>
      <!-- Table 2: 0.843 m tall. Geoms carry no mass: the inertial above is the body's. -->
      <geom name="torso_geom" class="torso" type="box" size="0.125 0.2 0.4215"/>
      <geom name="head_geom" class="torso" type="sphere" pos="0 0 0.5365" size="0.11"/>
      <site name="torso_site" pos="0 0 0"/>
      <!-- Head range camera (paper Sec. II) looking at the hands' workspace. -->
      <camera name="head_depth" pos="0.14 0 0.52" xyaxes="0 -1 0 0.866 0 0.5" fovy="80"/>
      <body name="left_link1" pos="0 0.25 0.33">
        <joint name="left_shoulder_pitch" class="arm_joint" axis="0 1 0" range="-2.9671 2.9671"/>
        <inertial pos="0 0 -0.14" mass="2.741" fullinertia="0.0124 0.0042 0.0136 3.6e-05 7.1e-05 -0.0002"/>
        <geom name="left_link1_geom" class="link" fromto="0 0 0 0 0 -0.28" size="0.045"/>
        <body name="left_link2" pos="0 0 -0.28">
          <joint name="left_shoulder_roll" class="arm_joint" axis="1 0 0" range="-2.0944 2.0944"/>
          <inertial pos="0 0 -0.072" mass="2.425" fullinertia="0.013 0.0138 0.0049 1.2e-05 -0.0032 -0.0001"/>
          <geom name="left_link2_geom" class="link" fromto="0 0 0 0 0 -0.144" size="0.042"/>
          <body name="left_link3" pos="0 0 -0.144">
            <joint name="left_upper_arm_yaw" class="arm_joint" axis="0 0 1" range="-2.9671 2.9671"/>
            <inertial pos="0 0 -0" mass="2.209" fullinertia="0.007 0.0069 0.0039 -0.0001 0.0007 0.0004"/>
            <geom name="left_link3_geom" class="link" type="sphere" size="0.045"/>
            <body name="left_link4" pos="0 0 -0">
              <joint name="left_elbow" class="arm_joint" axis="0 1 0" range="-2.0944 2.0944"/>
              <inertial pos="0 0 -0.137" mass="0.877" fullinertia="0.0025 0.0027 0.0012 0.0001 -0.0003 0.0004"/>
              <geom name="left_link4_geom" class="link" fromto="0 0 0 0 0 -0.274" size="0.036"/>
              <body name="left_link5" pos="0 0 -0.274">
                <joint name="left_forearm_yaw" class="arm_joint" axis="0 0 1" range="-2.9671 2.9671"/>
                <inertial pos="0 0 -0.1325" mass="1.878" fullinertia="0.0035 0.0044 0.0023 1.3e-05 1.03e-05 -9.7e-05"/>
                <geom name="left_link5_geom" class="link" fromto="0 0 0 0 0 -0.265" size="0.036"/>
                <body name="left_link6" pos="0 0 -0.265">
                  <joint name="left_wrist_pitch" class="arm_joint" axis="0 1 0" range="-2.0944 2.0944"/>
                  <inertial pos="0 0 -0" mass="0.409" fullinertia="0.0001 0.00014 0.00015 -8.9e-08 -4.4e-08 4.2e-07"/>
                  <geom name="left_link6_geom" class="link" type="sphere" size="0.032"/>
                  <body name="left_link7" pos="0 0 -0">
                    <joint name="left_wrist_yaw" class="arm_joint" axis="0 0 1" range="-3.0543 3.0543"/>
                    <inertial pos="0 0 -0" mass="0.308" fullinertia="0.0003 0.0002 0.00017 -1.6e-06 1.7e-06 -1.2e-05"/>
                    <geom name="left_link7_geom" class="link" type="sphere" size="0.03"/>
                    <geom name="left_palm" class="gripper" type="box" pos="0 0 -0.035" size="0.03 0.045 0.015"/>
                    <geom name="left_finger_a" class="gripper" type="box" pos="0 0.035 -0.08" size="0.012 0.006 0.035"/>
                    <geom name="left_finger_b" class="gripper" type="box" pos="0 -0.035 -0.08" size="0.012 0.006 0.035"/>
                    <site name="left_grasp_site" class="grasp" pos="0 0 -0.10"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="right_link1" pos="0 -0.25 0.33">
        <joint name="right_shoulder_pitch" class="arm_joint" axis="0 1 0" range="-2.9671 2.9671"/>
        <inertial pos="0 0 -0.14" mass="2.741" fullinertia="0.0124 0.0042 0.0136 -3.6e-05 7.1e-05 0.0002"/>
        <geom name="right_link1_geom" class="link" fromto="0 0 0 0 0 -0.28" size="0.045"/>
        <body name="right_link2" pos="0 0 -0.28">
          <joint name="right_shoulder_roll" class="arm_joint" axis="-1 0 0" range="-2.0944 2.0944"/>
          <inertial pos="0 0 -0.072" mass="2.425" fullinertia="0.013 0.0138 0.0049 -1.2e-05 -0.0032 0.0001"/>
          <geom name="right_link2_geom" class="link" fromto="0 0 0 0 0 -0.144" size="0.042"/>
          <body name="right_link3" pos="0 0 -0.144">
            <joint name="right_upper_arm_yaw" class="arm_joint" axis="0 0 -1" range="-2.9671 2.9671"/>
            <inertial pos="0 0 -0" mass="2.209" fullinertia="0.007 0.0069 0.0039 0.0001 0.0007 -0.0004"/>
            <geom name="right_link3_geom" class="link" type="sphere" size="0.045"/>
            <body name="right_link4" pos="0 0 -0">
              <joint name="right_elbow" class="arm_joint" axis="0 1 0" range="-2.0944 2.0944"/>
              <inertial pos="0 0 -0.137" mass="0.877" fullinertia="0.0025 0.0027 0.0012 -0.0001 -0.0003 -0.0004"/>
              <geom name="right_link4_geom" class="link" fromto="0 0 0 0 0 -0.274" size="0.036"/>
              <body name="right_link5" pos="0 0 -0.274">
                <joint name="right_forearm_yaw" class="arm_joint" axis="0 0 -1" range="-2.9671 2.9671"/>
                <inertial pos="0 0 -0.1325" mass="1.878" fullinertia="0.0035 0.0044 0.0023 -1.3e-05 1.03e-05 9.7e-05"/>
                <geom name="right_link5_geom" class="link" fromto="0 0 0 0 0 -0.265" size="0.036"/>
                <body name="right_link6" pos="0 0 -0.265">
                  <joint name="right_wrist_pitch" class="arm_joint" axis="0 1 0" range="-2.0944 2.0944"/>
                  <inertial pos="0 0 -0" mass="0.409" fullinertia="0.0001 0.00014 0.00015 8.9e-08 -4.4e-08 -4.2e-07"/>
                  <geom name="right_link6_geom" class="link" type="sphere" size="0.032"/>
                  <body name="right_link7" pos="0 0 -0">
                    <joint name="right_wrist_yaw" class="arm_joint" axis="0 0 -1" range="-3.0543 3.0543"/>
                    <inertial pos="0 0 -0" mass="0.308" fullinertia="0.0003 0.0002 0.00017 1.6e-06 1.7e-06 1.2e-05"/>
                    <geom name="right_link7_geom" class="link" type="sphere" size="0.03"/>
                    <geom name="right_palm" class="gripper" type="box" pos="0 0 -0.035" size="0.03 0.045 0.015"/>
                    <geom name="right_finger_a" class="gripper" type="box" pos="0 0.035 -0.08" size="0.012 0.006 0.035"/>
                    <geom name="right_finger_b" class="gripper" type="box" pos="0 -0.035 -0.08" size="0.012 0.006 0.035"/>
                    <site name="right_grasp_site" class="grasp" pos="0 0 -0.10"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

    </body>
  </worldbody>

  <actuator>
    <!-- Drives with a torque-speed envelope: force = ctrl - kv * qdot, clamped to forcerange (the
         torque limit, Table 3's choice: 87 / 12 N m); ctrl is the stall-torque command, up to twice
         the limit; kv = 2 * limit / no-load speed, with the Franka Panda's speed limits 2.175 rad/s
         (joints 1-4) and 2.61 rad/s (5-7) as no-load speeds: 80 and 9.1954 N m s/rad. Full torque
         up to half the no-load speed, then a linear fall to zero (README.md, "Drives"). Torque
         controllers run them through eva_gym.robot.Drives (a current loop, the same envelope). -->
    <general name="left_shoulder_pitch" joint="left_shoulder_pitch" gainprm="1" biastype="affine" biasprm="0 0 -80" ctrlrange="-174 174" forcerange="-87 87"/>
    <general name="left_shoulder_roll" joint="left_shoulder_roll" gainprm="1" biastype="affine" biasprm="0 0 -80" ctrlrange="-174 174" forcerange="-87 87"/>
    <general name="left_upper_arm_yaw" joint="left_upper_arm_yaw" gainprm="1" biastype="affine" biasprm="0 0 -80" ctrlrange="-174 174" forcerange="-87 87"/>
    <general name="left_elbow" joint="left_elbow" gainprm="1" biastype="affine" biasprm="0 0 -80" ctrlrange="-174 174" forcerange="-87 87"/>
    <general name="left_forearm_yaw" joint="left_forearm_yaw" gainprm="1" biastype="affine" biasprm="0 0 -9.1954" ctrlrange="-24 24" forcerange="-12 12"/>
    <general name="left_wrist_pitch" joint="left_wrist_pitch" gainprm="1" biastype="affine" biasprm="0 0 -9.1954" ctrlrange="-24 24" forcerange="-12 12"/>
    <general name="left_wrist_yaw" joint="left_wrist_yaw" gainprm="1" biastype="affine" biasprm="0 0 -9.1954" ctrlrange="-24 24" forcerange="-12 12"/>
    <general name="right_shoulder_pitch" joint="right_shoulder_pitch" gainprm="1" biastype="affine" biasprm="0 0 -80" ctrlrange="-174 174" forcerange="-87 87"/>
    <general name="right_shoulder_roll" joint="right_shoulder_roll" gainprm="1" biastype="affine" biasprm="0 0 -80" ctrlrange="-174 174" forcerange="-87 87"/>
    <general name="right_upper_arm_yaw" joint="right_upper_arm_yaw" gainprm="1" biastype="affine" biasprm="0 0 -80" ctrlrange="-174 174" forcerange="-87 87"/>
    <general name="right_elbow" joint="right_elbow" gainprm="1" biastype="affine" biasprm="0 0 -80" ctrlrange="-174 174" forcerange="-87 87"/>
    <general name="right_forearm_yaw" joint="right_forearm_yaw" gainprm="1" biastype="affine" biasprm="0 0 -9.1954" ctrlrange="-24 24" forcerange="-12 12"/>
    <general name="right_wrist_pitch" joint="right_wrist_pitch" gainprm="1" biastype="affine" biasprm="0 0 -9.1954" ctrlrange="-24 24" forcerange="-12 12"/>
    <general name="right_wrist_yaw" joint="right_wrist_yaw" gainprm="1" biastype="affine" biasprm="0 0 -9.1954" ctrlrange="-24 24" forcerange="-12 12"/>
  </actuator>
  <keyframe>
    <!-- Nominal configuration: both grasp sites at p_bar = (0.30, +/-0.25, -0.45) m in the torso
         frame, grippers pointing down (-z), elbows back. It defines the Eq. 13 box centres, the
         nominal torso height over a rail, and the planner's constant inertia M_I (Eq. 6). -->
    <key name="nominal" qpos="0 0 0 1 0 0 0  0.378862 0 0 -1.390188 0 1.011326 0  0.378862 0 0 -1.390188 0 1.011326 0"/>
  </keyframe>
</mujoco>
