"""The field: models/arena.xml with N + 1 robots attached and optional low-friction patches.

:class:`PursuitEvasionArena` is a composer arena. :func:`build_scene` returns the arena with
a pursuer and an evader attached as free bodies (one robot file, attached twice; a team of
N pursuers (issue 21) adds pursuer2 .. pursuerN after the evader, so a one-pursuer scene is
the one-on-one scene byte for byte), the floor's
friction set, low-friction patches added and, for pass-through runs, robot-robot contact
switched off. Units: SI (m, rad); friction coefficients are dimensionless.

Low-friction patches are flush with the floor (an oil film, a wet or icy stretch): their top
is the floor's plane z = 0. So that a wheel on a patch touches the patch only (the patch's
friction is then the contact's; the floor and patches have priority over the wheels), a scene
with patches collides with the floor through boxes that tile the plane around the patches
(:func:`floor_tiles`, top at z = 0) instead of the infinite plane, which is then only drawn.
A wheel crossing a patch edge touches both boxes, each with its share of the load, at the
same height: no step, no jolt. Patches may not overlap.

:func:`home_qpos` is the scene's ``home`` keyframe: every robot upright at its static
ride height (suspension at its preloaded equilibrium), pursuer at the origin, evader 1 m to
its left, pursuer i (i >= 2) (i - 1) m to its right, at rest.
"""

from __future__ import annotations

import numpy as np
from dm_control import composer

from pe_mujoco.engines.mujoco.robot import DiffDriveRobot
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.config import FrictionPatch  # noqa: F401 - re-exported: arena.FrictionPatch
from pe_mujoco.spec.robots import DEFAULT_ROBOT
from pe_mujoco.spec.robots import robot as robot_spec

#: Half thickness (m) of the patch and floor-tile boxes; their top is the floor plane z = 0.
TILE_HALF_THICKNESS_M = 0.05
#: Half extent (m) of the tiled floor (evasion runs end ~220 m apart; the plane is 300 m).
TILE_EXTENT_M = 1000.0
#: Home poses (x m, y m, yaw rad) of the scene's ``home`` keyframe (pursuers 2..N:
#: :func:`home_pose`).
HOME_POSES = {C.PURSUER: (0.0, 0.0, 0.0), C.EVADER: (0.0, 1.0, 0.0)}


def home_pose(name: str) -> tuple[float, float, float]:
    """Home pose (x m, y m, yaw rad) of the robot attached as ``name``: :data:`HOME_POSES`,
    pursuer i (i >= 2) at (0, -(i - 1)) m, 1 m apart (more than a chassis diagonal)."""
    if name in HOME_POSES:
        return HOME_POSES[name]
    return (0.0, -float(int(name[len(C.PURSUER) :]) - 1), 0.0)


def floor_tiles(patches, extent: float = TILE_EXTENT_M) -> list[tuple[float, float, float, float]]:
    """Axis-aligned rectangles (cx, cy, hx, hy) (m) that tile [-extent, extent]^2 minus the
    patches: the cells of the grid through every patch edge that no patch covers."""
    xs = sorted(
        {
            -extent,
            extent,
            *(p.center_xy[0] + s * p.half_size_xy[0] for p in patches for s in (-1, 1)),
        }
    )
    ys = sorted({-extent, extent, *(p.center_xy[1] + s * p.half_size_xy[1]
                                    for p in patches for s in (-1, 1))})  # fmt: skip
    tiles = []
    for x0, x1 in zip(xs[:-1], xs[1:], strict=True):
        for y0, y1 in zip(ys[:-1], ys[1:], strict=True):
            cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            covered = any(
                abs(cx - p.center_xy[0]) < p.half_size_xy[0]
                and abs(cy - p.center_xy[1]) < p.half_size_xy[1]
                for p in patches
            )
            if not covered:
                tiles.append((cx, cy, 0.5 * (x1 - x0), 0.5 * (y1 - y0)))
    return tiles


