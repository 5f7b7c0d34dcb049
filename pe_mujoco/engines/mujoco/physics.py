"""The one class that owns a compiled pursuit/evasion scene's MjModel and MjData.

:class:`ScenePhysics` caches every index it needs at construction (qpos/qvel addresses of
each robot's freejoint and wheels, actuator and geom ids), so its accessors do no name
lookups and the episode loop allocates nothing per step. Named one-line accessors carry
their frame and unit: ``pursuer_pose()``, ``pose_world(role)``, ``velocity_body(role)``,
``wheel_speed_rad_s(role)``.

Conventions and units: poses are (x m, y m, yaw rad) of the axle midpoint in the world frame,
yaw in (-pi, pi] (unwrap across calls in the caller). Body-frame velocity is (forward m/s,
lateral m/s, yaw rate rad/s); lateral is the sideways slip of the axle midpoint. Wheel
quantities are (left, right): speeds in rad/s, angles in rad, torques in N m.

State is read from qpos/qvel, i.e. the state after the last mj_step (sensordata is computed
inside mj_step before integration, so it lags qpos by one physics step).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from controllers.wheels import saturate_wheels
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.robots import RobotSpec
from pe_mujoco.spec.robots import robot as default_robot


def planar_start(
    pose,
    v: float = 0.0,
    omega: float = 0.0,
    *,
    w_max: float,
    policy: str = "scale",
    robot: RobotSpec | None = None,
    rolling_radius: float | None = None,
    track: float | None = None,
    axle_height: float | None = None,
) -> tuple[list[float], list[float], tuple[float, float]]:
    """The start state of one robot, the rule both episode loops use.

    Pose (x m, y m, yaw rad), upright at the static ride height (``axle_height``, default the
    ``robot``'s settled axle height: suspension at its preloaded equilibrium), rolling at
    (v m/s, omega rad/s). The rolling wheel speeds (v -+ omega b/2)/r are first brought
    within the wheel-speed limit ``w_max`` (rad/s) by the wheel layer's saturation
    ``policy`` (controllers.wheels.saturate_wheels), and the body moves at the speed those
    wheels roll it: a start above the limit would otherwise have the servos brake the
    wheels at full torque at t = 0.

    Returns (freejoint qpos (x, y, z, qw, qx, qy, qz), freejoint qvel (vx, vy, vz world;
    wx, wy, wz body), (w_left, w_right) rad/s).
    """
    rs = robot or default_robot()
    rolling_radius = rs.rolling_radius_m if rolling_radius is None else rolling_radius
    track = rs.track_m if track is None else track
    x, y, yaw = (float(p) for p in pose)
    z = rs.settled_axle_height_m if axle_height is None else float(axle_height)
    half = 0.5 * track * omega
    wl, wr = (v - half) / rolling_radius, (v + half) / rolling_radius
    if math.isfinite(wl) and math.isfinite(wr):  # a NaN start is left to diverge visibly
        wl, wr, _ = saturate_wheels(wl, wr, w_max, policy)
    v_roll = 0.5 * rolling_radius * (wl + wr)
    w_roll = rolling_radius * (wr - wl) / track
    qpos = [x, y, z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    qvel = [v_roll * math.cos(yaw), v_roll * math.sin(yaw), 0.0, 0.0, 0.0, w_roll]
    return qpos, qvel, (wl, wr)


def floor_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the geoms that carry the floor's friction: the plane and, in a scene with
    low-friction patches, the floor tiles around them
    (pe_mujoco.engines.mujoco.arena.floor_tiles)."""
    ids = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name == C.FLOOR_GEOM or name.startswith(C.FLOOR_TILE_PREFIX):
            ids.append(g)
    return np.array(ids, dtype=np.intp)


def ground_pair_sources(model: mujoco.MjModel) -> list[tuple[int, int]]:
    """(pair id, source) of every wheel-ground contact pair
    (pe_mujoco.engines.mujoco.arena.add_wheel_ground_pairs): source -1 for a pair with the
    floor (plane or floor tile), j for one with low-friction patch j. The pair's friction
    is the contact's, so a run that changes floor or patch friction sets ``pair_friction``
    of these pairs."""
    floors = set(floor_geom_ids(model).tolist())
    out = []
    for p in range(model.npair):
        g = int(model.pair_geom1[p])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if g in floors:
            out.append((p, -1))
        elif name.startswith(C.PATCH_PREFIX):
            out.append((p, int(name[len(C.PATCH_PREFIX) :])))
    return out


def caster_static_load(model: mujoco.MjModel, role: str = C.PURSUER) -> float:
    """What one caster of ``role`` carries at the static ride height (N): its mount's spring
    preload k (0 - springref) plus the ball's weight (the robot's robot.xml, class caster_mount);
    0 for a caster fixed to the chassis. The driven wheels carry the rest of the weight."""
    g = float(np.linalg.norm(model.opt.gravity))
    out = []
    for name in C.CASTER_GEOMS:
        body = int(model.geom_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM,
                                                       C.scoped(role, name))])  # fmt: skip
        j = int(model.body_jntadr[body])
        if int(model.body_jntnum[body]) != 1 or model.jnt_type[j] != mujoco.mjtJoint.mjJNT_SLIDE:
            out.append(0.0)
            continue
        spring = float(model.jnt_stiffness[j]) * -float(model.qpos_spring[model.jnt_qposadr[j]])
        out.append(spring + float(model.body_mass[body]) * g)
    return float(np.mean(out))


