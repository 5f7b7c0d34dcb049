"""The differential-drive robot as a dm_control composer entity.

:class:`DiffDriveRobot` loads a robot's MJCF (models/NAME/robot.xml, pe_mujoco.spec.robots)
once per attached robot ("pursuer", "evader", and for a team "pursuer2" ... "pursuer8":
pe_mujoco.spec.constants.scene_robots) and paints it in that robot's colour; the arena
attaches N + 1 of them. Its accessors read a
dm_control ``Physics`` (composer's) by the robot's own MJCF elements:

- :meth:`pose_world`: planar pose (x m, y m, yaw rad) of the axle midpoint in the world
  frame; yaw in (-pi, pi] (unwrapping across calls is the caller's job).
- :meth:`velocity_body`: (forward m/s, lateral m/s, yaw rate rad/s) in the chassis frame;
  the lateral speed is the slip a rolling wheel pair should not have.
- :meth:`wheel_speed_rad_s`, :meth:`wheel_angle_rad`, :meth:`wheel_torque_nm`: (left, right).

The fast episode loop does not use these (named lookups per call); it uses
:class:`pe_mujoco.engines.mujoco.physics.ScenePhysics`, which caches index arrays.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import composer, mjcf

from pe_mujoco.spec import constants as C
from pe_mujoco.spec.robots import DEFAULT_ROBOT
from pe_mujoco.spec.robots import robot as robot_spec


def yaw_from_quat(quat) -> float:
    """Yaw (rad, in (-pi, pi]) of a unit quaternion (w, x, y, z): rotation about world z."""
    w, x, y, z = (float(q) for q in quat)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def roll_pitch_from_quat(quat) -> tuple[float, float]:
    """(roll, pitch) in rad of a unit quaternion (w, x, y, z), ZYX Euler convention."""
    w, x, y, z = (float(q) for q in quat)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return float(roll), float(pitch)


class DiffDriveRobot(composer.Entity):
    """One differential-drive robot (models/NAME/robot.xml) attached as ``role`` ("pursuer"
    or "evader") under the name ``name`` (default the role; a team's further pursuers are
    "pursuer2" ... "pursuer8"), painted ``rgba`` (default the name's colour,
    pe_mujoco.spec.constants.robot_rgba)."""

    def _build(self, role: str = C.PURSUER, rgba=None, robot: str = DEFAULT_ROBOT, name=None):
        if role not in C.ROLES:
            raise ValueError(f"role must be one of {C.ROLES}, got {role!r}")
        name = role if name is None else str(name)
        if not name.startswith(role):
            raise ValueError(f"robot name {name!r} does not belong to role {role!r}")
        self._role = role
        self._name = name
        self._mjcf_root = mjcf.from_path(str(robot_spec(robot).mjcf))
        self._mjcf_root.model = name  # attachment prefix: "pursuer/...", "pursuer2/..."
        # robot.xml's own ``home`` key is for the file alone (no freejoint); the scene has
        # one ``home`` key for every robot (pe_mujoco.engines.mujoco.arena.home_qpos).
        for key in self._mjcf_root.find_all("key"):
            key.remove()
        paint = self._mjcf_root.find("material", C.BODY_MATERIAL)
        paint.rgba = C.robot_rgba(name) if rgba is None else rgba
        find = self._mjcf_root.find
        self._chassis = find("body", C.CHASSIS_BODY)
        self._reference = find("site", C.REFERENCE_SITE)
        self._wheel_joints = [find("joint", n) for n in C.WHEEL_JOINTS]
        self._motors = [find("actuator", n) for n in C.MOTORS]
        self._chassis_geom = find("geom", C.CHASSIS_GEOM)
        self._wheel_geoms = [find("geom", n) for n in C.WHEEL_GEOMS]
        self._caster_geoms = [find("geom", n) for n in C.CASTER_GEOMS]

    @property
    def mjcf_model(self):
        return self._mjcf_root

    @property
    def role(self) -> str:
        return self._role

    @property
    def name(self) -> str:
        """The attachment name (the prefix of its elements' names)."""
        return self._name

    @property
    def chassis(self):
        return self._chassis

    @property
    def chassis_geom(self):
        return self._chassis_geom

    @property
    def wheel_geoms(self):
        return self._wheel_geoms

    @property
    def wheel_joints(self):
        return self._wheel_joints

    @property
    def actuators(self):
        return self._motors

    # --- accessors on a dm_control Physics
    def pose_world(self, physics) -> np.ndarray:
        """(x m, y m, yaw rad) of the axle midpoint in the world frame."""
        pos = physics.bind(self._reference).xpos
        xmat = physics.bind(self._reference).xmat
        yaw = np.arctan2(xmat[3], xmat[0])
        return np.array([pos[0], pos[1], yaw])

    def velocity_body(self, physics) -> np.ndarray:
        """(forward m/s, lateral m/s, yaw rate rad/s) of the chassis in its own frame."""
        vel = np.zeros(6)  # (angular, linear) in the site's own frame
        site_id = physics.bind(self._reference).element_id
        mujoco.mj_objectVelocity(
            physics.model.ptr, physics.data.ptr, mujoco.mjtObj.mjOBJ_SITE, site_id, vel, 1
        )
        return np.array([vel[3], vel[4], vel[2]])

    def wheel_speed_rad_s(self, physics) -> np.ndarray:
        """(left, right) wheel joint speeds (rad/s), positive rolls forward."""
        return np.array(physics.bind(self._wheel_joints).qvel, dtype=float)

    def wheel_angle_rad(self, physics) -> np.ndarray:
        """(left, right) wheel encoder angles (rad)."""
        return np.array(physics.bind(self._wheel_joints).qpos, dtype=float)

    def wheel_torque_nm(self, physics) -> np.ndarray:
        """(left, right) motor torques (N m) applied in the last step."""
        return np.array(physics.bind(self._motors).force, dtype=float)

    def set_wheel_speed_command(self, physics, w_left: float, w_right: float) -> None:
        """Velocity servo set points (rad/s)."""
        physics.bind(self._motors).ctrl = (w_left, w_right)