def check_patches(patches) -> None:
    """ValueError when two patches overlap (one floor point would have two frictions)."""
    for i, a in enumerate(patches):
        for j in range(i):
            b = patches[j]
            if all(
                abs(a.center_xy[k] - b.center_xy[k]) < a.half_size_xy[k] + b.half_size_xy[k]
                for k in (0, 1)
            ):
                raise ValueError(
                    f"mujoco.low_friction_patches: patches {j} and {i} overlap: allowed "
                    "disjoint rectangles (edges may touch)"
                )


class PursuitEvasionArena(composer.Arena):
    """models/arena.xml: floor, lights, an overview camera (fixed, on a mocap body)."""

    def _build(self, floor_friction: float = C.FLOOR_FRICTION, patches=(), name="pe_arena"):
        super()._build(name=name, xml_path=str(C.ARENA_XML))
        root = self._mjcf_root
        self._floor = root.find("geom", C.FLOOR_GEOM)
        self._floor.friction = (float(floor_friction), 0.005, 0.0001)
        self._patches = []
        self._tiles = []
        check_patches(patches)
        for i, patch in enumerate(patches):
            box = (*patch.center_xy, *patch.half_size_xy)
            geom = _ground_box(root, f"{C.PATCH_PREFIX}{i}", box, patch.friction,
                               material=C.PATCH_MATERIAL)  # fmt: skip
            self._patches.append(geom)
        if patches:
            # the plane is drawn only; the tiles around the patches are the floor's contact
            self._floor.contype = 0
            self._floor.conaffinity = 0
            for i, box in enumerate(floor_tiles(patches)):
                tile = _ground_box(root, f"{C.FLOOR_TILE_PREFIX}{i}", box,
                                   floor_friction, rgba=(0.0, 0.0, 0.0, 0.0), group=3)  # fmt: skip
                self._tiles.append(tile)

    @property
    def floor(self):
        return self._floor

    @property
    def patches(self):
        return tuple(self._patches)

    @property
    def floor_tiles(self):
        """Floor collision boxes around the patches (empty without patches)."""
        return tuple(self._tiles)


def _ground_box(root, name: str, box, friction: float, **look):
    """A floor collision box (class ``ground``), top flush with the floor plane: ``box`` =
    (centre x, centre y, half x, half y) in m, sliding friction ``friction``; ``look``: its
    material or colour and group."""
    cx, cy, hx, hy = box
    return root.worldbody.add(
        "geom", name=name, dclass="ground", type="box",
        size=(hx, hy, TILE_HALF_THICKNESS_M), pos=(cx, cy, -TILE_HALF_THICKNESS_M),
        friction=(float(friction), 0.005, 0.0001), **look,
    )  # fmt: skip


