<!--
  pe_robot: a mid-size differential-drive field robot (Clearpath Jackal class) for the
  pursuit/evasion study. One file, attached twice (pursuer, evader) by pe_mujoco/arena.py.

  Units: SI throughout (m, kg, s, rad, N, N m). Angles in radians.

  Frame: the body "chassis" has its origin at the midpoint of the wheel axle (the unicycle
  reference point), x forward, y left, z up. The freejoint is added by the attachment frame.

  Numbers (see models/README.md for their origin):
    wheel radius 0.100 m, track 0.400 m, total mass 17.0 kg, wheel speed limit 25 rad/s
    (2.5 m/s), motor torque limit 20 N m per wheel, velocity servo gain kv 30 N m s/rad.

  Wheel pitfalls avoided (each one has a test in tests/test_wheel_physics.py):
    * collision geom of a wheel is a sphere of the wheel radius (the cylinder is visual only):
      a cylinder touches a plane at several rim points, rocks on its edge and pivots about the
      outer rim in turns (yaw rate 0.89-0.93 of commanded); the sphere has one contact point
      directly below the axle, so the effective track is the geometric track.
    * wheel contacts use condim 3 with an elliptic cone (set in the scene): isotropic sliding
      friction, no torsional friction resisting a turn on the spot.
    * casters are frictionless (condim 1, priority over the floor) and hang 5 mm clear of the
      floor: the centre of mass is below the axle, so the weight stays on the driven wheels
      and a caster that touches under braking cannot push sideways and bend a circle.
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
          <!-- armature = reflected rotor + gearbox inertia (kg m^2); it keeps the stiff
               velocity servo from over-rotating the body in yaw ramps. -->
          <joint type="hinge" axis="0 1 0" armature="0.05" damping="0" frictionloss="0"/>
          <!-- Sphere of the wheel radius: one contact point below the axle. solref time
               constant 4 ms (2 timesteps): stiff contact, ~0.3 mm sinkage at 83 N. -->
          <geom type="sphere" size="0.1" friction="1 0.005 0.0001" solref="0.004 1"/>
        </default>
        <default class="caster">
          <!-- Frictionless ball: condim 1 and priority 2 (above the floor's 1), so the
               contact is frictionless whatever the floor's friction. -->
          <geom type="sphere" size="0.03" condim="1" priority="2" friction="0 0 0"/>
        </default>
      </default>
      <default class="wheel_motor">
        <!-- kv in N m s/rad, forcerange = motor torque limit (N m), ctrlrange = wheel speed
             limit (rad/s). Velocity servos need implicitfast (set in the scene). -->
        <velocity kv="30" forcerange="-20 20" ctrlrange="-25 25"/>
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
      <!-- 15 kg chassis; centre of mass 2 cm below the axle (battery mounted low), so the
           body hangs stably between the wheels instead of resting on a caster. Inertia of a
           0.42 x 0.31 x 0.18 m box about its centre. -->
      <inertial pos="0 0 -0.02" mass="15" diaginertia="0.161 0.261 0.340"/>
      <site name="reference" pos="0 0 0" size="0.01" group="4"/>
      <geom name="chassis_collision" class="chassis" size="0.21 0.155 0.09" pos="0 0 0.05"/>
      <geom name="chassis_visual" class="visual" size="0.21 0.155 0.09" pos="0 0 0.05"
        material="body_paint"/>
      <geom name="heading_visual" class="visual" size="0.06 0.03 0.005"
        pos="0.14 0 0.145" material="heading_mark"/>
      <geom name="front_caster" class="caster" pos="0.17 0 -0.065" material="caster_metal"/>
      <geom name="rear_caster" class="caster" pos="-0.17 0 -0.065" material="caster_metal"/>
      <body name="left_wheel" pos="0 0.2 0">
        <!-- 1 kg wheel: solid disc, I = m r^2 / 2 about the axle. -->
        <inertial pos="0 0 0" mass="1" diaginertia="0.0027 0.005 0.0027"/>
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_wheel_collision" class="wheel" material="tyre"/>
        <geom name="left_wheel_visual" class="wheel_visual" material="tyre"/>
        <geom name="left_hub_visual" class="visual" size="0.07 0.027 0.012"
          material="hub"/>
      </body>
      <body name="right_wheel" pos="0 -0.2 0">
        <inertial pos="0 0 0" mass="1" diaginertia="0.0027 0.005 0.0027"/>
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_wheel_collision" class="wheel" material="tyre"/>
        <geom name="right_wheel_visual" class="wheel_visual" material="tyre"/>
        <geom name="right_hub_visual" class="visual" size="0.07 0.027 0.012"
          material="hub"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="left_motor" class="wheel_motor" joint="left_wheel"/>
    <velocity name="right_motor" class="wheel_motor" joint="right_wheel"/>
  </actuator>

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
  </sensor>
</mujoco>
