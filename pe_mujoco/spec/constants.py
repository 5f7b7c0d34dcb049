"""MJCF names of pe-mujoco, in one place, and the bounds of the scene's options.

Every name that Python code looks up in a robot's models/NAME/robot.xml or in
models/arena.xml is defined here (every robot uses the same names; tests/test_models.py checks
each). Names inside an attached robot are prefixed by dm_control.mjcf with the attachment's
model name: ``"pursuer/left_wheel"``; :func:`scoped` builds those full names. A robot's own
numbers (radius, track, mass, limits, calibration) are read from its files by
:mod:`pe_mujoco.spec.robots`.

Units: SI (m, kg, s, rad, N m).
"""

from __future__ import annotations

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
ARENA_XML = MODELS_DIR / "arena.xml"

# --- robot roles (attachment prefixes) and colours (the paper's: pursuer blue, evader red)
PURSUER = "pursuer"
EVADER = "evader"
ROLES = (PURSUER, EVADER)
#: RGBA of each robot's body paint; blue and red of the paper's figures (myblue, myred).
ROLE_RGBA = {PURSUER: (0.0, 0.32, 0.7, 1.0), EVADER: (0.7, 0.1, 0.16, 1.0)}
#: RGBA of pursuers 1..8 of a team (issue 21): pursuer 1 the paper's blue, the others cool
#: colours apart from it and from the evader's red (teal, violet, green, slate, cyan,
#: indigo, olive).
PURSUER_RGBA = (
    ROLE_RGBA[PURSUER],
    (0.0, 0.55, 0.55, 1.0),
    (0.45, 0.2, 0.7, 1.0),
    (0.1, 0.5, 0.15, 1.0),
    (0.35, 0.4, 0.5, 1.0),
    (0.0, 0.7, 0.9, 1.0),
    (0.2, 0.1, 0.45, 1.0),
    (0.45, 0.5, 0.1, 1.0),
)


def pursuer_name(i: int) -> str:
    """Attachment name of pursuer i (0-based) of a team: ``"pursuer"`` for i = 0 (the
    one-on-one scene's name), ``"pursuer2"`` ... ``"pursuer8"`` after it (the spelling of
    pe_mujoco.spec.trajectory.pursuer_key)."""
    return PURSUER if i == 0 else f"{PURSUER}{i + 1}"


def scene_robots(n_pursuers: int = 1) -> tuple[str, ...]:
    """Attachment names of a scene with ``n_pursuers`` pursuers, in attachment order (the
    order of qpos, qvel, ctrl): pursuer, evader, then pursuer2 .. pursuerN, so a one-pursuer
    scene is the one-on-one scene."""
    return (PURSUER, EVADER, *(pursuer_name(i) for i in range(1, int(n_pursuers))))


def robot_rgba(name: str) -> tuple[float, float, float, float]:
    """Body paint of the robot attached as ``name`` (:func:`scene_robots`)."""
    if name == EVADER:
        return ROLE_RGBA[EVADER]
    i = 0 if name == PURSUER else int(name[len(PURSUER) :]) - 1
    return PURSUER_RGBA[i]


# --- names inside every robot's models/NAME/robot.xml (unprefixed)
CHASSIS_BODY = "chassis"
REFERENCE_SITE = "reference"  # axle midpoint: the unicycle point
CHASSIS_GEOM = "chassis_collision"
LEFT_WHEEL_BODY = "left_wheel"
RIGHT_WHEEL_BODY = "right_wheel"
LEFT_WHEEL_JOINT = "left_wheel"
RIGHT_WHEEL_JOINT = "right_wheel"
WHEEL_JOINTS = (LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT)
SUSPENSION_JOINTS = ("left_suspension", "right_suspension")  # slide, m (q > 0: wheel up)
LEFT_WHEEL_GEOM = "left_wheel_collision"
RIGHT_WHEEL_GEOM = "right_wheel_collision"
WHEEL_GEOMS = (LEFT_WHEEL_GEOM, RIGHT_WHEEL_GEOM)
CASTER_GEOMS = ("front_caster", "rear_caster")
BODY_MATERIAL = "body_paint"
LEFT_MOTOR = "left_motor"
RIGHT_MOTOR = "right_motor"
MOTORS = (LEFT_MOTOR, RIGHT_MOTOR)  # order = (left, right) everywhere

# sensors
POSITION_WORLD_SENSOR = "position_world"  # framepos (m)
ORIENTATION_WORLD_SENSOR = "orientation_world"  # framequat (w, x, y, z)
LINVEL_BODY_SENSOR = "linvel_body"  # velocimeter (m/s, chassis frame)
ANGVEL_BODY_SENSOR = "angvel_body"  # gyro (rad/s, chassis frame)
WHEEL_SPEED_SENSORS = ("left_wheel_speed", "right_wheel_speed")  # rad/s
# plausibility sensors (pe_mujoco/engines/mujoco/plausibility.py), read through their history
# buffers
WHEEL_LOAD_SENSORS = ("left_wheel_load", "right_wheel_load")  # touch, N
CASTER_LOAD_SENSORS = ("front_caster_load", "rear_caster_load")  # touch, N
WHEEL_LINVEL_SENSORS = ("left_wheel_linvel", "right_wheel_linvel")  # world frame, m/s
WHEEL_ANGVEL_SENSORS = ("left_wheel_angvel", "right_wheel_angvel")  # world frame, rad/s
PLAUSIBILITY_SENSORS = (
    WHEEL_LOAD_SENSORS + CASTER_LOAD_SENSORS + WHEEL_LINVEL_SENSORS + WHEEL_ANGVEL_SENSORS
)

# --- names inside models/arena.xml
FLOOR_GEOM = "floor"
CAMERA_TARGET_BODY = "camera_target"
OVERVIEW_CAMERA = "overview"
PATCH_PREFIX = "low_friction_patch_"
FLOOR_TILE_PREFIX = "floor_tile_"  # floor collision boxes around patches (arena.floor_tiles)
HOME_KEY = "home"  # the scene's keyframe: both robots at rest at their ride height
PATCH_MATERIAL = "low_friction"

# --- collision bitmasks (see the robots' robot.xml, models/arena.xml)
CHASSIS_CONAFFINITY_PASS_THROUGH = 1

# --- bounds of the motor options, the physics step and the floor (robots: spec.robots)
#: Upper bounds of the motor options (MujocoConfig validates them; models/README.md): 4 times
#: the nominal wheel speed limit (10 m/s), 10 times the torque limit (12 times what a tyre
#: transmits at mu = 1), 40 times the servo gain.
MAX_WHEEL_SPEED_RAD_S = 100.0
MAX_TORQUE_NM = 100.0
MAX_MOTOR_KV = 1000.0
TIMESTEP_S = 0.002
#: Tyre (pe_mujoco.engines.mujoco.tyre): contact-point slip speed (m/s) above which the
#: wheel-ground friction rows' damping demand B_f s stops growing (models/README.md, "Tyre").
TYRE_SATURATION_SLIP_M_S = 0.1
FLOOR_FRICTION = 1.0


def scoped(role: str, name: str) -> str:
    """Full MJCF name of element ``name`` of the robot attached as ``role``."""
    return f"{role}/{name}"
