<!--
  anybipe humanoid12: a full-size humanoid (1.68 m, 61.2 kg) with 12 actuated leg joints (hip pitch,
  hip roll, hip yaw, knee, ankle pitch, ankle roll per leg) and 9 upper-body joints (waist yaw; per arm
  shoulder pitch, shoulder roll, shoulder yaw, elbow) that have NO actuators: the framework holds them at 0
  with joint equality constraints (robot.toml: locked_joints).
  Written for anybipe. Torque limits are those of a G1 / H1-2-class full-size robot, rounded: hips 200 N m,
  knee 300 N m, ankle pitch 80 N m, ankle roll 40 N m. Our own estimates: link lengths (thigh 0.42 m,
  shin 0.42 m, ankle 0.06 m above the sole), link masses, inertias (links as uniform boxes / cylinders),
  joint ranges, armature (hips 0.05, knee 0.08, ankles 0.02, upper body 0.02 / 0.01 kg m^2),
  damping 0.1 N m s/rad and friction loss 0.1 N m (small; the locked joints get 0.5 damping).

  Sign conventions: pitch joints (hip, knee, ankle, shoulder, elbow) about +y: negative hip pitch swings
  the thigh forwards, positive knee bends the knee, negative ankle pitch lifts the toes, negative shoulder
  pitch swings the arm forwards, negative elbow bends the forearm forwards. Roll joints about +x
  (positive moves a left limb outwards), yaw joints about +z.

  Default pose (keyframe "stand"): hip pitch -0.2, knee 0.4, ankle pitch -0.2, every other joint 0; the
  soles are then flat. Pelvis height = 0.07 (pelvis -> hip pitch joint) + 0.42 cos(0.2) + 0.42 cos(0.2)
  + 0.06 = 0.9533 m.

  Collision bits. The environment's terrain uses MuJoCo's default contype=1 conaffinity=1. Two geoms
  collide when (contype1 & conaffinity2) || (contype2 & conaffinity1). Classes:
      body  : contype 8, conaffinity 1   -> pelvis, torso, head, arms: touch the terrain only
      left  : contype 2, conaffinity 5   -> left leg: touches the terrain and the right leg
      right : contype 4, conaffinity 3   -> right leg: touches the terrain and the left leg
  Every robot geom always touches the ground, the legs can touch each other (a self-collision the
  safety check can see), and no geom touches its own leg or the upper body (no jitter at the joints).
