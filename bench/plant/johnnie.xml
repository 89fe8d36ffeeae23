<!--
  Johnnie (TUM biped, Löffler, Gienger, Pfeiffer, Ulbrich, IEEE TIE 51(5) 2004) for the HIL bench's plant.
  Written for this project. SI units; joint ranges in degrees (compiler angle="degree"), everything else SI.
  Joint names, axes and signs follow docs/conventions.md; joint name = actuator name.

  WHERE THE NUMBERS COME FROM
  Size and mass: 1.8 m, about 40 kg (paper, section I). Proportions: D. A. Winter, "Biomechanics and Motor
  Control of Human Movement", 4th ed. 2009, Table 4.1 (Dempster's mass fractions, centre of mass and radius of
  gyration per segment length) and Fig. 4.1 (Drillis & Contini length fractions of the height H), scaled to
  H = 1.8 m, M = 40 kg. bench/plant/anthropometry.py holds the table and computes every number below;
  tests/plant/test_model.py checks this file against it.
    heights  hip (greater trochanter) 0.530H = 0.954   knee 0.285H = 0.513   ankle 0.039H = 0.0702
             shoulder 0.818H = 1.4724   eye/ear 0.936H = 1.6848   top of head 1.8
    lengths  thigh 0.4410   shank 0.4428   arm, shoulder to wrist (0.186 + 0.146)H = 0.5976
             trunk, L4-L5 to C7-T1 0.4184 (C7-T1 taken at shoulder height)
    masses   thigh 0.100M = 4.00   shank 0.0465M = 1.86   foot 0.0145M = 0.58   arm 0.050M = 2.00
             head+neck 0.081M = 3.24   thorax 0.216M = 8.64   abdomen 0.139M = 5.56   pelvis 0.142M = 5.68
             (sum 40.00 kg)
    centres  thigh, shank 0.433 L from proximal; arm 0.530 L; thorax+abdomen 0.63 L below C7-T1;
             head+neck at the ear canal; pelvis 0.105 L below L4-L5
    inertia  thigh, shank, arm: explicit <inertial>, transverse = m (rho L)^2 with Winter's rho about the
             centre of mass (0.323, 0.302, 0.368), axial = m r^2 / 2 of the drawn capsule radius.
             All other bodies: inertia from their geoms (uniform solids, geom mass from the table).
  Robot-like adjustments (not human): no knee/elbow/wrist beyond the paper's 17 joints, so each arm is one rigid
  body, hands hanging; the hip yaw and roll links (motor housings, 0.3 kg each) come out of the thigh mass; the
  ankle cardan link (0.08 kg) and the sole plate (0.25 kg) out of the foot mass; the shoulder link (0.1 kg) out of
  the arm; pelvis yaw axis (L4-L5) 0.10 m above the hip joint line; hip joint centres +-0.086 m (a quarter of the
  bitrochanteric width 0.191H); shoulder joints +-0.21 m (0.45 of the shoulder width 0.259H); the three hip axes
  and the two ankle axes intersect; the ankle sits over the sole centre. Torso = thorax + abdomen + head.

  DRIVES (eq. 1-3; tables in bench/plant/drive.py, which enforces what MJCF cannot express)
  Actuator input (ctrl) is the MOTOR torque [N m]; gear = N (Harmonic Drive ratio of dbc/joints.toml), so
  the joint torque is N * ctrl. ctrlrange = +-tau_max / N (peak joint torque of dbc/joints.toml). The speed-
  torque line, the 12000 rpm rotor limit (eq. 2) and the thermal derating (eq. 3) are applied in drive.py.
  Motor: maxon RE 40, 150 W, 48 V winding (order no. 148877; 12000 rpm limit as eq. 2), rotor 134 g cm^2.
  armature = (J_rotor + J_wave_generator) N^2 with the HFUC wave generator inertias
    size 14: 0.033e-4, size 17: 0.079e-4, size 20: 0.193e-4, size 25: 0.413e-4 kg m^2:
    shoulders  size 14, N 100: (134e-7 + 33e-7) 1e4   = 0.167
    pelvis_yaw size 17, N 100: (134e-7 + 79e-7) 1e4   = 0.213
    hip_yaw, ankles size 20, N 100: (134e-7 + 193e-7) 1e4 = 0.327
    hip_pitch, knee size 25, N 100: (134e-7 + 413e-7) 1e4 = 0.547
    hip_roll   size 25, N 160: (134e-7 + 413e-7) 25600 = 1.40032
  Gear friction (joint side, initial values; the plant changes dof_frictionloss / dof_damping at run time to
  make it time-variant, section III-C): Coulomb 3 % of tau_max (frictionloss), viscous 0.5 N m s/rad for size
  >= 20, 0.2 for sizes 14/17 (damping). Assumed: the paper gives no friction values.

  FEET AND CONTACT (eq. 4, 5, 15)
  Sole plates l_x * l_y = 0.24 * 0.12 m (box half sizes 0.12 0.06), the only geoms that collide (with the floor
  and with each other). Friction: mu_t = 0.8, torsional mu_d = 0.02 m (condim 4: two tangential directions and
  torsion). cone="elliptic": eq. 5's friction limit is a circle, which elliptic cones represent exactly
  (pyramidal cones would approximate it). MuJoCo's torsional coefficient acts per contact point, so the pivot
  torque of the whole plate is mu_d F_z plus the tangential friction of the corner contacts: the plant's real
  |T_z| limit is larger than eq. 5's conservative mu_d F_z.
  Compliance C_F of eq. 15: MuJoCo's soft contact has an acceleration-space stiffness (its force per metre scales
  with the effective mass), so it cannot carry a physical N m/rad. The compliance of "the links, the foot
  elements and the ground" is therefore lumped into two passive hinges between the foot (which holds the F/T
  sensor) and its sole plate, about x and y through the centre of the sole's bottom face (the point eq. 4's
  torques refer to). Their stiffness is a Winkler foundation of the sole pad, k_a = 1e9 N/m^3 (5 mm elastomer,
  E = 5 MPa):
    C_F,x (about x, lateral)  = k_a l_x l_y^3 / 12 = 1e9 * 0.24 * 0.12^3 / 12 = 34560 N m/rad  (sole_roll)
    C_F,y (about y, sagittal) = k_a l_y l_x^3 / 12 = 1e9 * 0.12 * 0.24^3 / 12 = 138240 N m/rad (sole_pitch)
  The floor contact itself is made stiff (solref timeconst 0.6 ms = 3 timesteps, critically damped; MuJoCo's
  lower bound is 2 timesteps) so that its own rotational compliance, in series with the sole hinges, is small:
  C_F = (1/C_sole + 1/C_floor)^-1 with C_floor about 30 times C_sole (about 1.1e6 / 4e6 N m/rad, measured),
  i.e. the effective C_F is 3-4 % below the formula. tests/plant/test_contact.py tilts the feet in simulation
  and checks T = -C_F phi per foot against the formula within 5 %. The compliance hinges carry armature 0.02 kg m^2 and damping 10 / 20 N m s/rad:
  purely numerical, it keeps the unloaded sole's vibration at omega * dt < 0.6 (stable at 200 us) and is
  negligible against the robot's ~40 kg m^2 about the sole in stance; the stance damping ratio stays below 1 %
  ("the damping of the contact is relatively low", section III-E).

  SIMULATION SETTINGS
  timestep 200 us: two steps per 400 us lockstep tick, so the ankle boards' 0.4 ms torque loop (section III-C)
  gets a fresh sample every period, and the stiffest mode (sole compliance) is resolved.
  integrator implicitfast: joint damping, the large armature-dominated drive damping and the sole dampers are
  integrated implicitly (stable at this step), without the cost of the full implicit Coriolis derivatives.
  solver Newton (exact second-order, converges in a few iterations for contact-rich stance), tolerance 1e-10,
  iterations 50. impratio 10: with elliptic cones this makes friction stiffer than the normal direction, so a
  standing foot does not creep.
