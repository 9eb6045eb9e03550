<!--
  AeCoM: a quadrotor carrying a 5-segment, 4-tendon continuum arm (Peng, Wang, Lu; HKU).
  Every physical value below is listed with its unit and provenance in assets/README.md.

  Frames
    uav        body frame: x forward, y left, z up (FLU); origin at the centre of mass of the frame.
    arm_base   the start disk; +z points along the straight arm, from base to tip (DOWN in hover);
               +x points towards tendon 1. Obtained from uav by a rotation of pi about x.
    tendon i   sits at routing radius r = 16 mm at angle phi_i = -(i-1)*pi/2 about arm_base z:
               tendon 1 at +x, tendon 2 at -y, tendon 3 at -x, tendon 4 at +y (arm_base frame).

  Tendons are ropes: each spatial tendon has a spring with a dead band springlength="0 L0",
  so it pulls with k (L - L0) when stretched past its rest length L0 and exerts exactly 0
  when paid out (slack). L0 = 0.23 m is the straight-arm path length with the spool at 0, so
  spool position 0 is "just taut" (the calibration zero of the real robot).
  Friction in the disk holes: aecom_gym.model.build_spec adds a fixed tendon hole_friction_i_j
  for each hole j (over the gimbals beyond it); aecom_gym.friction sets its coefficients to the
  rate at which the rope slides through the hole, and its friction loss from the capstan law
  with the coefficient <numeric name="hole_friction">.
  A spool is modelled as a slider whose coordinate is the take-up length r_spool * theta (m):
  MuJoCo spatial tendons cannot wind on a rotating joint, and a slider gives the same length
  change. The STS3032 position loop is a position actuator on that slider: its kp is the servo
  compliance, its force range is the stall torque over the spool radius.
