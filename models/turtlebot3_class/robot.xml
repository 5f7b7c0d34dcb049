<!--
  pe_robot_small: a small differential-drive research robot (ROBOTIS TurtleBot3 Burger class)
  for the pursuit/evasion study. One file, attached twice (pursuer, evader) by
  pe_mujoco/engines/mujoco/arena.py when a scenario sets mujoco.robot = "turtlebot3_class".
  The element names are every robot's (pe_mujoco/spec/constants.py).

  Units: SI throughout (m, kg, s, rad, N, N m). Angles in radians.

  Frame: the body "chassis" has its origin at the midpoint of the wheel axle (the unicycle
  reference point), x forward, y left, z up. The freejoint is added by the attachment frame.

  Numbers (models/turtlebot3_class/README.md gives their public sources):
    wheel radius 0.033 m, track 0.160 m, total mass 1.0 kg, wheel speed limit 6.667 rad/s
    (0.22 m/s, the Burger's top speed; turn rate 2.75 rad/s), motor torque limit 0.2 N m per
    wheel (1.2 times what the tyre transmits at mu = 1, as for the Jackal class), velocity
    servo gain kv 0.12 N m s/rad (the Jackal class's servo bandwidth scaled to this wheel),
    wheel suspension 1137 N/m, 31.6 N s/m (8 Hz, damping ratio 0.7 on the sprung 0.9 kg).

  The contact design is the Jackal class's (models/README.md, "Contact plausibility"): a
  sphere collision geom per wheel centred on the axle on a sprung, damped slide joint, two
  frictionless casters that touch the floor at zero load at the static ride height (the
  Burger has one rear ball caster; two keep the pitch held both ways, like the Jackal class).
-->
<mujoco model="pe_robot_small">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="pe_robot">
      <default class="visual">
        <geom group="2" type="box" contype="0" conaffinity="0" density="0"/>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.033 0.009" euler="1.5707963267948966 0 0"/>
        </default>
      </default>
      <default class="collision">
        <!-- Robot geoms touch the floor only (contype bit 2 / conaffinity bit 1, as the
             Jackal class); mass comes from the explicit inertials, not from geoms. -->
        <geom group="3" contype="2" conaffinity="1" condim="3" density="0"/>
        <default class="chassis">
          <!-- Chassis boxes also meet the other robot's chassis (bit 3 in both masks). -->
          <geom type="box" contype="6" conaffinity="5"/>
        </default>
        <default class="wheel">
          <!-- Sphere of the wheel radius centred on the axle: one contact point below it.
               No contype/conaffinity: it touches the floor through the scene's explicit
               wheel_ground pairs (models/arena.xml). -->
          <geom type="sphere" size="0.033" friction="1 0.005 0.0001" contype="0" conaffinity="0"/>
        </default>
        <default class="caster">
          <!-- Frictionless ball (condim 1, priority 2 over the floor), soft (20 ms). -->
          <geom type="sphere" size="0.01" condim="1" priority="2" friction="0 0 0"
            solref="0.02 1" solimp="0 0.95 0.001 0.5 2"/>
        </default>
      </default>
      <default class="wheel_hinge">
        <!-- armature: the XL430-W250's rotor through its 258.5:1 gearbox (kg m^2). -->
        <joint type="hinge" axis="0 1 0" armature="0.0005" damping="0" frictionloss="0"/>
      </default>
      <default class="suspension">
        <!-- Sprung, damped wheel travel (q > 0: wheel up), preloaded so that q = 0 is the
             static ride height: sag = (0.9 kg x 9.81 / 2) / 1137 N/m = 3.88 mm. Travel
             -3.5 mm (droop) to +6 mm (bump). -->
        <joint type="slide" axis="0 0 1" stiffness="1137" damping="31.6" springref="-0.003882"
          range="-0.0035 0.006" armature="0" frictionloss="0"/>
      </default>
      <default class="touch">
        <site type="sphere" group="4" rgba="1 0.5 0 0.3"/>
      </default>
      <default class="wheel_motor">
        <!-- kv in N m s/rad, forcerange = motor torque limit (N m), ctrlrange = wheel speed
             limit (rad/s): 0.22 m/s / 0.033 m. -->
        <velocity kv="0.12" forcerange="-0.2 0.2" ctrlrange="-6.6667 6.6667"/>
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
      <!-- 0.9 kg sprung chassis (plates, SBC, battery, LIDAR): a box of the Burger's size
           without its wheels, 0.138 x 0.142 x 0.192 m, centred 7.3 cm above the axle; centre
           of mass 3 cm above the axle on its vertical (battery low, LIDAR high). -->
      <inertial pos="0 0 0.03" mass="0.9" diaginertia="0.004277 0.004193 0.002941"/>
      <site name="reference" pos="0 0 0" size="0.005" group="4"/>
      <geom name="chassis_collision" class="chassis" size="0.069 0.071 0.096" pos="0 0 0.073"/>
      <geom name="chassis_visual" class="visual" size="0.069 0.071 0.096" pos="0 0 0.073"
        material="body_paint"/>
      <geom name="heading_visual" class="visual" size="0.03 0.012 0.003"
        pos="0.04 0 0.17" material="heading_mark"/>
      <!-- Casters 0.055 m ahead of and behind the axle; their bottom is at the floor at the
           static ride height (axle 0.032419 m above the floor, robot.toml). -->
      <geom name="front_caster" class="caster" pos="0.055 0 -0.022419" material="caster_metal"/>
      <geom name="rear_caster" class="caster" pos="-0.055 0 -0.022419" material="caster_metal"/>
      <site name="front_caster_touch" class="touch" pos="0.055 0 -0.022419" size="0.013"/>
      <site name="rear_caster_touch" class="touch" pos="-0.055 0 -0.022419" size="0.013"/>
      <body name="left_wheel" pos="0 0.08 0">
        <!-- 0.05 kg wheel and tyre: I = m r^2 / 2 about the axle. -->
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.496e-5 2.72e-5 1.496e-5"/>
        <joint name="left_suspension" class="suspension"/>
        <joint name="left_wheel" class="wheel_hinge"/>
        <geom name="left_wheel_collision" class="wheel" material="tyre"/>
        <site name="left_wheel_touch" class="touch" size="0.037"/>
        <geom name="left_wheel_visual" class="wheel_visual" material="tyre"/>
        <geom name="left_hub_visual" class="visual" size="0.02 0.0095 0.004" material="hub"/>
      </body>
      <body name="right_wheel" pos="0 -0.08 0">
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.496e-5 2.72e-5 1.496e-5"/>
        <joint name="right_suspension" class="suspension"/>
        <joint name="right_wheel" class="wheel_hinge"/>
        <geom name="right_wheel_collision" class="wheel" material="tyre"/>
        <site name="right_wheel_touch" class="touch" size="0.037"/>
        <geom name="right_wheel_visual" class="wheel_visual" material="tyre"/>
        <geom name="right_hub_visual" class="visual" size="0.02 0.0095 0.004" material="hub"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="left_motor" class="wheel_motor" joint="left_wheel"/>
    <velocity name="right_motor" class="wheel_motor" joint="right_wheel"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0 0"/>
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