def build_scene(
    floor_friction: float = C.FLOOR_FRICTION,
    patches=(),
    pass_through: bool = False,
    motor_kv: float | None = None,
    torque_limit_nm: float | None = None,
    wheel_speed_limit_rad_s: float | None = None,
    history_samples: int = 1,
    robot: str = DEFAULT_ROBOT,
    n_pursuers: int = 1,
):
    """Arena with the robots attached as free bodies; returns (arena, {name: robot}), names
    in attachment order (pe_mujoco.spec.constants.scene_robots: pursuer, evader, then
    pursuer2 .. pursuerN for ``n_pursuers`` > 1).

    ``robot``: which robot every one is (a folder of models/, pe_mujoco.spec.robots).

    ``history_samples``: how many past physics steps the plausibility sensors keep in
    MuJoCo's sensor history (``nsample``); the episode loops set it to the physics steps per
    control step so that :class:`pe_mujoco.engines.mujoco.plausibility.PlausibilityMonitor` sees
    every step.

    ``pass_through`` removes chassis-chassis contact between the robots (they still touch
    the floor), so a law can be followed below the contact distance. ``motor_kv`` (N m s/rad),
    ``torque_limit_nm`` (N m) and ``wheel_speed_limit_rad_s`` (rad/s) override the actuator
    gain, forcerange and ctrlrange of every robot (None keeps the robot's robot.xml's).
    Pass-through removes the teammates' chassis contacts too.
    """
    arena = PursuitEvasionArena(floor_friction=floor_friction, patches=tuple(patches))
    robots = {}
    for name in C.scene_robots(n_pursuers):
        role = C.EVADER if name == C.EVADER else C.PURSUER
        entity = DiffDriveRobot(role=role, robot=robot, name=name)
        if pass_through:
            entity.chassis_geom.conaffinity = C.CHASSIS_CONAFFINITY_PASS_THROUGH
        for sensor_name in C.PLAUSIBILITY_SENSORS:
            sensor = entity.mjcf_model.find("sensor", sensor_name)
            sensor.nsample = int(history_samples)
            sensor.interp = "zoh"
        for act in entity.actuators:
            if motor_kv is not None:
                act.kv = float(motor_kv)
            if torque_limit_nm is not None:
                act.forcerange = (-float(torque_limit_nm), float(torque_limit_nm))
            if wheel_speed_limit_rad_s is not None:
                w = float(wheel_speed_limit_rad_s)
                act.ctrlrange = (-w, w)
        arena.add_free_entity(entity)
        robots[name] = entity
    add_wheel_ground_pairs(arena, robots)
    if n_pursuers > 1:
        # the one-on-one scene's dense constraint Jacobian for every team: MuJoCo's "auto"
        # turns sparse from 60 degrees of freedom on (4 pursuers), which is slower on these
        # block-diagonal scenes of a dozen dofs a robot (experiments/bench_team.py)
        arena.mjcf_model.option.jacobian = "dense"
    joints = len(robots[C.PURSUER].mjcf_model.find_all("joint"))  # besides the freejoint
    qpos = home_qpos(robot, joints, n_pursuers)
    arena.mjcf_model.keyframe.add("key", name=C.HOME_KEY, qpos=qpos)
    return arena, robots


#: Default class (models/arena.xml) of the wheel-ground contact pairs.
WHEEL_GROUND_CLASS = "wheel_ground"


def add_wheel_ground_pairs(arena: PursuitEvasionArena, robots: dict) -> None:
    """One explicit contact pair per driven wheel and floor collision geom (the plane, or the
    patches and floor tiles), class :data:`WHEEL_GROUND_CLASS`: the pair's friction rows
    have their own time constant (``solreffriction``, models/arena.xml); its sliding
    friction (both tangent directions) is that of the floor geom it pairs with."""
    ground = (*arena.patches, *arena.floor_tiles) if arena.patches else (arena.floor,)
    for entity in robots.values():  # attachment order
        for wheel in entity.wheel_geoms:
            for g in ground:
                mu = float(g.friction[0])
                arena.mjcf_model.contact.add(
                    "pair",
                    dclass=WHEEL_GROUND_CLASS,
                    geom1=g,
                    geom2=wheel,
                    friction=(mu, mu, 0.005, 0.0001, 0.0001),
                )


def home_qpos(robot: str, joints_per_robot: int, n_pursuers: int = 1) -> list[float]:
    """qpos of the scene's ``home`` keyframe (attachment order: pursuer, evader, pursuer2 ..
    pursuerN; per robot the freejoint (x, y, z, qw, qx, qy, qz), then its other joints:
    suspension, wheels and any caster mounts, one qpos each, all 0 at the static ride
    height), at the ``robot``'s settled axle height; ``joints_per_robot``: joints besides the
    freejoint."""
    z = robot_spec(robot).settled_axle_height_m
    n = int(joints_per_robot)
    q = []
    for name in C.scene_robots(n_pursuers):
        x, y, yaw = home_pose(name)
        q += [x, y, z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        q += [0.0] * n
    return q
