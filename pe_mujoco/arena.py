"""The field: models/arena.xml with two robots attached and optional low-friction patches.

:class:`PursuitEvasionArena` is a composer arena. :func:`build_scene` returns the arena with
a pursuer and an evader attached as free bodies (one robot file, attached twice), the floor's
friction set, low-friction patches added and, for pass-through runs, robot-robot contact
switched off. Units: SI (m, rad); friction coefficients are dimensionless.

Low-friction patches are 4 mm thick boxes whose top lies 2 mm above the floor (a mat, an
ice sheet): a wheel on a patch then touches the patch only, never the floor through it, so
the patch's friction is the contact's (the floor and patches have priority over the wheels).
"""

from __future__ import annotations

import numpy as np
from dm_control import composer

from pe_mujoco import constants as C
from pe_mujoco.config import FrictionPatch  # noqa: F401 - re-exported: arena.FrictionPatch
from pe_mujoco.robot import DiffDriveRobot

#: Height (m) of a patch's top surface above the floor.
PATCH_TOP_M = 0.002
PATCH_HALF_THICKNESS_M = 0.002


class PursuitEvasionArena(composer.Arena):
    """models/arena.xml: floor, lights, an overview camera that follows both robots."""

    def _build(self, floor_friction: float = C.FLOOR_FRICTION, patches=(), name="pe_arena"):
        super()._build(name=name, xml_path=str(C.ARENA_XML))
        root = self._mjcf_root
        self._floor = root.find("geom", C.FLOOR_GEOM)
        self._floor.friction = (float(floor_friction), 0.005, 0.0001)
        self._camera_target = root.find("body", C.CAMERA_TARGET_BODY)
        self._camera = root.find("camera", C.OVERVIEW_CAMERA)
        self._camera_offset = np.array(self._camera.pos, dtype=float)
        self._patches = []
        for i, patch in enumerate(patches):
            cx, cy = patch.center_xy
            hx, hy = patch.half_size_xy
            geom = root.worldbody.add(
                "geom",
                name=f"{C.PATCH_PREFIX}{i}",
                dclass="ground",
                type="box",
                size=(hx, hy, PATCH_HALF_THICKNESS_M),
                pos=(cx, cy, PATCH_TOP_M - PATCH_HALF_THICKNESS_M),
                friction=(float(patch.friction), 0.005, 0.0001),
                material=C.PATCH_MATERIAL,
            )
            self._patches.append(geom)

    @property
    def floor(self):
        return self._floor

    @property
    def patches(self):
        return tuple(self._patches)

    def update_camera(self, physics, pursuer_xy, evader_xy) -> None:
        """Centre the overview camera on the robots' midpoint, zoomed to their separation."""
        p = np.asarray(pursuer_xy, dtype=float)
        e = np.asarray(evader_xy, dtype=float)
        mid = 0.5 * (p + e)
        sep = float(np.hypot(*(p - e)))
        physics.bind(self._camera_target).mocap_pos = (mid[0], mid[1], 0.0)
        scale = max(0.4, 0.9 * sep / np.hypot(*self._camera_offset[1:]) + 0.25)
        physics.bind(self._camera).pos = self._camera_offset * scale


def build_scene(
    floor_friction: float = C.FLOOR_FRICTION,
    patches=(),
    pass_through: bool = False,
    motor_kv: float | None = None,
    torque_limit_nm: float | None = None,
    wheel_speed_limit_rad_s: float | None = None,
):
    """Arena with both robots attached as free bodies; returns (arena, {role: robot}).

    ``pass_through`` removes chassis-chassis contact between the robots (they still touch
    the floor), so a law can be followed below the contact distance. ``motor_kv`` (N m s/rad),
    ``torque_limit_nm`` (N m) and ``wheel_speed_limit_rad_s`` (rad/s) override the actuator
    gain, forcerange and ctrlrange of both robots (None keeps models/robot.xml's).
    """
    arena = PursuitEvasionArena(floor_friction=floor_friction, patches=tuple(patches))
    robots = {}
    for role in C.ROLES:
        robot = DiffDriveRobot(role=role)
        if pass_through:
            robot.chassis_geom.conaffinity = C.CHASSIS_CONAFFINITY_PASS_THROUGH
        for act in robot.actuators:
            if motor_kv is not None:
                act.kv = float(motor_kv)
            if torque_limit_nm is not None:
                act.forcerange = (-float(torque_limit_nm), float(torque_limit_nm))
            if wheel_speed_limit_rad_s is not None:
                w = float(wheel_speed_limit_rad_s)
                act.ctrlrange = (-w, w)
        arena.add_free_entity(robot)
        robots[role] = robot
    return arena, robots