-->
<mujoco model="aecom">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="aecom">
      <geom contype="2" conaffinity="1" condim="4" friction="1 0.01 0.001" solref="0.005 1"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" mass="0"/>
      </default>
      <default class="collision">
        <geom group="3"/>
      </default>
      <default class="gimbal">
        <!-- 4 springs (k_s = 3500 N/m) at 12 mm give 2 k_s r_s^2 = 1.0 N m/rad per axis -->
        <joint type="hinge" stiffness="1.0" damping="0.01" armature="2e-6" range="-0.5 0.5"
               limited="true"/>
      </default>
      <default class="spool">
        <joint type="slide" axis="0 0 -1" range="-0.045 0.045" damping="2" armature="0.02"/>
        <!-- STS3032: servo stiffness 2.0 N m/rad at the shaft, over r_spool^2 = 1e-4 m^2 -->
        <position kp="20000" kv="20" ctrlrange="-0.04 0.04" forcerange="-44 44"/>
      </default>
      <default class="tendon">
        <!-- braided fishing line: k = EA / L0 ~ 2300 N / 0.23 m = 10^4 N/m -->
        <tendon width="0.0006" rgba="0.9 0.9 0.2 1" stiffness="10000" springlength="0 0.23"/>
      </default>
      <default class="rotor">
        <!-- thrust T (N) with first-order motor lag tau = 40 ms; the gear's last entry is the
             rotor yaw torque per newton of thrust, signed by spin direction -->
        <general dyntype="filterexact" dynprm="0.04" gainprm="1" biasprm="0 0 0" ctrlrange="0 12"/>
      </default>
      <default class="landing">
        <!-- the hard stops sit 0.05 rad past the servo's 0..pi swing, as on the frame: a rod held
             at its end position rests on the servo, not on the stop (and in flight the model then
             has no active limit, so no constraint rows; the rods deflect < 0.015 rad) -->
        <joint type="hinge" axis="1 0 0" range="-0.05 3.1916" damping="0.05" armature="0.001"/>
        <!-- RDS3115: 15 kg cm = 1.5 N m stall -->
        <position kp="8" kv="0.3" ctrlrange="0 3.1416" forcerange="-1.5 1.5"/>
      </default>
      <default class="finger">
        <joint type="slide" range="0 0.025" damping="0.5" armature="0.005"/>
        <geom contype="2" conaffinity="1" condim="4" friction="1.5 0.02 0.001" solref="0.004 1"
              solimp="0.95 0.99 0.001"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="carbon" rgba="0.15 0.15 0.17 1"/>
    <material name="pla" rgba="0.95 0.55 0.1 1"/>
    <material name="metal" rgba="0.7 0.7 0.75 1"/>
    <material name="prop" rgba="0.3 0.3 0.35 0.6"/>
  </asset>

  <custom>
    <!-- constants of the robot that MJCF has no element for; Python reads them from here -->
    <numeric name="spool_radius" data="0.01"/>
    <numeric name="servo_steps_per_rev" data="4096"/>
    <numeric name="servo_max_speed" data="6.0"/>
    <numeric name="slack_threshold" data="0.2"/>
    <numeric name="structural_load_limit" data="80"/>
    <!-- capstan friction coefficient of the tendons in the disk holes (braided line on printed
         disks; polymer pairs 0.04-0.3, CRC Materials Science and Engineering Handbook, 2001,
         Table 399). aecom_gym.friction applies it through the hole tendons hole_friction_i_j
         (one per hole) that aecom_gym.model.build_spec adds -->
    <numeric name="hole_friction" data="0.15"/>
  </custom>

  <worldbody>
    <body name="uav" pos="0 0 1" childclass="aecom">
      <freejoint name="root"/>
      <!-- frame + battery + DJI Manifold 2 + PixRacer + 4 T-motor F90 + 4 STS3032 tendon servos -->
      <inertial pos="0 0 0" mass="1.6" diaginertia="0.018 0.018 0.032"/>
      <camera name="track" pos="0.3 -0.85 -0.12" xyaxes="0.94 0.34 0 -0.03 0.09 1" fovy="60" mode="trackcom"/>
      <geom name="uav_body_visual" class="visual" type="box" size="0.07 0.05 0.03" material="carbon"/>
      <geom name="uav_body_collision" class="collision" type="box" size="0.07 0.05 0.03" mass="0"/>
      <geom name="arm_fr_visual" class="visual" type="capsule" fromto="0 0 0.01 0.16 -0.16 0.01" size="0.008" material="carbon"/>
      <geom name="arm_rl_visual" class="visual" type="capsule" fromto="0 0 0.01 -0.16 0.16 0.01" size="0.008" material="carbon"/>
      <geom name="arm_fl_visual" class="visual" type="capsule" fromto="0 0 0.01 0.16 0.16 0.01" size="0.008" material="carbon"/>
      <geom name="arm_rr_visual" class="visual" type="capsule" fromto="0 0 0.01 -0.16 -0.16 0.01" size="0.008" material="carbon"/>
      <geom name="prop_fr_visual" class="visual" type="cylinder" pos="0.16 -0.16 0.03" size="0.09 0.003" material="prop"/>
      <geom name="prop_rl_visual" class="visual" type="cylinder" pos="-0.16 0.16 0.03" size="0.09 0.003" material="prop"/>
      <geom name="prop_fl_visual" class="visual" type="cylinder" pos="0.16 0.16 0.03" size="0.09 0.003" material="prop"/>
      <geom name="prop_rr_visual" class="visual" type="cylinder" pos="-0.16 -0.16 0.03" size="0.09 0.003" material="prop"/>
      <geom name="prop_fr_collision" class="collision" type="cylinder" pos="0.16 -0.16 0.03" size="0.09 0.01" mass="0"/>
      <geom name="prop_rl_collision" class="collision" type="cylinder" pos="-0.16 0.16 0.03" size="0.09 0.01" mass="0"/>
      <geom name="prop_fl_collision" class="collision" type="cylinder" pos="0.16 0.16 0.03" size="0.09 0.01" mass="0"/>
      <geom name="prop_rr_collision" class="collision" type="cylinder" pos="-0.16 -0.16 0.03" size="0.09 0.01" mass="0"/>
      <!-- PX4 quad-x numbering: 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW -->
      <site name="rotor_1" pos="0.16 -0.16 0.03"/>
      <site name="rotor_2" pos="-0.16 0.16 0.03"/>
      <site name="rotor_3" pos="0.16 0.16 0.03"/>
      <site name="rotor_4" pos="-0.16 -0.16 0.03"/>
      <site name="imu_body" pos="0 0 0" size="0.01" rgba="0 1 0 1" group="4"/>

      <!-- landing rods: 0 rad = standing (pointing down, protecting the arm), pi = flight (up) -->
      <body name="landing_rod_left" pos="0 0.09 -0.02">
        <joint name="landing_left" class="landing"/>
        <geom name="landing_rod_left_visual" class="visual" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.005" material="carbon"/>
        <geom name="landing_foot_left_visual" class="visual" type="capsule" fromto="-0.12 0 -0.4 0.12 0 -0.4" size="0.008" material="carbon"/>
        <geom name="landing_rod_left_collision" class="collision" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.005" mass="0.02"/>
        <geom name="landing_foot_left_collision" class="collision" type="capsule" fromto="-0.12 0 -0.4 0.12 0 -0.4" size="0.008" mass="0.01"/>
      </body>
      <body name="landing_rod_right" pos="0 -0.09 -0.02">
        <joint name="landing_right" class="landing"/>
        <geom name="landing_rod_right_visual" class="visual" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.005" material="carbon"/>
        <geom name="landing_foot_right_visual" class="visual" type="capsule" fromto="-0.12 0 -0.4 0.12 0 -0.4" size="0.008" material="carbon"/>
        <geom name="landing_rod_right_collision" class="collision" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.005" mass="0.02"/>
        <geom name="landing_foot_right_collision" class="collision" type="capsule" fromto="-0.12 0 -0.4 0.12 0 -0.4" size="0.008" mass="0.01"/>
      </body>

      <!-- the arm hangs below the body centre; the RDS3115 mass (2 x 0.017 kg) is lumped into uav -->
      <body name="arm_base" pos="0 0 -0.05" quat="0 1 0 0">
        <site name="arm_base" size="0.004" group="4"/>
        <geom name="disk_0_visual" class="visual" type="cylinder" size="0.02 0.002" material="pla"/>
        <geom name="disk_0_collision" class="collision" type="cylinder" size="0.02 0.002" mass="0.005"/>
        <site name="hole_1_0" pos="0.016 0 0" size="0.0015" group="4"/>
        <site name="hole_2_0" pos="0 -0.016 0" size="0.0015" group="4"/>
        <site name="hole_3_0" pos="-0.016 0 0" size="0.0015" group="4"/>
        <site name="hole_4_0" pos="0 0.016 0" size="0.0015" group="4"/>
        <!-- spools: joint coordinate = tendon take-up length (m), + pulls the tendon in -->
        <body name="spool_1" pos="0.016 0 -0.03">
          <joint name="spool_1" class="spool"/>
          <geom name="spool_1_visual" class="visual" type="cylinder" size="0.006 0.003" material="metal" mass="0.001"/>
          <site name="spool_1" size="0.0015" group="4"/>
        </body>
        <body name="spool_2" pos="0 -0.016 -0.03">
          <joint name="spool_2" class="spool"/>
          <geom name="spool_2_visual" class="visual" type="cylinder" size="0.006 0.003" material="metal" mass="0.001"/>
          <site name="spool_2" size="0.0015" group="4"/>
        </body>
        <body name="spool_3" pos="-0.016 0 -0.03">
          <joint name="spool_3" class="spool"/>
          <geom name="spool_3_visual" class="visual" type="cylinder" size="0.006 0.003" material="metal" mass="0.001"/>
          <site name="spool_3" size="0.0015" group="4"/>
        </body>
        <body name="spool_4" pos="0 0.016 -0.03">
          <joint name="spool_4" class="spool"/>
          <geom name="spool_4_visual" class="visual" type="cylinder" size="0.006 0.003" material="metal" mass="0.001"/>
          <site name="spool_4" size="0.0015" group="4"/>
        </body>
        <body name="link_1" pos="0 0 0.02">
          <joint name="gimbal_1_x" class="gimbal" axis="1 0 0"/>
          <joint name="gimbal_1_y" class="gimbal" axis="0 1 0"/>
          <!-- gimbal 2 g + 2 connecting shafts 1 g each -->
          <geom name="gimbal_1_visual" class="visual" type="sphere" size="0.004" material="metal" mass="0.004"/>
          <!-- 4 supporting springs, 0.5 g each -->
          <geom name="spring_1_1_visual" class="visual" type="capsule" fromto="0.0085 0.0085 -0.018 0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
          <geom name="spring_1_2_visual" class="visual" type="capsule" fromto="-0.0085 0.0085 -0.018 -0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
          <geom name="spring_1_3_visual" class="visual" type="capsule" fromto="-0.0085 -0.0085 -0.018 -0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
          <geom name="spring_1_4_visual" class="visual" type="capsule" fromto="0.0085 -0.0085 -0.018 0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
          <!-- intermediate disk (3 g), cross-shaped -->
          <geom name="disk_1_visual_a" class="visual" type="box" pos="0 0 0.02" size="0.02 0.004 0.002" material="pla"/>
          <geom name="disk_1_visual_b" class="visual" type="box" pos="0 0 0.02" size="0.004 0.02 0.002" material="pla"/>
          <geom name="disk_1_collision" class="collision" type="cylinder" pos="0 0 0.02" size="0.02 0.002" mass="0.003"/>
          <site name="hole_1_1" pos="0.016 0 0.02" size="0.0015" group="4"/>
          <site name="hole_2_1" pos="0 -0.016 0.02" size="0.0015" group="4"/>
          <site name="hole_3_1" pos="-0.016 0 0.02" size="0.0015" group="4"/>
          <site name="hole_4_1" pos="0 0.016 0.02" size="0.0015" group="4"/>
          <body name="link_2" pos="0 0 0.04">
            <joint name="gimbal_2_x" class="gimbal" axis="1 0 0"/>
            <joint name="gimbal_2_y" class="gimbal" axis="0 1 0"/>
            <!-- gimbal 2 g + 2 connecting shafts 1 g each -->
            <geom name="gimbal_2_visual" class="visual" type="sphere" size="0.004" material="metal" mass="0.004"/>
            <!-- 4 supporting springs, 0.5 g each -->
            <geom name="spring_2_1_visual" class="visual" type="capsule" fromto="0.0085 0.0085 -0.018 0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
            <geom name="spring_2_2_visual" class="visual" type="capsule" fromto="-0.0085 0.0085 -0.018 -0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
            <geom name="spring_2_3_visual" class="visual" type="capsule" fromto="-0.0085 -0.0085 -0.018 -0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
            <geom name="spring_2_4_visual" class="visual" type="capsule" fromto="0.0085 -0.0085 -0.018 0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
            <!-- intermediate disk (3 g), cross-shaped -->
            <geom name="disk_2_visual_a" class="visual" type="box" pos="0 0 0.02" size="0.02 0.004 0.002" material="pla"/>
            <geom name="disk_2_visual_b" class="visual" type="box" pos="0 0 0.02" size="0.004 0.02 0.002" material="pla"/>
            <geom name="disk_2_collision" class="collision" type="cylinder" pos="0 0 0.02" size="0.02 0.002" mass="0.003"/>
            <site name="hole_1_2" pos="0.016 0 0.02" size="0.0015" group="4"/>
            <site name="hole_2_2" pos="0 -0.016 0.02" size="0.0015" group="4"/>
            <site name="hole_3_2" pos="-0.016 0 0.02" size="0.0015" group="4"/>
            <site name="hole_4_2" pos="0 0.016 0.02" size="0.0015" group="4"/>
            <body name="link_3" pos="0 0 0.04">
              <joint name="gimbal_3_x" class="gimbal" axis="1 0 0"/>
              <joint name="gimbal_3_y" class="gimbal" axis="0 1 0"/>
              <!-- gimbal 2 g + 2 connecting shafts 1 g each -->
              <geom name="gimbal_3_visual" class="visual" type="sphere" size="0.004" material="metal" mass="0.004"/>
              <!-- 4 supporting springs, 0.5 g each -->
              <geom name="spring_3_1_visual" class="visual" type="capsule" fromto="0.0085 0.0085 -0.018 0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
              <geom name="spring_3_2_visual" class="visual" type="capsule" fromto="-0.0085 0.0085 -0.018 -0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
              <geom name="spring_3_3_visual" class="visual" type="capsule" fromto="-0.0085 -0.0085 -0.018 -0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
              <geom name="spring_3_4_visual" class="visual" type="capsule" fromto="0.0085 -0.0085 -0.018 0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
              <!-- intermediate disk (3 g), cross-shaped -->
              <geom name="disk_3_visual_a" class="visual" type="box" pos="0 0 0.02" size="0.02 0.004 0.002" material="pla"/>
              <geom name="disk_3_visual_b" class="visual" type="box" pos="0 0 0.02" size="0.004 0.02 0.002" material="pla"/>
              <geom name="disk_3_collision" class="collision" type="cylinder" pos="0 0 0.02" size="0.02 0.002" mass="0.003"/>
              <site name="hole_1_3" pos="0.016 0 0.02" size="0.0015" group="4"/>
              <site name="hole_2_3" pos="0 -0.016 0.02" size="0.0015" group="4"/>
              <site name="hole_3_3" pos="-0.016 0 0.02" size="0.0015" group="4"/>
              <site name="hole_4_3" pos="0 0.016 0.02" size="0.0015" group="4"/>
              <body name="link_4" pos="0 0 0.04">
                <joint name="gimbal_4_x" class="gimbal" axis="1 0 0"/>
                <joint name="gimbal_4_y" class="gimbal" axis="0 1 0"/>
                <!-- gimbal 2 g + 2 connecting shafts 1 g each -->
                <geom name="gimbal_4_visual" class="visual" type="sphere" size="0.004" material="metal" mass="0.004"/>
                <!-- 4 supporting springs, 0.5 g each -->
                <geom name="spring_4_1_visual" class="visual" type="capsule" fromto="0.0085 0.0085 -0.018 0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
                <geom name="spring_4_2_visual" class="visual" type="capsule" fromto="-0.0085 0.0085 -0.018 -0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
                <geom name="spring_4_3_visual" class="visual" type="capsule" fromto="-0.0085 -0.0085 -0.018 -0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
                <geom name="spring_4_4_visual" class="visual" type="capsule" fromto="0.0085 -0.0085 -0.018 0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
                <!-- intermediate disk (3 g), cross-shaped -->
                <geom name="disk_4_visual_a" class="visual" type="box" pos="0 0 0.02" size="0.02 0.004 0.002" material="pla"/>
                <geom name="disk_4_visual_b" class="visual" type="box" pos="0 0 0.02" size="0.004 0.02 0.002" material="pla"/>
                <geom name="disk_4_collision" class="collision" type="cylinder" pos="0 0 0.02" size="0.02 0.002" mass="0.003"/>
                <site name="hole_1_4" pos="0.016 0 0.02" size="0.0015" group="4"/>
                <site name="hole_2_4" pos="0 -0.016 0.02" size="0.0015" group="4"/>
                <site name="hole_3_4" pos="-0.016 0 0.02" size="0.0015" group="4"/>
                <site name="hole_4_4" pos="0 0.016 0.02" size="0.0015" group="4"/>
                <body name="link_5" pos="0 0 0.04">
                  <joint name="gimbal_5_x" class="gimbal" axis="1 0 0"/>
                  <joint name="gimbal_5_y" class="gimbal" axis="0 1 0"/>
                  <!-- gimbal 2 g + 2 connecting shafts 1 g each -->
                  <geom name="gimbal_5_visual" class="visual" type="sphere" size="0.004" material="metal" mass="0.004"/>
                  <!-- 4 supporting springs, 0.5 g each -->
                  <geom name="spring_5_1_visual" class="visual" type="capsule" fromto="0.0085 0.0085 -0.018 0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
                  <geom name="spring_5_2_visual" class="visual" type="capsule" fromto="-0.0085 0.0085 -0.018 -0.0085 0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
                  <geom name="spring_5_3_visual" class="visual" type="capsule" fromto="-0.0085 -0.0085 -0.018 -0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
                  <geom name="spring_5_4_visual" class="visual" type="capsule" fromto="0.0085 -0.0085 -0.018 0.0085 -0.0085 0.018" size="0.0012" material="metal" mass="0.0005"/>
                  <!-- terminating disk (4 g), cross-shaped -->
                  <geom name="disk_5_visual_a" class="visual" type="box" pos="0 0 0.02" size="0.02 0.004 0.002" material="pla"/>
                  <geom name="disk_5_visual_b" class="visual" type="box" pos="0 0 0.02" size="0.004 0.02 0.002" material="pla"/>
                  <geom name="disk_5_collision" class="collision" type="cylinder" pos="0 0 0.02" size="0.02 0.002" mass="0.004"/>
                  <site name="hole_1_5" pos="0.016 0 0.02" size="0.0015" group="4"/>
                  <site name="hole_2_5" pos="0 -0.016 0.02" size="0.0015" group="4"/>
                  <site name="hole_3_5" pos="-0.016 0 0.02" size="0.0015" group="4"/>
                  <site name="hole_4_5" pos="0 0.016 0.02" size="0.0015" group="4"/>
                  <site name="tip" pos="0 0 0.02" size="0.004" rgba="1 0 0 1" group="4"/>
                  <!-- MPU9250 at the centre of the terminating disk; its x/y axes lie in the tendon planes -->
                  <site name="imu_tip" pos="0 0 0.02" size="0.004" rgba="0 1 0 1" group="4"/>
                  <body name="gripper" pos="0 0 0.02">
                    <!-- HWZ020 servo (~9 g) + printed bracket -->
                    <geom name="palm_visual" class="visual" type="box" pos="0 0 0.01" size="0.03 0.012 0.008" material="carbon"/>
                    <geom name="palm_collision" class="collision" type="box" pos="0 0 0.01" size="0.03 0.012 0.008" mass="0.012"/>
                    <site name="grasp_center" pos="0 0 0.055" size="0.004" rgba="0 0 1 1" group="4"/>
                    <site name="payload" pos="0 0 0.02" size="0.003" group="4"/>
                    <body name="finger_left" pos="0.005 0 0.018">
                      <joint name="finger_left" class="finger" axis="1 0 0"/>
                      <geom name="finger_left_collision" class="finger" type="box" pos="0.003 0 0.025" size="0.003 0.012 0.025" mass="0.002" material="metal"/>
                    </body>
                    <body name="finger_right" pos="-0.005 0 0.018">
                      <joint name="finger_right" class="finger" axis="-1 0 0"/>
                      <geom name="finger_right_collision" class="finger" type="box" pos="-0.003 0 0.025" size="0.003 0.012 0.025" mass="0.002" material="metal"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="tendon_1" class="tendon">
      <site site="spool_1"/>
      <site site="hole_1_0"/>
      <site site="hole_1_1"/>
      <site site="hole_1_2"/>
      <site site="hole_1_3"/>
      <site site="hole_1_4"/>
      <site site="hole_1_5"/>
    </spatial>
    <spatial name="tendon_2" class="tendon">
      <site site="spool_2"/>
      <site site="hole_2_0"/>
      <site site="hole_2_1"/>
      <site site="hole_2_2"/>
      <site site="hole_2_3"/>
      <site site="hole_2_4"/>
      <site site="hole_2_5"/>
    </spatial>
    <spatial name="tendon_3" class="tendon">
      <site site="spool_3"/>
      <site site="hole_3_0"/>
      <site site="hole_3_1"/>
      <site site="hole_3_2"/>
      <site site="hole_3_3"/>
      <site site="hole_3_4"/>
      <site site="hole_3_5"/>
    </spatial>
    <spatial name="tendon_4" class="tendon">
      <site site="spool_4"/>
      <site site="hole_4_0"/>
      <site site="hole_4_1"/>
      <site site="hole_4_2"/>
      <site site="hole_4_3"/>
      <site site="hole_4_4"/>
      <site site="hole_4_5"/>
    </spatial>
  </tendon>

  <!-- one HWZ020 servo drives both fingers through a symmetric linkage: a joint equality
       q_right = q_left, solved by the constraint solver, so it is implicit under every integrator.
       solref 5 ms gives it 2600 N/m: opposite 3 N loads on the fingers open a 1.15 mm gap. It is
       not a damped fixed tendon: the fingers sit on two branches of the tree, and MuJoCo >= 4.2
       integrates a cross-branch tendon damper explicitly (changelog 4.2.0, item 42), where 6 N s/m
       on the fingers' 3.1 g reduced mass was at the limit h b / m < 2 (docs/model.md) -->
  <equality>
    <joint name="finger_linkage" joint1="finger_right" joint2="finger_left" polycoef="0 1 0 0 0"
           solref="0.005 1"/>
  </equality>

  <actuator>
    <general name="rotor_1" class="rotor" site="rotor_1" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor_2" class="rotor" site="rotor_2" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor_3" class="rotor" site="rotor_3" gear="0 0 1 0 0 0.016"/>
    <general name="rotor_4" class="rotor" site="rotor_4" gear="0 0 1 0 0 0.016"/>
    <position name="servo_1" class="spool" joint="spool_1"/>
    <position name="servo_2" class="spool" joint="spool_2"/>
    <position name="servo_3" class="spool" joint="spool_3"/>
    <position name="servo_4" class="spool" joint="spool_4"/>
    <!-- HWZ020 micro servo through the finger linkage: ~6 N grip -->
    <position name="gripper" joint="finger_left" kp="400" kv="4" ctrlrange="0 0.025" forcerange="-6 6"/>
    <position name="landing_left" class="landing" joint="landing_left"/>
    <position name="landing_right" class="landing" joint="landing_right"/>
  </actuator>

  <sensor>
    <framequat name="imu_tip_quat" objtype="site" objname="imu_tip"/>
    <gyro name="imu_tip_gyro" site="imu_tip"/>
    <accelerometer name="imu_tip_accel" site="imu_tip"/>
    <framequat name="imu_body_quat" objtype="site" objname="imu_body"/>
    <gyro name="imu_body_gyro" site="imu_body"/>
    <accelerometer name="imu_body_accel" site="imu_body"/>
    <jointpos name="servo_1_pos" joint="spool_1"/>
    <jointpos name="servo_2_pos" joint="spool_2"/>
    <jointpos name="servo_3_pos" joint="spool_3"/>
    <jointpos name="servo_4_pos" joint="spool_4"/>
    <tendonpos name="tendon_1_length" tendon="tendon_1"/>
    <tendonpos name="tendon_2_length" tendon="tendon_2"/>
    <tendonpos name="tendon_3_length" tendon="tendon_3"/>
    <tendonpos name="tendon_4_length" tendon="tendon_4"/>
    <framepos name="tip_pos" objtype="site" objname="tip"/>
    <framequat name="tip_quat" objtype="site" objname="tip"/>
  </sensor>

  <!-- qpos: root (7), landing_left, landing_right, spool_1..4, gimbal_1_x, gimbal_1_y, ..., gimbal_5_y,
       finger_left, finger_right. The servo goal of 0.7 mm take-up pretensions each tendon to
       4.67 N; the spools start at 0.467 mm, where servo (20 kN/m) and tendon (10 kN/m) balance.
       hover: each rotor carries a quarter of the weight, 1.731 kg * 9.81 m/s^2 / 4 = 4.2453 N
       (tests check this against the model's mass); rods up, gripper open. -->
  <keyframe>
    <key name="hover"
         qpos="0 0 1 1 0 0 0  3.1416 3.1416  0.000467 0.000467 0.000467 0.000467  0 0 0 0 0 0 0 0 0 0  0.02 0.02"
         ctrl="4.2453 4.2453 4.2453 4.2453  0.0007 0.0007 0.0007 0.0007  0.02  3.1416 3.1416"
         act="4.2453 4.2453 4.2453 4.2453"/>
    <key name="landed"
         qpos="0 0 0.4285 1 0 0 0  0 0  0.000467 0.000467 0.000467 0.000467  0 0 0 0 0 0 0 0 0 0  0.02 0.02"
         ctrl="0 0 0 0  0.0007 0.0007 0.0007 0.0007  0.02  0 0"
         act="0 0 0 0"/>
  </keyframe>
</mujoco>