def robot_geometry(
    model: mujoco.MjModel, robot: RobotSpec | None = None, role: str = C.PURSUER
) -> dict[str, float]:
    """The robot's load-transfer geometry (m) in ``model`` at its ``home`` ride height:
    centre-of-mass height above the floor, caster distance from the axle, track, rolling
    radius; its weight (N) and the share of it one caster carries at rest. ``robot``: the
    scene's robot (its rolling radius; default the default robot)."""
    d = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, C.HOME_KEY)
    if key >= 0:
        mujoco.mj_resetDataKeyframe(model, d, key)
    mujoco.mj_forward(model, d)

    def gid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, C.scoped(role, name))

    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.scoped(role, C.CHASSIS_BODY))
    frame = int(model.body_parentid[chassis])
    wheels = [d.geom_xpos[gid(n)] for n in C.WHEEL_GEOMS]
    axle = 0.5 * (wheels[0] + wheels[1])
    floor = axle[2] - (robot or default_robot()).rolling_radius_m  # the contact points' height
    arm = np.mean([np.hypot(*(d.geom_xpos[gid(n)] - axle)[:2]) for n in C.CASTER_GEOMS])
    weight = float(model.body_subtreemass[frame]) * float(np.linalg.norm(model.opt.gravity))
    return {
        "weight_n": weight,
        "wheel_radius_m": float(axle[2] - floor),
        "com_height_m": float(d.subtree_com[frame][2] - floor),
        "caster_arm_m": float(arm),
        "track_m": float(np.hypot(*(wheels[0] - wheels[1])[:2])),
        "caster_static_fraction": caster_static_load(model, role) / weight,
    }


