<!--
  anybipe H1-class humanoid: the 10 leg joints of a Unitree-H1-class robot (hip yaw, hip roll,
  hip pitch, knee, ankle per leg); torso, head and arms are rigid (no arm joints).
  Written for anybipe. Public figures used (shared/notes/anchors.md and the public H1 spec sheet):
  about 47-52 kg in all, hips about 200 N m, knee about 360 N m (peak), ankle about 40 N m; joint speed
  limits (hips 23, knee 14, ankle 9 rad/s) and joint ranges are approximate public H1 figures.
  Our own estimates: link lengths (thigh 0.40 m, shin 0.40 m, ankle 0.07 m above the sole), the split
  of the mass over the links, inertias (links as uniform boxes / cylinders), armature (0.1 kg m^2 for
  the hip and knee motors, 0.01 for the ankle), damping 0.1 N m s/rad, friction loss 0.1 N m (small).
  Total mass 51.7 kg.

  Sign conventions (as in unitree_rl_gym): hip pitch, knee and ankle about +y; negative hip pitch swings
  the thigh forwards, positive knee bends the knee, negative ankle lifts the toes. Hip roll about +x
  (positive moves the left foot outwards), hip yaw about +z.

  Default pose (keyframe "stand", unitree_rl_gym): hip yaw 0, hip roll 0, hip pitch -0.1, knee 0.3,
  ankle -0.2; the soles are then flat. Pelvis height = 0.14 (pelvis -> hip pitch joint)
  + 0.40 cos(0.1) + 0.40 cos(0.2) + 0.07 = 1.0000 m.

  Collision bits. The environment's terrain uses MuJoCo's default contype=1 conaffinity=1. Two geoms
  collide when (contype1 & conaffinity2) || (contype2 & conaffinity1). Classes:
      body  : contype 8, conaffinity 1   -> pelvis, torso, head, arms: touch the terrain only
      left  : contype 2, conaffinity 5   -> left leg: touches the terrain and the right leg
      right : contype 4, conaffinity 3   -> right leg: touches the terrain and the left leg
  Every robot geom always touches the ground, the legs can touch each other (a self-collision the
  safety check can see), and no geom touches its own leg or the upper body (no jitter at the joints).