-->
<mujoco model="humanoid12">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>

  <default>
    <joint damping="0.1" frictionloss="0.1"/>
    <geom condim="3" friction="1.0 0.005 0.0001"/>
    <motor gear="1" ctrllimited="true"/>
    <default class="body">
      <geom contype="8" conaffinity="1"/>
    </default>
    <default class="left">
      <geom contype="2" conaffinity="5"/>
    </default>
    <default class="right">
      <geom contype="4" conaffinity="3"/>
    </default>
    <default class="hip_pitch">
      <joint axis="0 1 0" range="-2.2 1.0" armature="0.05"/>
    </default>
    <default class="hip_roll">
      <joint axis="1 0 0" armature="0.05"/>
    </default>
    <default class="hip_yaw">
      <joint axis="0 0 1" range="-1.0 1.0" armature="0.05"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-0.1 2.4" armature="0.08"/>
    </default>
    <default class="ankle_pitch">
      <joint axis="0 1 0" range="-0.9 0.5" armature="0.02"/>
    </default>
    <default class="ankle_roll">
      <joint axis="1 0 0" range="-0.3 0.3" armature="0.02"/>
    </default>
    <!-- upper-body joints: no motors, held by the framework's equality constraints -->
    <default class="upper">
      <joint armature="0.02" damping="0.5"/>
      <default class="waist">
        <joint axis="0 0 1" range="-2.6 2.6"/>
      </default>
      <default class="shoulder_pitch">
        <joint axis="0 1 0" range="-3.0 2.6"/>
      </default>
      <default class="shoulder_roll">
        <joint axis="1 0 0"/>
      </default>
      <default class="shoulder_yaw">
        <joint axis="0 0 1" range="-2.6 2.6" armature="0.01"/>
      </default>
      <default class="elbow">
        <joint axis="0 1 0" range="-2.1 1.0" armature="0.01"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="pelvis" pos="0 0 0.9533">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="6.5" diaginertia="0.0531 0.0282 0.0600"/>
      <geom class="body" type="box" size="0.08 0.13 0.07"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <!-- left leg -->
      <body name="left_hip_pitch_link" pos="0 0.09 -0.07">
        <joint name="left_hip_pitch_joint" class="hip_pitch"/>
        <inertial pos="0 0.02 0" mass="2.3" diaginertia="0.00366 0.00348 0.00366"/>
        <geom class="left" type="capsule" size="0.05" fromto="0 -0.02 0 0 0.05 0"/>
        <body name="left_hip_roll_link" pos="0 0.03 0">
          <joint name="left_hip_roll_joint" class="hip_roll" range="-0.4 1.2"/>
          <inertial pos="0 0 -0.05" mass="2.3" diaginertia="0.00348 0.0045 0.0045"/>
          <geom class="left" type="capsule" size="0.055" fromto="0 0 0 0 0 -0.1"/>
          <body name="left_hip_yaw_link" pos="0 0 -0.12">
            <joint name="left_hip_yaw_joint" class="hip_yaw"/>
            <inertial pos="0 0 -0.13" mass="4.3" diaginertia="0.0361 0.0361 0.00774"/>
            <geom class="left" type="capsule" size="0.06" fromto="0 0 0 0 0 -0.26"/>
            <body name="left_knee_link" pos="0 0 -0.3">
              <joint name="left_knee_joint" class="knee"/>
              <inertial pos="0 0 -0.17" mass="2.4" diaginertia="0.0365 0.0365 0.00243"/>
              <geom class="left" type="capsule" size="0.045" fromto="0 0 -0.03 0 0 -0.36"/>
              <body name="left_ankle_pitch_link" pos="0 0 -0.42">
                <joint name="left_ankle_pitch_joint" class="ankle_pitch"/>
                <inertial pos="0 0 0" mass="0.1" diaginertia="3.1e-5 2e-5 3.1e-5"/>
                <body name="left_foot">
                  <joint name="left_ankle_roll_joint" class="ankle_roll"/>
                  <inertial pos="0.03 0 -0.035" mass="0.8" diaginertia="0.00078 0.00408 0.00438"/>
                  <!-- 0.24 m x 0.09 m sole, 0.06 m below the ankle axes, reaching 0.16 m in front of them -->
                  <geom class="left" type="box" size="0.12 0.045 0.025" pos="0.04 0 -0.035"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- right leg (mirror of the left) -->
      <body name="right_hip_pitch_link" pos="0 -0.09 -0.07">
        <joint name="right_hip_pitch_joint" class="hip_pitch"/>
        <inertial pos="0 -0.02 0" mass="2.3" diaginertia="0.00366 0.00348 0.00366"/>
        <geom class="right" type="capsule" size="0.05" fromto="0 0.02 0 0 -0.05 0"/>
        <body name="right_hip_roll_link" pos="0 -0.03 0">
          <joint name="right_hip_roll_joint" class="hip_roll" range="-1.2 0.4"/>
          <inertial pos="0 0 -0.05" mass="2.3" diaginertia="0.00348 0.0045 0.0045"/>
          <geom class="right" type="capsule" size="0.055" fromto="0 0 0 0 0 -0.1"/>
          <body name="right_hip_yaw_link" pos="0 0 -0.12">
            <joint name="right_hip_yaw_joint" class="hip_yaw"/>
            <inertial pos="0 0 -0.13" mass="4.3" diaginertia="0.0361 0.0361 0.00774"/>
            <geom class="right" type="capsule" size="0.06" fromto="0 0 0 0 0 -0.26"/>
            <body name="right_knee_link" pos="0 0 -0.3">
              <joint name="right_knee_joint" class="knee"/>
              <inertial pos="0 0 -0.17" mass="2.4" diaginertia="0.0365 0.0365 0.00243"/>
              <geom class="right" type="capsule" size="0.045" fromto="0 0 -0.03 0 0 -0.36"/>
              <body name="right_ankle_pitch_link" pos="0 0 -0.42">
                <joint name="right_ankle_pitch_joint" class="ankle_pitch"/>
                <inertial pos="0 0 0" mass="0.1" diaginertia="3.1e-5 2e-5 3.1e-5"/>
                <body name="right_foot">
                  <joint name="right_ankle_roll_joint" class="ankle_roll"/>
                  <inertial pos="0.03 0 -0.035" mass="0.8" diaginertia="0.00078 0.00408 0.00438"/>
                  <!-- 0.24 m x 0.09 m sole, 0.06 m below the ankle axes, reaching 0.16 m in front of them -->
                  <geom class="right" type="box" size="0.12 0.045 0.025" pos="0.04 0 -0.035"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- upper body: torso with head (21.5 kg, inertia of a 0.22 x 0.34 x 0.62 m box), two 4.4 kg arms -->
      <body name="torso_link" pos="0 0 0.06">
        <joint name="waist_yaw_joint" class="waist"/>
        <inertial pos="0 0 0.22" mass="21.5" diaginertia="0.896 0.775 0.294"/>
        <geom class="body" type="box" size="0.1 0.16 0.18" pos="0 0 0.2"/>
        <geom class="body" type="capsule" size="0.04" fromto="0 0 0.38 0 0 0.46"/>
        <geom class="body" type="sphere" size="0.1" pos="0 0 0.57"/>

        <body name="left_shoulder_pitch_link" pos="0 0.19 0.34">
          <joint name="left_shoulder_pitch_joint" class="shoulder_pitch"/>
          <inertial pos="0 0.03 0" mass="1.1" diaginertia="0.00114 0.00111 0.00114"/>
          <geom class="body" type="capsule" size="0.045" fromto="0 0 0 0 0.05 0"/>
          <body name="left_shoulder_roll_link" pos="0 0.06 0">
            <joint name="left_shoulder_roll_joint" class="shoulder_roll" range="-0.3 2.6"/>
            <inertial pos="0 0 -0.03" mass="1.0" diaginertia="0.00101 0.00104 0.00104"/>
            <geom class="body" type="capsule" size="0.045" fromto="0 0 0 0 0 -0.06"/>
            <body name="left_shoulder_yaw_link" pos="0 0 -0.08">
              <joint name="left_shoulder_yaw_joint" class="shoulder_yaw"/>
              <inertial pos="0 0 -0.1" mass="1.2" diaginertia="0.00532 0.00532 0.00096"/>
              <geom class="body" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.18"/>
              <body name="left_elbow_link" pos="0 0 -0.2">
                <joint name="left_elbow_joint" class="elbow"/>
                <inertial pos="0 0 -0.13" mass="1.1" diaginertia="0.00752 0.00752 0.00067"/>
                <geom class="body" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.24"/>
                <geom class="body" type="sphere" size="0.04" pos="0 0 -0.27"/>
              </body>
            </body>
          </body>
        </body>

        <body name="right_shoulder_pitch_link" pos="0 -0.19 0.34">
          <joint name="right_shoulder_pitch_joint" class="shoulder_pitch"/>
          <inertial pos="0 -0.03 0" mass="1.1" diaginertia="0.00114 0.00111 0.00114"/>
          <geom class="body" type="capsule" size="0.045" fromto="0 0 0 0 -0.05 0"/>
          <body name="right_shoulder_roll_link" pos="0 -0.06 0">
            <joint name="right_shoulder_roll_joint" class="shoulder_roll" range="-2.6 0.3"/>
            <inertial pos="0 0 -0.03" mass="1.0" diaginertia="0.00101 0.00104 0.00104"/>
            <geom class="body" type="capsule" size="0.045" fromto="0 0 0 0 0 -0.06"/>
            <body name="right_shoulder_yaw_link" pos="0 0 -0.08">
              <joint name="right_shoulder_yaw_joint" class="shoulder_yaw"/>
              <inertial pos="0 0 -0.1" mass="1.2" diaginertia="0.00532 0.00532 0.00096"/>
              <geom class="body" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.18"/>
              <body name="right_elbow_link" pos="0 0 -0.2">
                <joint name="right_elbow_joint" class="elbow"/>
                <inertial pos="0 0 -0.13" mass="1.1" diaginertia="0.00752 0.00752 0.00067"/>
                <geom class="body" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.24"/>
                <geom class="body" type="sphere" size="0.04" pos="0 0 -0.27"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Torque motors for the 12 leg joints only, in policy order (left leg, then right leg). -->
  <actuator>
    <motor name="left_hip_pitch_joint" joint="left_hip_pitch_joint" ctrlrange="-200 200"/>
    <motor name="left_hip_roll_joint" joint="left_hip_roll_joint" ctrlrange="-200 200"/>
    <motor name="left_hip_yaw_joint" joint="left_hip_yaw_joint" ctrlrange="-200 200"/>
    <motor name="left_knee_joint" joint="left_knee_joint" ctrlrange="-300 300"/>
    <motor name="left_ankle_pitch_joint" joint="left_ankle_pitch_joint" ctrlrange="-80 80"/>
    <motor name="left_ankle_roll_joint" joint="left_ankle_roll_joint" ctrlrange="-40 40"/>
    <motor name="right_hip_pitch_joint" joint="right_hip_pitch_joint" ctrlrange="-200 200"/>
    <motor name="right_hip_roll_joint" joint="right_hip_roll_joint" ctrlrange="-200 200"/>
    <motor name="right_hip_yaw_joint" joint="right_hip_yaw_joint" ctrlrange="-200 200"/>
    <motor name="right_knee_joint" joint="right_knee_joint" ctrlrange="-300 300"/>
    <motor name="right_ankle_pitch_joint" joint="right_ankle_pitch_joint" ctrlrange="-80 80"/>
    <motor name="right_ankle_roll_joint" joint="right_ankle_roll_joint" ctrlrange="-40 40"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
  </sensor>

  <keyframe>
    <!-- free joint (x y z qw qx qy qz); left leg: hip pitch, hip roll, hip yaw, knee, ankle pitch,
         ankle roll; right leg, the same; then waist yaw; left arm: shoulder pitch, roll, yaw, elbow;
         right arm, the same -->
    <key name="stand" qpos="0 0 0.9533 1 0 0 0
                            -0.2 0 0 0.4 -0.2 0
                            -0.2 0 0 0.4 -0.2 0
                            0
                            0 0 0 0
                            0 0 0 0"/>
  </keyframe>
</mujoco>