-->
<mujoco model="johnnie">
  <compiler angle="degree" autolimits="true" inertiafromgeom="auto"/>
  <option timestep="0.0002" integrator="implicitfast" solver="Newton" cone="elliptic" impratio="10"
          iterations="50" ls_iterations="20" tolerance="1e-10"/>
  <size memory="8M"/>
  <visual>
    <global offwidth="1280" offheight="720" azimuth="120" elevation="-15"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3"/>
  </visual>

  <default>
    <default class="johnnie">
      <geom contype="0" conaffinity="0" group="1" rgba="0.75 0.75 0.8 1"/>
      <joint limited="true"/>
      <motor ctrllimited="true"/>
      <site group="3" size="0.01"/>
      <default class="drive14">
        <joint armature="0.167" damping="0.2"/>
      </default>
      <default class="drive17">
        <joint armature="0.213" damping="0.2"/>
      </default>
      <default class="drive20">
        <joint armature="0.327" damping="0.5"/>
      </default>
      <default class="drive25">
        <joint armature="0.547" damping="0.5"/>
      </default>
      <default class="drive25_n160">
        <joint armature="1.40032" damping="0.5"/>
      </default>
      <default class="sole_compliance">
        <joint limited="false" armature="0.02" springref="0"/>
      </default>
      <default class="sole">
        <geom type="box" size="0.12 0.06 0.01" pos="0 0 0.01" mass="0.25" contype="1" conaffinity="1" condim="4"
              friction="0.8 0.02 0.0001" solref="0.0006 1" group="2" rgba="0.2 0.2 0.25 1"/>
      </default>
      <default class="link">
        <geom rgba="0.35 0.35 0.4 1"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.3 0.35 0.4"
             rgb2="0.22 0.25 0.3"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.7 0.8" rgb2="0.1 0.1 0.15" width="64"
             height="64"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="1" conaffinity="1" condim="4"
          friction="0.8 0.02 0.0001" solref="0.0006 1"/>

    <body name="pelvis" pos="0 0 0.954" childclass="johnnie">
      <freejoint name="root"/>
      <camera name="side" mode="trackcom" pos="0 -3 0.1" xyaxes="1 0 0 0 0 1"/>
      <camera name="front" mode="trackcom" pos="3 0 0.1" xyaxes="0 1 0 0 0 1"/>
      <geom name="pelvis" type="box" size="0.09 0.15 0.05" pos="0 0 0.0895" mass="5.68"/>

      <body name="torso" pos="0 0 0.1">
        <joint name="pelvis_yaw" class="drive17" axis="0 0 1" range="-45 45" frictionloss="0.9"/>
        <geom name="trunk" type="box" size="0.1 0.165 0.2092" pos="0 0 0.154808" mass="14.2"/>
        <geom name="head" type="sphere" size="0.1152" pos="0 0 0.6308" mass="3.24"/>
        <site name="imu" pos="0 0 0.25"/>

        <body name="shoulder_link_l" pos="0 0.21 0.4184">
          <joint name="shoulder_pitch_l" class="drive14" axis="0 1 0" range="-90 90" frictionloss="0.6"/>
          <geom class="link" type="sphere" size="0.04" mass="0.1"/>
          <body name="arm_l">
            <joint name="shoulder_roll_l" class="drive14" axis="1 0 0" range="-10 90" frictionloss="0.6"/>
            <inertial pos="0 0 -0.316728" mass="1.9" diaginertia="0.0918905 0.0918905 0.00152"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.6948" size="0.04"/>
          </body>
        </body>
        <body name="shoulder_link_r" pos="0 -0.21 0.4184">
          <joint name="shoulder_pitch_r" class="drive14" axis="0 1 0" range="-90 90" frictionloss="0.6"/>
          <geom class="link" type="sphere" size="0.04" mass="0.1"/>
          <body name="arm_r">
            <joint name="shoulder_roll_r" class="drive14" axis="1 0 0" range="-90 10" frictionloss="0.6"/>
            <inertial pos="0 0 -0.316728" mass="1.9" diaginertia="0.0918905 0.0918905 0.00152"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.6948" size="0.04"/>
          </body>
        </body>
      </body>

      <body name="hip_yaw_link_l" pos="0 0.086 0">
        <joint name="hip_yaw_l" class="drive20" axis="0 0 1" range="-45 45" frictionloss="1.2"/>
        <geom class="link" type="cylinder" size="0.04 0.04" mass="0.3"/>
        <body name="hip_roll_link_l">
          <joint name="hip_roll_l" class="drive25_n160" axis="1 0 0" range="-30 30" frictionloss="3.0"/>
          <geom class="link" type="cylinder" size="0.04 0.04" euler="0 90 0" mass="0.3"/>
          <body name="thigh_l">
            <joint name="hip_pitch_l" class="drive25" axis="0 1 0" range="-100 30" frictionloss="3.6"/>
            <inertial pos="0 0 -0.190953" mass="3.4" diaginertia="0.068986 0.068986 0.00833"/>
            <geom type="capsule" fromto="0 0 -0.04 0 0 -0.401" size="0.07"/>
            <body name="shank_l" pos="0 0 -0.441">
              <joint name="knee_l" class="drive25" axis="0 1 0" range="-2 130" frictionloss="3.6"/>
              <inertial pos="0 0 -0.1917324" mass="1.86" diaginertia="0.0332615 0.0332615 0.002325"/>
              <geom type="capsule" fromto="0 0 -0.03 0 0 -0.41" size="0.05"/>
              <body name="ankle_link_l" pos="0 0 -0.4428">
                <joint name="ankle_pitch_l" class="drive20" axis="0 1 0" range="-60 45" frictionloss="2.4"/>
                <geom class="link" type="box" size="0.02 0.02 0.02" mass="0.08"/>
                <body name="foot_l">
                  <joint name="ankle_roll_l" class="drive20" axis="1 0 0" range="-30 30" frictionloss="1.8"/>
                  <geom name="ft_housing_l" class="link" type="box" size="0.06 0.05 0.015" pos="0 0 -0.0352"
                        mass="0.25"/>
                  <site name="ft_l" pos="0 0 -0.0352"/>
                  <body name="sole_l" pos="0 0 -0.0702">
                    <joint name="sole_roll_l" class="sole_compliance" axis="1 0 0" stiffness="34560" damping="10"/>
                    <joint name="sole_pitch_l" class="sole_compliance" axis="0 1 0" stiffness="138240"
                           damping="20"/>
                    <geom name="sole_l" class="sole"/>
                    <site name="sole_l"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="hip_yaw_link_r" pos="0 -0.086 0">
        <joint name="hip_yaw_r" class="drive20" axis="0 0 1" range="-45 45" frictionloss="1.2"/>
        <geom class="link" type="cylinder" size="0.04 0.04" mass="0.3"/>
        <body name="hip_roll_link_r">
          <joint name="hip_roll_r" class="drive25_n160" axis="1 0 0" range="-30 30" frictionloss="3.0"/>
          <geom class="link" type="cylinder" size="0.04 0.04" euler="0 90 0" mass="0.3"/>
          <body name="thigh_r">
            <joint name="hip_pitch_r" class="drive25" axis="0 1 0" range="-100 30" frictionloss="3.6"/>
            <inertial pos="0 0 -0.190953" mass="3.4" diaginertia="0.068986 0.068986 0.00833"/>
            <geom type="capsule" fromto="0 0 -0.04 0 0 -0.401" size="0.07"/>
            <body name="shank_r" pos="0 0 -0.441">
              <joint name="knee_r" class="drive25" axis="0 1 0" range="-2 130" frictionloss="3.6"/>
              <inertial pos="0 0 -0.1917324" mass="1.86" diaginertia="0.0332615 0.0332615 0.002325"/>
              <geom type="capsule" fromto="0 0 -0.03 0 0 -0.41" size="0.05"/>
              <body name="ankle_link_r" pos="0 0 -0.4428">
                <joint name="ankle_pitch_r" class="drive20" axis="0 1 0" range="-60 45" frictionloss="2.4"/>
                <geom class="link" type="box" size="0.02 0.02 0.02" mass="0.08"/>
                <body name="foot_r">
                  <joint name="ankle_roll_r" class="drive20" axis="1 0 0" range="-30 30" frictionloss="1.8"/>
                  <geom name="ft_housing_r" class="link" type="box" size="0.06 0.05 0.015" pos="0 0 -0.0352"
                        mass="0.25"/>
                  <site name="ft_r" pos="0 0 -0.0352"/>
                  <body name="sole_r" pos="0 0 -0.0702">
                    <joint name="sole_roll_r" class="sole_compliance" axis="1 0 0" stiffness="34560" damping="10"/>
                    <joint name="sole_pitch_r" class="sole_compliance" axis="0 1 0" stiffness="138240"
                           damping="20"/>
                    <geom name="sole_r" class="sole"/>
                    <site name="sole_r"/>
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
    <motor name="hip_yaw_l" joint="hip_yaw_l" gear="100" ctrlrange="-0.4 0.4"/>
    <motor name="hip_roll_l" joint="hip_roll_l" gear="160" ctrlrange="-0.625 0.625"/>
    <motor name="hip_pitch_l" joint="hip_pitch_l" gear="100" ctrlrange="-1.2 1.2"/>
    <motor name="knee_l" joint="knee_l" gear="100" ctrlrange="-1.2 1.2"/>
    <motor name="ankle_pitch_l" joint="ankle_pitch_l" gear="100" ctrlrange="-0.8 0.8"/>
    <motor name="ankle_roll_l" joint="ankle_roll_l" gear="100" ctrlrange="-0.6 0.6"/>
    <motor name="hip_yaw_r" joint="hip_yaw_r" gear="100" ctrlrange="-0.4 0.4"/>
    <motor name="hip_roll_r" joint="hip_roll_r" gear="160" ctrlrange="-0.625 0.625"/>
    <motor name="hip_pitch_r" joint="hip_pitch_r" gear="100" ctrlrange="-1.2 1.2"/>
    <motor name="knee_r" joint="knee_r" gear="100" ctrlrange="-1.2 1.2"/>
    <motor name="ankle_pitch_r" joint="ankle_pitch_r" gear="100" ctrlrange="-0.8 0.8"/>
    <motor name="ankle_roll_r" joint="ankle_roll_r" gear="100" ctrlrange="-0.6 0.6"/>
    <motor name="pelvis_yaw" joint="pelvis_yaw" gear="100" ctrlrange="-0.3 0.3"/>
    <motor name="shoulder_pitch_l" joint="shoulder_pitch_l" gear="100" ctrlrange="-0.2 0.2"/>
    <motor name="shoulder_roll_l" joint="shoulder_roll_l" gear="100" ctrlrange="-0.2 0.2"/>
    <motor name="shoulder_pitch_r" joint="shoulder_pitch_r" gear="100" ctrlrange="-0.2 0.2"/>
    <motor name="shoulder_roll_r" joint="shoulder_roll_r" gear="100" ctrlrange="-0.2 0.2"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
  </sensor>
</mujoco>
