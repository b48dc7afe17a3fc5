<!--
  anybipe point-foot biped: 6 actuated joints (abad / hip / knee per leg) in the style of the LimX P1.
  Written for anybipe from public figures (see shared/notes/anchors.md): base about 8.6 kg, 80 N m and
  20 rad/s joint limits, nominal base height 0.62 m. Everything else (link lengths, link masses,
  inertias, armature, damping, friction loss) is our own estimate:
    - links modelled as uniform boxes / cylinders, inertia computed from those shapes;
    - armature 0.02 kg m^2: a rotor of about 2.5e-4 kg m^2 behind a ~9:1 reduction (assumed);
    - damping 0.05 N m s/rad and friction loss 0.1 N m: small joint losses (assumed).
  Total mass 17.8 kg (the P1 is 18-20 kg).

  Sign conventions: abad about +x (positive moves the left foot outwards, the right foot inwards),
  hip and knee about +y (negative hip swings the thigh forwards, positive knee bends the knee).

  Default pose (keyframe "stand"): abad 0, hip -0.25, knee 0.5. Thigh and shin are both 0.26 m, so the
  foot sits right under the hip joint; base height = 0.084 (base -> hip joint) + 0.52 cos(0.25)
  + 0.032 (foot radius) = 0.6198 m, rounded to 0.62 in the keyframe and robot.toml.

  Collision bits. The environment's terrain uses MuJoCo's default contype=1 conaffinity=1. Two geoms
  collide when (contype1 & conaffinity2) || (contype2 & conaffinity1). Classes:
      body  : contype 8, conaffinity 1   -> touches the terrain only
      left  : contype 2, conaffinity 5   -> touches the terrain and the right leg
      right : contype 4, conaffinity 3   -> touches the terrain and the left leg
  So every robot geom always touches the ground, the two legs can touch each other (a self-collision the
  safety check can see), and no geom touches the base or its own leg (no jitter at adjacent joints).
-->
<mujoco model="pointfoot">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>

  <default>
    <joint armature="0.02" damping="0.05" frictionloss="0.1"/>
    <geom condim="3" friction="1.0 0.005 0.0001"/>
    <motor gear="1" ctrllimited="true" ctrlrange="-80 80"/>
    <default class="body">
      <geom contype="8" conaffinity="1"/>
    </default>
    <default class="left">
      <geom contype="2" conaffinity="5"/>
    </default>
    <default class="right">
      <geom contype="4" conaffinity="3"/>
    </default>
    <default class="abad">
      <joint axis="1 0 0"/>
    </default>
    <default class="pitch">
      <joint axis="0 1 0"/>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.62">
      <freejoint name="root"/>
      <!-- 8.6 kg base (anchors.md), inertia of a 0.24 x 0.26 x 0.18 m box; centre of mass 2 cm behind
           the hip axes so that the whole robot's centre of mass lies over the feet at the default pose
           (the bent legs carry their mass forwards). -->
      <inertial pos="-0.02 0 0" mass="8.6" diaginertia="0.0717 0.0645 0.0897"/>
      <geom class="body" type="box" size="0.12 0.13 0.09"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <!-- left leg -->
      <body name="abad_L" pos="0 0.075 -0.05">
        <joint name="abad_L_joint" class="abad" range="-0.4 0.8"/>
        <inertial pos="0 0.015 0" mass="1.5" diaginertia="0.00188 0.00219 0.00219"/>
        <geom class="left" type="cylinder" size="0.045 0.04" pos="0 0.015 0" euler="0 1.5708 0"/>
        <body name="hip_L" pos="0 0.025 -0.034">
          <joint name="hip_L_joint" class="pitch" range="-1.2 1.4"/>
          <inertial pos="0 0 -0.11" mass="2.4" diaginertia="0.0145 0.0145 0.00192"/>
          <geom class="left" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.24"/>
          <body name="knee_L" pos="0 0 -0.26">
            <joint name="knee_L_joint" class="pitch" range="-0.2 2.0"/>
            <inertial pos="0 0 -0.11" mass="0.6" diaginertia="0.00297 0.00297 0.000188"/>
            <geom class="left" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
            <body name="foot_L" pos="0 0 -0.26">
              <inertial pos="0 0 0" mass="0.1" diaginertia="4.1e-5 4.1e-5 4.1e-5"/>
              <geom class="left" type="sphere" size="0.032"/>
            </body>
          </body>
        </body>
      </body>

      <!-- right leg (mirror of the left) -->
      <body name="abad_R" pos="0 -0.075 -0.05">
        <joint name="abad_R_joint" class="abad" range="-0.8 0.4"/>
        <inertial pos="0 -0.015 0" mass="1.5" diaginertia="0.00188 0.00219 0.00219"/>
        <geom class="right" type="cylinder" size="0.045 0.04" pos="0 -0.015 0" euler="0 1.5708 0"/>
        <body name="hip_R" pos="0 -0.025 -0.034">
          <joint name="hip_R_joint" class="pitch" range="-1.2 1.4"/>
          <inertial pos="0 0 -0.11" mass="2.4" diaginertia="0.0145 0.0145 0.00192"/>
          <geom class="right" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.24"/>
          <body name="knee_R" pos="0 0 -0.26">
            <joint name="knee_R_joint" class="pitch" range="-0.2 2.0"/>
            <inertial pos="0 0 -0.11" mass="0.6" diaginertia="0.00297 0.00297 0.000188"/>
            <geom class="right" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
            <body name="foot_R" pos="0 0 -0.26">
              <inertial pos="0 0 0" mass="0.1" diaginertia="4.1e-5 4.1e-5 4.1e-5"/>
              <geom class="right" type="sphere" size="0.032"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Torque motors in policy order; the framework computes the PD torque itself. -->
  <actuator>
    <motor name="abad_L_joint" joint="abad_L_joint"/>
    <motor name="hip_L_joint" joint="hip_L_joint"/>
    <motor name="knee_L_joint" joint="knee_L_joint"/>
    <motor name="abad_R_joint" joint="abad_R_joint"/>
    <motor name="hip_R_joint" joint="hip_R_joint"/>
    <motor name="knee_R_joint" joint="knee_R_joint"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
  </sensor>

  <keyframe>
    <!-- free joint (x y z qw qx qy qz), then abad_L hip_L knee_L abad_R hip_R knee_R -->
    <key name="stand" qpos="0 0 0.62 1 0 0 0  0 -0.25 0.5  0 -0.25 0.5"/>
  </keyframe>
</mujoco>
