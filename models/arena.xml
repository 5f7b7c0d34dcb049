<!--
  pe_arena: flat field for the pursuit/evasion study. pe_mujoco/engines/mujoco/arena.py
  attaches the scenario's robot (models/NAME/robot.xml) twice (prefixes "pursuer/" and
  "evader/") and adds optional low-friction patches.

  Units: SI (m, kg, s, rad). Angles in radians.

  Solver: timestep 2 ms, implicitfast (velocity servos add joint damping kv that explicit
  Euler integrates unstably at this step), elliptic friction cones (isotropic sliding friction,
  so a wheel's lateral grip does not depend on its heading as a pyramidal cone's would).

  Floor: an infinite plane (collision ignores plane size; the size only sets the drawn grid).
  contype 1 / conaffinity 2 pairs it with every robot geom (contype 2 / conaffinity 1) and
  never with itself. priority 1 makes the floor's friction and solref the contact's, so one
  number (floor friction) sets the wheel grip. Friction 1.0: rubber tyre on dry concrete or
  asphalt (0.8-1.0). condim 3: sliding friction only; the torsional and rolling terms of
  condim 6 would resist turning on the spot and bend circles.
-->
<mujoco model="pe_arena">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="30"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="-90" elevation="-60" offwidth="1280" offheight="720"/>
    <map znear="0.01" zfar="500"/>
    <quality shadowsize="4096"/>
  </visual>

  <default>
    <default class="ground">
      <geom type="plane" contype="1" conaffinity="2" condim="3" priority="1"
        friction="1 0.005 0.0001" solref="0.004 1" solimp="0 0.95 0.001 0.5 2"/>
    </default>
    <!-- Wheel-ground contact: one explicit <pair> per wheel and floor geom (added by
         pe_mujoco/engines/mujoco/arena.py; the wheels have no contype/conaffinity). A pair
         is the only place MuJoCo 4.2 takes solreffriction (geoms and geom defaults refuse
         it), so the friction rows' time constant is a knob of its own. Its damping
         B_f = 2 / (0.95 tc) sets two things in opposite ways (models/README.md, "Friction
         rows' time constant"): the separating acceleration mu B_f v_slip a sliding wheel
         meets when it re-grips (the patch-edge spike) and the soft friction's creep
         a / B_f in a turn (nominal fidelity). Measured, 4 ms (B_f 526 1/s) is the only
         value that keeps evasion-case2's paths within 0.1 m; 8 ms halves the spike but
         moves them 0.6 m. This is the value at rest: the tyre
         (pe_mujoco/engines/mujoco/tyre.py) raises each wheel's to 4 ms x slip / 0.1 m/s
         while it slides faster than 0.1 m/s, so the damping demand saturates with slip
         speed (models/README.md, "Tyre"). Normal rows as the floor's. The pair's sliding
         friction is the floor geom's it pairs with. -->
    <default class="wheel_ground">
      <pair condim="3" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"
        solimp="0 0.95 0.001 0.5 2" solreffriction="0.004 1"/>
    </default>
  </default>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0"
      width="512" height="3072"/>
    <texture name="grid" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
    <material name="low_friction" rgba="0.6 0.85 0.95 0.8"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 30" dir="0 0 -1" directional="true" diffuse="0.7 0.7 0.7"
      castshadow="false"/>
    <light name="spot" pos="0 -10 20" dir="0 0.5 -1" diffuse="0.3 0.3 0.3"/>
    <!-- A plane collides everywhere; size only sets what is drawn (evasion runs end ~220 m apart). -->
    <geom name="floor" class="ground" size="300 300 0.05" material="grid"/>
    <!-- Overview camera on a mocap body that pe_mujoco.arena moves to the robots' midpoint;
         the camera offset is rescaled with their separation so both stay in view. -->
    <body name="camera_target" mocap="true" pos="0 0 0">
      <camera name="overview" mode="fixed" pos="0 -12 16" xyaxes="1 0 0 0 0.8 0.6"/>
    </body>
    <camera name="top" pos="0 0 60" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
</mujoco>
