<!--
  pe_robot: a mid-size differential-drive field robot (Clearpath Jackal class) for the
  pursuit/evasion study. One file, attached twice (pursuer, evader) by pe_mujoco/arena.py.

  Units: SI throughout (m, kg, s, rad, N, N m). Angles in radians.

  Frame: the body "chassis" has its origin at the midpoint of the wheel axle (the unicycle
  reference point), x forward, y left, z up. The freejoint is added by the attachment frame.

  Numbers (see models/README.md for their origin):
    wheel radius 0.100 m, track 0.400 m, total mass 17.0 kg, wheel speed limit 25 rad/s
    (2.5 m/s), motor torque limit 10 N m per wheel, velocity servo gain kv 25 N m s/rad,
    wheel suspension 4737 N/m, 264 N s/m (4 Hz, damping ratio 0.7 on the sprung 7.5 kg).

  Wheel-ground contact that stays on the ground while it slips (models/README.md, "Contact
  plausibility"): each wheel rides on a sprung, damped slide joint; its collision shape is a
  sphere centred on the axle; the floor's contact impedance starts at zero (solimp dmin 0),
  so a sliding wheel is not kicked off the floor by a stiff contact; the torque limit is
  1.2 times what the tyre transmits at mu = 1.

  Wheel pitfalls avoided (each one has a test in tests/test_wheel_physics.py):
    * collision geom of a wheel is a sphere of the wheel radius (the cylinder is visual only):
      a cylinder touches a plane at several rim points, rocks on its edge and pivots about the
      outer rim in turns (yaw rate 0.89-0.93 of commanded); the sphere has one contact point
      directly below the axle, so the effective track is the geometric track.
    * wheel contacts use condim 3 with an elliptic cone (set in the scene): isotropic sliding
      friction, no torsional friction resisting a turn on the spot.
    * casters are frictionless (condim 1, priority over the floor) and touch the floor at zero
      load at the static ride height: the centre of mass lies on the axle's vertical, so the
      weight stays on the driven wheels; the casters only take the pitch moment of
      accelerating and braking, and they cannot push sideways and bend a circle.
-->
<mujoco model="pe_robot">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="pe_robot">
      <default class="visual">
        <geom group="2" type="box" contype="0" conaffinity="0" density="0"/>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.1 0.025" euler="1.5707963267948966 0 0"/>
        </default>
      </default>
      <default class="collision">
        <!-- Robot geoms touch the floor only: contype bit 2 meets the floor's conaffinity
             bit 2, conaffinity bit 1 meets the floor's contype bit 1. Mass comes from the
             explicit inertials, not from geoms. -->
        <geom group="3" contype="2" conaffinity="1" condim="3" density="0"/>
        <default class="chassis">
          <!-- Chassis boxes also meet the other robot's chassis (bit 3 in both masks);
               pass-through runs clear bit 3 of conaffinity at run time. -->
          <geom type="box" contype="6" conaffinity="5"/>
        </default>
        <default class="wheel">
          <!-- Sphere of the wheel radius centred on the axle: one contact point below the
               axle. No contype/conaffinity: the wheel touches the floor through explicit
               <pair> elements of class wheel_ground (models/arena.xml), whose friction rows
               have their own time constant (solreffriction). -->
          <geom type="sphere" size="0.1" friction="1 0.005 0.0001" contype="0" conaffinity="0"/>
        </default>
        <default class="caster">
          <!-- Frictionless ball: condim 1 and priority 2 (above the floor's 1), so the
               contact is frictionless whatever the floor's friction; soft (20 ms, impedance
               from zero), so a caster that takes the pitch moment does not knock. -->
          <geom type="sphere" size="0.03" condim="1" priority="2" friction="0 0 0"
            solref="0.02 1" solimp="0 0.95 0.001 0.5 2"/>
        </default>
      </default>
      <default class="wheel_hinge">
        <!-- armature = reflected rotor + gearbox inertia (kg m^2); it keeps the stiff
             velocity servo from over-rotating the body in yaw ramps. -->
        <joint type="hinge" axis="0 1 0" armature="0.05" damping="0" frictionloss="0"/>
      </default>
      <default class="suspension">
        <!-- Sprung, damped wheel travel along the chassis z axis (q > 0: wheel up). The
             spring is preloaded (springref = -sag) so that q = 0 is the static ride height:
             the sprung 15 kg (14.4 kg chassis, 2 x 0.3 kg caster assemblies hanging on
             their mounts), sag = (15 kg x 9.81 / 2) / 4737 N/m = 15.53 mm. Travel -15 mm
             (droop, at the end of the preload) to +25 mm (bump). -->
        <joint type="slide" axis="0 0 1" stiffness="4737" damping="264" springref="-0.015532"
          range="-0.015 0.025" armature="0" frictionloss="0"/>
      </default>
      <default class="caster_mount">
        <!-- Caster mount travel along the chassis z axis (q > 0: ball up). 13850 N/m and
             288 N s/m per caster: pitch stiffness 2 k L^2 = 1000 N m/rad (the motors' full
             reaction, 2 x 10 N m, pitches the chassis 20 mrad), 10.7 Hz and damping ratio
             0.7 on the chassis' pitch inertia (0.22 kg m^2 about the axle). The spring holds
             the 0.3 kg caster assembly (springref +0.2125 mm = m g / k), so at q = 0, the
             static ride height, the ball touches the floor at zero load: the weight stays on
             the driven wheels. Travel -8 mm (droop) to +25 mm. Measured: a 1925 N/m mount
             (4 Hz) let the chassis pitch 0.21 rad at the slip-patch starts; a 0.1 kg ball
             at 288 N s/m (c dt / m = 5.8) drove a 1.1 Hz pitch-surge limit cycle (+-1 %
             speed) in straight driving, 0.3 kg (1.9) is steady; a 4.4 N preload moved the
             ride height and every static load, so the mounts carry none. -->
        <joint type="slide" axis="0 0 1" stiffness="13850" damping="288" springref="0.0002125"
          range="-0.008 0.025" armature="0" frictionloss="0"/>
      </default>
      <default class="touch">
        <!-- Touch-sensor volume: invisible (group 4), no physics. -->
        <site type="sphere" group="4" rgba="1 0.5 0 0.3"/>
      </default>
      <default class="wheel_motor">
        <!-- kv in N m s/rad, forcerange = motor torque limit (N m), ctrlrange = wheel speed
             limit (rad/s). Velocity servos need implicitfast (set in the scene). -->
        <velocity kv="25" forcerange="-10 10" ctrlrange="-25 25"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="body_paint" rgba="0.1 0.3 0.8 1"/>
    <material name="tyre" rgba="0.08 0.08 0.08 1"/>
    <material name="hub" rgba="0.6 0.6 0.6 1"/>
    <material name="caster_metal" rgba="0.7 0.7 0.7 1"/>
    <material name="heading_mark" rgba="0.95 0.95 0.95 1"/>
  </asset>

  <worldbody>
    <body name="chassis" childclass="pe_robot">
      <!-- 15 kg sprung chassis: a 5 kg shell (0.42 x 0.31 x 0.18 m box centred 3 cm above
           the axle) and a 10 kg battery and drive-train tray (0.36 x 0.26 x 0.03 m, 4.5 cm
           below the axle, on the chassis floor), 0.6 kg of it the two caster assemblies on
           their mounts. Centre of mass of the 15 kg 2 cm below the axle on its vertical;
           inertia of the two boxes about it (models/README.md). -->
      <inertial pos="0 0 -0.017940" mass="14.4" diaginertia="0.1294 0.2145 0.2779"/>
      <site name="reference" pos="0 0 0" size="0.01" group="4"/>
      <geom name="chassis_collision" class="chassis" size="0.21 0.155 0.09" pos="0 0 0.03"/>
      <geom name="chassis_visual" class="visual" size="0.21 0.155 0.09" pos="0 0 0.03"
        material="body_paint"/>
      <geom name="heading_visual" class="visual" size="0.06 0.03 0.005"
        pos="0.14 0 0.125" material="heading_mark"/>
      <body name="left_wheel" pos="0 0.2 0">
        <!-- 1 kg wheel (unsprung mass): solid disc, I = m r^2 / 2 about the axle. -->
        <inertial pos="0 0 0" mass="1" diaginertia="0.0027 0.005 0.0027"/>
        <joint name="left_suspension" class="suspension"/>
        <joint name="left_wheel" class="wheel_hinge"/>
        <geom name="left_wheel_collision" class="wheel" material="tyre"/>
        <site name="left_wheel_touch" class="touch" size="0.11"/>
        <geom name="left_wheel_visual" class="wheel_visual" material="tyre"/>
        <geom name="left_hub_visual" class="visual" size="0.07 0.027 0.012"
          material="hub"/>
      </body>
      <body name="right_wheel" pos="0 -0.2 0">
        <inertial pos="0 0 0" mass="1" diaginertia="0.0027 0.005 0.0027"/>
        <joint name="right_suspension" class="suspension"/>
        <joint name="right_wheel" class="wheel_hinge"/>
        <geom name="right_wheel_collision" class="wheel" material="tyre"/>
        <site name="right_wheel_touch" class="touch" size="0.11"/>
        <geom name="right_wheel_visual" class="wheel_visual" material="tyre"/>
        <geom name="right_hub_visual" class="visual" size="0.07 0.027 0.012"
          material="hub"/>
      </body>
      <!-- Casters 0.19 m ahead of and behind the axle, each on a sprung, damped mount
           (class caster_mount): at the static ride height (axle 0.099433 m above the floor,
           mount at q = 0) the ball's bottom is at the floor at zero load, so the pitch
           moment of accelerating and braking goes through two spring-dampers (1000 N m/rad,
           damping ratio 0.7), not into two hard stops. The touch volumes of the
           plausibility sensors (pe_mujoco/engines/mujoco/plausibility.py) ride with the
           balls: each holds one caster's contact point and nothing else. -->
      <body name="front_caster_mount" pos="0.19 0 -0.069431">
        <inertial pos="0 0 0" mass="0.3" diaginertia="1.1e-4 1.1e-4 1.1e-4"/>
        <joint name="front_caster_spring" class="caster_mount"/>
        <geom name="front_caster" class="caster" material="caster_metal"/>
        <site name="front_caster_touch" class="touch" size="0.035"/>
      </body>
      <body name="rear_caster_mount" pos="-0.19 0 -0.069431">
        <inertial pos="0 0 0" mass="0.3" diaginertia="1.1e-4 1.1e-4 1.1e-4"/>
        <joint name="rear_caster_spring" class="caster_mount"/>
        <geom name="rear_caster" class="caster" material="caster_metal"/>
        <site name="rear_caster_touch" class="touch" size="0.035"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="left_motor" class="wheel_motor" joint="left_wheel"/>
    <velocity name="right_motor" class="wheel_motor" joint="right_wheel"/>
  </actuator>

  <keyframe>
    <!-- Static ride height: suspension and caster mounts at their preloaded equilibrium
         (q = 0), wheels at 0. qpos order: left_suspension, left_wheel, right_suspension,
         right_wheel, front_caster_spring, rear_caster_spring. -->
    <key name="home" qpos="0 0 0 0 0 0"/>
  </keyframe>

  <sensor>
    <framepos name="position_world" objtype="site" objname="reference"/>
    <framequat name="orientation_world" objtype="site" objname="reference"/>
    <framelinvel name="linvel_world" objtype="site" objname="reference"/>
    <frameangvel name="angvel_world" objtype="site" objname="reference"/>
    <velocimeter name="linvel_body" site="reference"/>
    <gyro name="angvel_body" site="reference"/>
    <jointpos name="left_wheel_encoder" joint="left_wheel"/>
    <jointpos name="right_wheel_encoder" joint="right_wheel"/>
    <jointvel name="left_wheel_speed" joint="left_wheel"/>
    <jointvel name="right_wheel_speed" joint="right_wheel"/>
    <actuatorfrc name="left_wheel_torque" actuator="left_motor"/>
    <actuatorfrc name="right_wheel_torque" actuator="right_motor"/>
    <!-- Plausibility sensors, read every physics step through their history buffers
         (nsample = physics steps per control step, set by pe_mujoco/arena.py):
         normal load (N) of each driven wheel and caster, world-frame linear and angular
         velocity of each wheel (contact-point slip = v + omega x (0, 0, -r)). -->
    <touch name="left_wheel_load" site="left_wheel_touch"/>
    <touch name="right_wheel_load" site="right_wheel_touch"/>
    <touch name="front_caster_load" site="front_caster_touch"/>
    <touch name="rear_caster_load" site="rear_caster_touch"/>
    <framelinvel name="left_wheel_linvel" objtype="body" objname="left_wheel"/>
    <frameangvel name="left_wheel_angvel" objtype="body" objname="left_wheel"/>
    <framelinvel name="right_wheel_linvel" objtype="body" objname="right_wheel"/>
    <frameangvel name="right_wheel_angvel" objtype="body" objname="right_wheel"/>
  </sensor>
</mujoco>
