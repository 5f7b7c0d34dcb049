"""MJCF names and model numbers of pe-mujoco, in one place.

Every name that Python code looks up in models/robot.xml or models/arena.xml is defined here.
Names inside an attached robot are prefixed by dm_control.mjcf with the attachment's model
name: ``"pursuer/left_wheel"``; :func:`scoped` builds those full names.

Units: SI (m, kg, s, rad, N m). The geometric numbers repeat models/robot.xml and are checked
against the compiled model by tests/test_models.py.
"""

from __future__ import annotations

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
ROBOT_XML = MODELS_DIR / "robot.xml"
ARENA_XML = MODELS_DIR / "arena.xml"

# --- robot roles (attachment prefixes) and colours (the paper's: pursuer blue, evader red)
PURSUER = "pursuer"
EVADER = "evader"
ROLES = (PURSUER, EVADER)
#: RGBA of each robot's body paint; blue and red of the paper's figures (myblue, myred).
ROLE_RGBA = {PURSUER: (0.0, 0.32, 0.7, 1.0), EVADER: (0.7, 0.1, 0.16, 1.0)}

# --- names inside models/robot.xml (unprefixed)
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

# --- collision bitmasks (see models/robot.xml, models/arena.xml)
CHASSIS_CONAFFINITY_PASS_THROUGH = 1

# --- model numbers (must match models/robot.xml; tests check them)
WHEEL_RADIUS_M = 0.1
TRACK_M = 0.4
ROBOT_MASS_KG = 17.0
WHEEL_SPEED_LIMIT_RAD_S = 25.0  # actuator ctrlrange
MOTOR_TORQUE_LIMIT_NM = 10.0  # actuator forcerange
MOTOR_KV = 25.0  # N m s / rad
#: Upper bounds of the motor options (MujocoConfig validates them; models/README.md): 4 times
#: the nominal wheel speed limit (10 m/s), 10 times the torque limit (12 times what a tyre
#: transmits at mu = 1), 40 times the servo gain.
MAX_WHEEL_SPEED_RAD_S = 100.0
MAX_TORQUE_NM = 100.0
MAX_MOTOR_KV = 1000.0
TIMESTEP_S = 0.002
FLOOR_FRICTION = 1.0
#: Settled axle height (m) under the robot's own weight at the default contact solref.
#: The wheel's rolling radius lies between this and WHEEL_RADIUS_M; see models/README.md.
#: Measured by tests/test_wheel_physics.py::test_rolling_radius_calibration.
ROLLING_RADIUS_M = 0.099718
#: Chassis half extents (m) and the centre distance (m) below which two chassis may touch.
CHASSIS_HALF_EXTENTS_M = (0.21, 0.155, 0.09)
CONTACT_DISTANCE_M = 2.0 * (0.21**2 + 0.155**2) ** 0.5


def scoped(role: str, name: str) -> str:
    """Full MJCF name of element ``name`` of the robot attached as ``role``."""
    return f"{role}/{name}"


#: Axle height (m) of a robot at rest on the floor (sinkage of the stiff wheel contact).
SETTLED_AXLE_HEIGHT_M = 0.099431