class _RobotIndex:
    """Cached addresses of one attached robot in a compiled model."""

    def __init__(self, model: mujoco.MjModel, role: str) -> None:
        def obj_id(kind, name):
            i = mujoco.mj_name2id(model, kind, C.scoped(role, name))
            if i < 0:
                raise KeyError(f"no {kind} named {C.scoped(role, name)!r}")
            return i

        self.role = role
        self.body = obj_id(mujoco.mjtObj.mjOBJ_BODY, C.CHASSIS_BODY)
        # The freejoint sits on the attachment frame, the chassis's parent, whose frame
        # coincides with the chassis's (identity attachment).
        self.frame_body = int(model.body_parentid[self.body])
        free = int(model.body_jntadr[self.frame_body])
        if free < 0 or model.jnt_type[free] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"{role} attachment frame has no freejoint")
        self.qpos = int(model.jnt_qposadr[free])  # x y z qw qx qy qz
        self.qvel = int(model.jnt_dofadr[free])  # vx vy vz (world), wx wy wz (local)
        wheels = [obj_id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in C.WHEEL_JOINTS]
        self.wheel_qpos = np.array([model.jnt_qposadr[j] for j in wheels], dtype=np.intp)
        self.wheel_qvel = np.array([model.jnt_dofadr[j] for j in wheels], dtype=np.intp)
        susp = [obj_id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in C.SUSPENSION_JOINTS]
        self.suspension_qpos = np.array([model.jnt_qposadr[j] for j in susp], dtype=np.intp)
        self.suspension_qvel = np.array([model.jnt_dofadr[j] for j in susp], dtype=np.intp)
        self.actuators = np.array(
            [obj_id(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in C.MOTORS], dtype=np.intp
        )
        self.chassis_geom = obj_id(mujoco.mjtObj.mjOBJ_GEOM, C.CHASSIS_GEOM)
        self.wheel_geoms = np.array(
            [obj_id(mujoco.mjtObj.mjOBJ_GEOM, n) for n in C.WHEEL_GEOMS], dtype=np.intp
        )
        self.caster_geoms = np.array(
            [obj_id(mujoco.mjtObj.mjOBJ_GEOM, n) for n in C.CASTER_GEOMS], dtype=np.intp
        )
        # contiguous slices (the wheel addresses are consecutive in this model)
        self.ctrl_slice = slice(int(self.actuators[0]), int(self.actuators[-1]) + 1)
        assert self.actuators[1] == self.actuators[0] + 1


def scene_robot_names(model: mujoco.MjModel) -> tuple[str, ...]:
    """Attachment names of the robots of a compiled scene, in attachment order
    (pe_mujoco.spec.constants.scene_robots): pursuer, evader, then pursuer2 .. pursuerN."""
    n = 1
    while (
        n < 8
        and mujoco.mj_name2id(
            model, mujoco.mjtObj.mjOBJ_BODY, C.scoped(C.pursuer_name(n), C.CHASSIS_BODY)
        )
        >= 0
    ):
        n += 1
    return C.scene_robots(n)


class ScenePhysics:
    """MjModel/MjData of a scene with a pursuer (or a team of N) and an evader, with cached
    accessors. ``robots`` maps every attachment name (:func:`scene_robot_names`) to its
    cached addresses; ``pursuers`` lists the team's, pursuer 1 first.

    Args:
        model, data: the compiled scene (e.g. ``physics.model.ptr``, ``physics.data.ptr`` of
            a dm_control Physics built by :func:`pe_mujoco.engines.mujoco.arena.build_scene`).
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, robot: RobotSpec | None = None
    ) -> None:
        self.model = model
        self.data = data
        #: the scene's robot (both roles): its rolling radius, track and ride height
        self.robot_spec = robot or default_robot()
        names = scene_robot_names(model)
        self.robots = {name: _RobotIndex(model, name) for name in names}
        self.pursuer = self.robots[C.PURSUER]
        self.evader = self.robots[C.EVADER]
        #: the team's pursuers (pursuer 1 first); one for a one-on-one scene
        self.pursuers = [self.robots[C.pursuer_name(i)] for i in range(len(names) - 1)]
        self.n_pursuers = len(self.pursuers)
        self.timestep = float(model.opt.timestep)
        self._qpos = data.qpos
        self._qvel = data.qvel
        self._ctrl = data.ctrl

    # --- time
    def time(self) -> float:
        """Simulation time (s)."""
        return float(self.data.time)

    def step(self, nstep: int = 1) -> None:
        """Advance nstep physics steps of ``timestep`` s each."""
        mujoco.mj_step(self.model, self.data, nstep)

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    # --- poses and velocities
    def pose_world(self, role: str) -> tuple[float, float, float]:
        """(x m, y m, yaw rad) of the robot's axle midpoint in the world frame."""
        a = self.robots[role].qpos
        q = self._qpos
        w, x, y, z = q[a + 3], q[a + 4], q[a + 5], q[a + 6]
        return (
            float(q[a]),
            float(q[a + 1]),
            math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),
        )

    def pursuer_pose(self) -> tuple[float, float, float]:
        """Pursuer (x m, y m, yaw rad), world frame."""
        return self.pose_world(C.PURSUER)

    def evader_pose(self) -> tuple[float, float, float]:
        """Evader (x m, y m, yaw rad), world frame."""
        return self.pose_world(C.EVADER)

    def axle_height_m(self, role: str) -> float:
        """Height (m) of the axle midpoint above the world origin."""
        return float(self._qpos[self.robots[role].qpos + 2])

    def roll_pitch(self, role: str) -> tuple[float, float]:
        """(roll, pitch) of the chassis (rad)."""
        a = self.robots[role].qpos
        w, x, y, z = self._qpos[a + 3 : a + 7]
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        return roll, pitch

    def velocity_body(self, role: str) -> tuple[float, float, float]:
        """(forward m/s, lateral m/s, yaw rate rad/s) of the axle midpoint, chassis frame.

        The freejoint's linear velocity is in world axes, its angular velocity in body axes;
        the linear part is rotated into the chassis frame with the full orientation.
        """
        r = self.robots[role]
        q, v = self._qpos, self._qvel
        w, x, y, z = q[r.qpos + 3], q[r.qpos + 4], q[r.qpos + 5], q[r.qpos + 6]
        vx, vy, vz = v[r.qvel], v[r.qvel + 1], v[r.qvel + 2]
        # R^T v with R the rotation of quaternion (w, x, y, z): columns = body axes in world.
        fwd = (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y + w * z) * vy + 2 * (x * z - w * y) * vz
        lat = 2 * (x * y - w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z + w * x) * vz
        return float(fwd), float(lat), float(v[r.qvel + 5])

    def speed_world(self, role: str) -> float:
        """Planar speed (m/s) of the axle midpoint."""
        r = self.robots[role]
        return math.hypot(self._qvel[r.qvel], self._qvel[r.qvel + 1])

    # --- wheels
    def wheel_speed_rad_s(self, role: str) -> np.ndarray:
        """(left, right) wheel speeds (rad/s); positive rolls the robot forward."""
        return self._qvel[self.robots[role].wheel_qvel]

    def wheel_angle_rad(self, role: str) -> np.ndarray:
        """(left, right) wheel encoder angles (rad)."""
        return self._qpos[self.robots[role].wheel_qpos]

    def wheel_torque_nm(self, role: str) -> np.ndarray:
        """(left, right) motor torques (N m) of the last step."""
        return self.data.actuator_force[self.robots[role].actuators]

    def set_wheel_command(self, role: str, w_left: float, w_right: float) -> None:
        """Velocity servo set points (rad/s), clamped by the actuators' ctrlrange."""
        s = self.robots[role].ctrl_slice
        self._ctrl[s.start] = w_left
        self._ctrl[s.start + 1] = w_right

    def wheel_speed_limit_rad_s(self, role: str) -> float:
        """The actuators' ctrlrange bound (rad/s)."""
        return float(self.model.actuator_ctrlrange[self.robots[role].actuators[0], 1])

    def torque_limit_nm(self, role: str) -> float:
        """The actuators' forcerange bound (N m)."""
        return float(self.model.actuator_forcerange[self.robots[role].actuators[0], 1])

    # --- state setting
    def set_planar_state(
        self,
        role: str,
        pose,
        v: float = 0.0,
        omega: float = 0.0,
        rolling_radius: float | None = None,
        track: float | None = None,
        axle_height: float | None = None,
        policy: str = "scale",
    ) -> None:
        """Put the robot at pose (x m, y m, yaw rad), upright at its ride height, moving at
        (v m/s, omega rad/s) brought within its wheel-speed limit (:func:`planar_start`).

        Wheels roll at the (saturated) rolling speeds and the servos hold them, suspension
        at its static equilibrium: a robot started at speed is already in steady rolling,
        with no jolt at t = 0. Call :meth:`forward` afterwards.
        """
        r = self.robots[role]
        qpos, qvel, (wl, wr) = planar_start(
            pose, v, omega, w_max=self.wheel_speed_limit_rad_s(role), policy=policy,
            robot=self.robot_spec, rolling_radius=rolling_radius, track=track,
            axle_height=axle_height,
        )  # fmt: skip
        q, qv = self._qpos, self._qvel
        q[r.qpos : r.qpos + 7] = qpos
        qv[r.qvel : r.qvel + 6] = qvel
        q[r.suspension_qpos] = 0.0
        qv[r.suspension_qvel] = 0.0
        qv[r.wheel_qvel[0]] = wl
        qv[r.wheel_qvel[1]] = wr
        q[r.wheel_qpos] = 0.0
        self._ctrl[r.ctrl_slice] = (wl, wr)

    # --- contacts
    def robots_in_contact(self, i: int = 0) -> bool:
        """True when the chassis of pursuer i (0-based) touches the evader's (only possible
        without pass-through)."""
        d = self.data
        if d.ncon == 0:
            return False
        g1 = d.contact.geom1[: d.ncon]
        g2 = d.contact.geom2[: d.ncon]
        p, e = self.pursuers[i].chassis_geom, self.evader.chassis_geom
        return bool(np.any(((g1 == p) & (g2 == e)) | ((g1 == e) & (g2 == p))))

    def caster_contact(self, role: str) -> bool:
        """True when a caster touches the floor."""
        d = self.data
        if d.ncon == 0:
            return False
        cg = self.robots[role].caster_geoms
        g1 = d.contact.geom1[: d.ncon]
        g2 = d.contact.geom2[: d.ncon]
        return bool(np.any(np.isin(g1, cg) | np.isin(g2, cg)))

    def warnings(self) -> dict[str, int]:
        """Non-zero MuJoCo warning counters, by warning name."""
        numbers = self.data.warning.number.tolist()  # one array read, not a view per warning
        return {mujoco.mjtWarning(i).name: v for i, v in enumerate(numbers) if v}