-->
<mujoco model="h1">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>

  <default>
    <joint armature="0.1" damping="0.1" frictionloss="0.1"/>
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
    <default class="hip_yaw">
      <joint axis="0 0 1" range="-0.43 0.43"/>
    </default>
    <default class="hip_pitch">
      <joint axis="0 1 0" range="-1.57 1.57"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-0.26 2.05"/>
    </default>
    <default class="ankle">
      <joint axis="0 1 0" range="-0.87 0.52" armature="0.01"/>
    </default>
  </default>

  <worldbody>
    <body name="pelvis" pos="0 0 1.0">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="5.4" diaginertia="0.0392 0.0203 0.0419"/>
      <geom class="body" type="box" size="0.07 0.12 0.06"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <!-- Torso, head and both arms in one rigid body welded to the pelvis (no joint). 24.5 kg:
           about 17.8 kg of torso and head and 3.35 kg per arm; inertia of a 0.24 x 0.42 x 0.56 m box. -->
      <body name="torso_link" pos="0 0 0.05">
        <inertial pos="0 0 0.25" mass="24.5" diaginertia="1.0 0.758 0.478"/>
        <geom class="body" type="box" size="0.09 0.15 0.2" pos="0 0 0.25"/>
        <geom class="body" type="sphere" size="0.09" pos="0 0 0.58"/>
        <geom class="body" type="capsule" size="0.045" fromto="0 0.24 0.42 0 0.24 0.15"/>
        <geom class="body" type="capsule" size="0.04" fromto="0 0.24 0.15 0 0.24 -0.1"/>
        <geom class="body" type="capsule" size="0.045" fromto="0 -0.24 0.42 0 -0.24 0.15"/>
        <geom class="body" type="capsule" size="0.04" fromto="0 -0.24 0.15 0 -0.24 -0.1"/>
      </body>

      <!-- left leg -->
      <body name="left_hip_yaw_link" pos="0 0.085 -0.12">
        <joint name="left_hip_yaw_joint" class="hip_yaw"/>
        <inertial pos="0 0 -0.01" mass="2.2" diaginertia="0.00402 0.00402 0.00275"/>
        <geom class="left" type="cylinder" size="0.05 0.04" pos="0 0 -0.01"/>
        <body name="left_hip_roll_link" pos="0 0 -0.02">
          <joint name="left_hip_roll_joint" axis="1 0 0" range="-0.43 0.43"/>
          <inertial pos="0 0.02 0" mass="2.2" diaginertia="0.00275 0.00321 0.00321"/>
          <geom class="left" type="cylinder" size="0.05 0.05" pos="0 0.02 0" euler="0 1.5708 0"/>
          <body name="left_hip_pitch_link" pos="0 0.035 0">
            <joint name="left_hip_pitch_joint" class="hip_pitch"/>
            <inertial pos="0 0 -0.15" mass="4.2" diaginertia="0.0598 0.0598 0.00756"/>
            <geom class="left" type="capsule" size="0.055" fromto="0 0 0 0 0 -0.35"/>
            <body name="left_knee_link" pos="0 0 -0.4">
              <joint name="left_knee_joint" class="knee"/>
              <inertial pos="0 0 -0.17" mass="1.7" diaginertia="0.0235 0.0235 0.00172"/>
              <geom class="left" type="capsule" size="0.04" fromto="0 0 -0.03 0 0 -0.34"/>
              <body name="left_foot" pos="0 0 -0.4">
                <joint name="left_ankle_joint" class="ankle"/>
                <inertial pos="0.03 0 -0.045" mass="0.6" diaginertia="0.000445 0.00301 0.0032"/>
                <!-- 0.22 m x 0.09 m sole, 0.07 m below the ankle axis, reaching 0.15 m in front of it -->
                <geom class="left" type="box" size="0.11 0.045 0.02" pos="0.04 0 -0.05"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- right leg (mirror of the left) -->
      <body name="right_hip_yaw_link" pos="0 -0.085 -0.12">
        <joint name="right_hip_yaw_joint" class="hip_yaw"/>
        <inertial pos="0 0 -0.01" mass="2.2" diaginertia="0.00402 0.00402 0.00275"/>
        <geom class="right" type="cylinder" size="0.05 0.04" pos="0 0 -0.01"/>
        <body name="right_hip_roll_link" pos="0 0 -0.02">
          <joint name="right_hip_roll_joint" axis="1 0 0" range="-0.43 0.43"/>
          <inertial pos="0 -0.02 0" mass="2.2" diaginertia="0.00275 0.00321 0.00321"/>
          <geom class="right" type="cylinder" size="0.05 0.05" pos="0 -0.02 0" euler="0 1.5708 0"/>
          <body name="right_hip_pitch_link" pos="0 -0.035 0">
            <joint name="right_hip_pitch_joint" class="hip_pitch"/>
            <inertial pos="0 0 -0.15" mass="4.2" diaginertia="0.0598 0.0598 0.00756"/>
            <geom class="right" type="capsule" size="0.055" fromto="0 0 0 0 0 -0.35"/>
            <body name="right_knee_link" pos="0 0 -0.4">
              <joint name="right_knee_joint" class="knee"/>
              <inertial pos="0 0 -0.17" mass="1.7" diaginertia="0.0235 0.0235 0.00172"/>
              <geom class="right" type="capsule" size="0.04" fromto="0 0 -0.03 0 0 -0.34"/>
              <body name="right_foot" pos="0 0 -0.4">
                <joint name="right_ankle_joint" class="ankle"/>
                <inertial pos="0.03 0 -0.045" mass="0.6" diaginertia="0.000445 0.00301 0.0032"/>
                <geom class="right" type="box" size="0.11 0.045 0.02" pos="0.04 0 -0.05"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Torque motors in policy order (left leg, then right leg); the framework computes the PD torque. -->
  <actuator>
    <motor name="left_hip_yaw_joint" joint="left_hip_yaw_joint" ctrlrange="-200 200"/>
    <motor name="left_hip_roll_joint" joint="left_hip_roll_joint" ctrlrange="-200 200"/>
    <motor name="left_hip_pitch_joint" joint="left_hip_pitch_joint" ctrlrange="-200 200"/>
    <motor name="left_knee_joint" joint="left_knee_joint" ctrlrange="-360 360"/>
    <motor name="left_ankle_joint" joint="left_ankle_joint" ctrlrange="-40 40"/>
    <motor name="right_hip_yaw_joint" joint="right_hip_yaw_joint" ctrlrange="-200 200"/>
    <motor name="right_hip_roll_joint" joint="right_hip_roll_joint" ctrlrange="-200 200"/>
    <motor name="right_hip_pitch_joint" joint="right_hip_pitch_joint" ctrlrange="-200 200"/>
    <motor name="right_knee_joint" joint="right_knee_joint" ctrlrange="-360 360"/>
    <motor name="right_ankle_joint" joint="right_ankle_joint" ctrlrange="-40 40"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
  </sensor>

  <keyframe>
    <!-- free joint (x y z qw qx qy qz), then per leg (left, right): hip yaw, hip roll, hip pitch, knee, ankle -->
    <key name="stand" qpos="0 0 1.0 1 0 0 0  0 0 -0.1 0.3 -0.2  0 0 -0.1 0.3 -0.2"/>
  </keyframe>
</mujoco>
