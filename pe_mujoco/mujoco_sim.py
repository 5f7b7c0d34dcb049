"""The fast MuJoCo episode loop: a scenario's laws driving two physical robots.

:func:`simulate_mujoco` builds the scene (pe_mujoco.arena), then at the control rate reads
both poses, forms the relative polar errors (eq. (2), unwrapped), evaluates the agent's law
and the opponent's strategy, maps each (v, omega) through its robot's wheel layer
(pe_mujoco.wheel_layer), writes the wheel set points and advances the physics by
``round(1 / (control_rate_hz * timestep))`` sub-steps in one ``mj_step`` call (zero-order
hold). It returns a :class:`pe_mujoco.trajectory.Trajectory` sampled at the control rate with
``extra`` series (units in the names):

    pursuer_wheel_speed_rad_s, evader_wheel_speed_rad_s   (N, 2) left, right
    pursuer_wheel_cmd_rad_s, evader_wheel_cmd_rad_s       (N, 2) set points held until t+dt
    pursuer_wheel_torque_nm, evader_wheel_torque_nm       (N, 2) torque at the start of the
        interval (the servo's largest in it: the speed error decays afterwards)
    pursuer_saturated, evader_saturated                   (N,) 1.0 where a wheel saturated
    pursuer_lateral_slip_m_s, evader_lateral_slip_m_s     (N,) sideways speed of the axle
    pursuer_forward_speed_m_s, evader_forward_speed_m_s   (N,) chassis-frame forward speed
    pursuer_yaw_rate_rad_s, evader_yaw_rate_rad_s         (N,)
    pursuer_roll_pitch_rad, evader_roll_pitch_rad         (N, 2)

Capture (rho <= capture_radius) and breach (rho <= rho_min) times are interpolated linearly
between the two control samples that bracket them; chassis contact between the robots ends a
run with status "contact" (unless pass-through). The hot loop does no name lookups and no
per-step allocation beyond Python floats: addresses are cached in
:class:`pe_mujoco.physics.ScenePhysics` and logs are preallocated.

:class:`MujocoConfig` holds the options of the model and the wheel layer (a scenario's
``[mujoco]`` table). :func:`physical_summary` reduces a run to its physical figures.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from dm_control import mjcf

from controllers.angles import PolarTracker
from controllers.strategies import BangBang, ConstantTurn, RandomSmooth, Sinusoids
from controllers.wheels import SATURATION_POLICIES, AxisLimits
from pe_mujoco import constants as C
from pe_mujoco.arena import FrictionPatch, build_scene
from pe_mujoco.physics import ScenePhysics
from pe_mujoco.trajectory import Trajectory
from pe_mujoco.wheel_layer import WheelLayer, WheelLayerConfig

TWO_PI = 2.0 * math.pi
#: Warnings after which MuJoCo has reset the simulation: the run is reported "diverged".
DIVERGENCE_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC", "mjWARN_BADCTRL")
#: Opponent strategies whose command depends on time only (evaluated ahead, vectorised).
OPEN_LOOP_STRATEGIES = (Sinusoids, ConstantTurn, BangBang, RandomSmooth)


@dataclass(frozen=True)
class MujocoConfig:
    """Options of the MuJoCo model and of the robots' wheel layers (SI units).

    Attributes:
        control_rate_hz: rate of the laws and wheel layers (Hz); the physics (500 Hz) is
            sub-stepped with zero-order hold. The sampled pursuit law is unstable below
            rho ~ c / (2 rate) (the c/rho gain): 2.5 cm at 100 Hz for c = 5 m/s, so the
            capture radius must stay well above that (0.1 m is used for the fidelity runs).
        floor_friction: sliding friction coefficient of the floor.
        low_friction_patches: floor patches, each a FrictionPatch or a mapping/sequence
            (center_x, center_y, half_x, half_y, friction).
        wheel_speed_limit_rad_s: wheel speed limit (rad/s): actuator ctrlrange and the wheel
            layer's saturation bound (25 rad/s = 2.5 m/s).
        torque_limit_nm: motor torque limit (N m), actuator forcerange.
        motor_kv: velocity servo gain (N m s/rad).
        saturation_policy: "clip", "scale" or "steer-first" (controllers.wheels).
        max_linear_acceleration, max_linear_jerk: limits on v (m/s^2, m/s^3); None = off.
        max_angular_acceleration, max_angular_jerk: limits on omega (rad/s^2, rad/s^3).
        ik_radius_scale, ik_track_scale: controller's nominal wheel radius / track as a
            multiple of the model's calibrated rolling radius / geometric track
            (calibration error studies; 1.0 = exact).
        calibrated_radius: True: the IK radius is the calibrated rolling radius
            (constants.ROLLING_RADIUS_M); False: the nominal 0.1 m.
        start_at_speed: True: robots start rolling at their t=0 command (the paper's
            unicycles start at speed); False: at rest.
        pass_through: True: the robots' chassis do not collide with each other (laws can be
            followed below the contact distance, ~0.3-0.52 m).
        stop_on_contact: end the run with status "contact" when the chassis touch.
        measured_opponent_speed: True: the agent's law uses the opponent's measured planar
            speed instead of the nominal constant one.
        latency_steps: actuation latency in control steps (int, 0..1000): the wheel set
            points computed at step k reach the motors at step k + latency_steps (a FIFO
            filled at t = 0 with the initial rolling set points); 1 step = 10 ms at 100 Hz.
        pose_noise_m, heading_noise_rad: standard deviations of independent Gaussian noise
            (m, rad) on both robots' measured x, y and yaw at every control step, drawn from
            ``np.random.default_rng(seed)`` of the run. The laws see the noisy poses;
            termination and every logged series use the true ones.
        min_capture_radius: floor on the capture radius of MuJoCo runs (m): they capture at
            max(scenario capture_radius, min_capture_radius). The sampled c/rho gain goes
            unstable below rho ~ c dt (5 cm at 100 Hz with hold compensation, c = 5 m/s), so
            the 0.01 m default of the kinematic reference is out of reach at 100 Hz; 0.1 m
            keeps a factor 2. ``--model both`` runs its kinematic reference at the same radius.
        hold_compensation: True: each wheel layer holds the command extrapolated to the
            middle of the hold interval, u_k + (u_k - u_{k-1})/2, cancelling the half-period
            delay of the zero-order hold (the largest error source against the continuous
            kinematic reference; models/README.md). False: plain zero-order hold of u_k.
    """

    control_rate_hz: float = 100.0
    floor_friction: float = C.FLOOR_FRICTION
    low_friction_patches: tuple[FrictionPatch, ...] = ()
    wheel_speed_limit_rad_s: float = C.WHEEL_SPEED_LIMIT_RAD_S
    torque_limit_nm: float = C.MOTOR_TORQUE_LIMIT_NM
    motor_kv: float = C.MOTOR_KV
    saturation_policy: str = "scale"
    max_linear_acceleration: float | None = None
    max_linear_jerk: float | None = None
    max_angular_acceleration: float | None = None
    max_angular_jerk: float | None = None
    ik_radius_scale: float = 1.0
    ik_track_scale: float = 1.0
    calibrated_radius: bool = True
    start_at_speed: bool = True
    pass_through: bool = False
    stop_on_contact: bool = True
    measured_opponent_speed: bool = False
    hold_compensation: bool = True
    servo_lag_s: float = 0.0
    min_capture_radius: float = 0.1
    latency_steps: int = 0
    pose_noise_m: float = 0.0
    heading_noise_rad: float = 0.0

    def __post_init__(self) -> None:
        def check(name, ok, allowed):
            if not ok:
                raise ValueError(f"mujoco.{name}={getattr(self, name)!r}: allowed {allowed}")

        check("control_rate_hz", self.control_rate_hz > 0, "> 0 (Hz)")
        check("floor_friction", self.floor_friction >= 0, ">= 0")
        check("wheel_speed_limit_rad_s", self.wheel_speed_limit_rad_s > 0, "> 0 (rad/s)")
        check("torque_limit_nm", self.torque_limit_nm > 0, "> 0 (N m)")
        check("motor_kv", self.motor_kv > 0, "> 0 (N m s/rad)")
        check(
            "saturation_policy",
            self.saturation_policy in SATURATION_POLICIES,
            f"one of {SATURATION_POLICIES}",
        )
        check("ik_radius_scale", self.ik_radius_scale > 0, "> 0")
        check("ik_track_scale", self.ik_track_scale > 0, "> 0")
        check("min_capture_radius", self.min_capture_radius >= 0, ">= 0 (m)")
        check(
            "latency_steps",
            isinstance(self.latency_steps, int)
            and not isinstance(self.latency_steps, bool)
            and 0 <= self.latency_steps <= 1000,
            "an integer 0..1000 (control steps)",
        )
        check("pose_noise_m", self.pose_noise_m >= 0, ">= 0 (m)")
        check("heading_noise_rad", self.heading_noise_rad >= 0, ">= 0 (rad)")
        patches = tuple(_as_patch(p) for p in self.low_friction_patches)
        object.__setattr__(self, "low_friction_patches", patches)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> MujocoConfig:
        """From a scenario's ``[mujoco]`` table; unknown keys or wrong types raise ValueError."""
        data = dict(data or {})
        fields = {f.name: str(f.type) for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ValueError(f"unknown mujoco keys {unknown}: allowed {sorted(fields)}")
        for key, value in data.items():
            ftype, name = fields[key], f"mujoco.{key}"
            if ftype == "bool":
                if not isinstance(value, bool):
                    raise ValueError(f"{name}={value!r}: expected true or false")
            elif ftype.startswith("float"):
                if value is None and "None" in ftype:
                    continue
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ValueError(f"{name}={value!r}: expected a number (SI units)")
                if not math.isfinite(value):
                    raise ValueError(f"{name}={value!r}: expected a finite number")
                data[key] = float(value)
            elif ftype == "int":
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ValueError(f"{name}={value!r}: expected an integer")
                if value != int(value):
                    raise ValueError(f"{name}={value!r}: expected an integer")
                data[key] = int(value)
            elif ftype == "str" and not isinstance(value, str):
                raise ValueError(f"{name}={value!r}: expected a string")
        return cls(**data)

    @property
    def control_dt(self) -> float:
        return 1.0 / self.control_rate_hz

    def substeps(self, timestep: float = C.TIMESTEP_S) -> int:
        """Physics steps per control step."""
        n = round(self.control_dt / timestep)
        if n < 1 or abs(n * timestep - self.control_dt) > 1e-9:
            rate = 1.0 / timestep
            raise ValueError(
                f"mujoco.control_rate_hz={self.control_rate_hz:g}: the control period must be "
                f"a whole multiple of the {timestep:g} s physics step: allowed {rate:g}/n Hz "
                f"({', '.join(f'{rate / n:g}' for n in range(1, 6))}, ...)"
            )
        return n

    def wheel_layer_config(self) -> WheelLayerConfig:
        radius = C.ROLLING_RADIUS_M if self.calibrated_radius else C.WHEEL_RADIUS_M
        lin = None
        if self.max_linear_acceleration is not None or self.max_linear_jerk is not None:
            lin = AxisLimits(
                max_acceleration=self.max_linear_acceleration, max_jerk=self.max_linear_jerk
            )
        ang = None
        if self.max_angular_acceleration is not None or self.max_angular_jerk is not None:
            ang = AxisLimits(
                max_acceleration=self.max_angular_acceleration, max_jerk=self.max_angular_jerk
            )
        return WheelLayerConfig(
            control_dt=self.control_dt,
            radius=radius * self.ik_radius_scale,
            track=C.TRACK_M * self.ik_track_scale,
            w_max=self.wheel_speed_limit_rad_s,
            policy=self.saturation_policy,
            linear=lin,
            angular=ang,
            hold_compensation=self.hold_compensation,
            servo_lag_s=self.servo_lag_s,
        )


def _as_patch(p) -> FrictionPatch:
    if isinstance(p, FrictionPatch):
        return p
    if isinstance(p, dict):
        return FrictionPatch(
            center_xy=tuple(p["center_xy"]),
            half_size_xy=tuple(p["half_size_xy"]),
            friction=float(p.get("friction", 0.05)),
        )
    cx, cy, hx, hy, mu = (float(v) for v in p)
    return FrictionPatch((cx, cy), (hx, hy), mu)


def mujoco_config(scenario) -> MujocoConfig:
    """The scenario's MujocoConfig (its ``mujoco`` field: a dict or a MujocoConfig)."""
    mj = getattr(scenario, "mujoco", None)
    if isinstance(mj, MujocoConfig):
        return mj
    return MujocoConfig.from_dict(mj)


def effective_scenario(scenario, config: MujocoConfig | None = None):
    """``scenario`` with the capture radius MuJoCo runs use: max(capture_radius,
    mujoco.min_capture_radius). The kinematic reference of a comparison uses it too."""
    cfg = mujoco_config(scenario) if config is None else config
    rc = max(float(scenario.capture_radius), cfg.min_capture_radius)
    if rc == scenario.capture_radius:
        return scenario
    return dataclasses.replace(scenario, capture_radius=rc)


def scene_for(config: MujocoConfig):
    """(arena, robots) of :func:`pe_mujoco.arena.build_scene` for ``config``."""
    return build_scene(
        floor_friction=config.floor_friction,
        patches=config.low_friction_patches,
        pass_through=config.pass_through,
        motor_kv=config.motor_kv,
        torque_limit_nm=config.torque_limit_nm,
        wheel_speed_limit_rad_s=config.wheel_speed_limit_rad_s,
    )


def build_physics(config: MujocoConfig) -> tuple[mjcf.Physics, ScenePhysics]:
    """Compile the scene of ``config``; returns (dm_control Physics, ScenePhysics)."""
    arena, _ = scene_for(config)
    physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
    return physics, ScenePhysics(physics.model.ptr, physics.data.ptr)


def _interp_time(t0, r0, t1, r1, level) -> float:
    """Time (s) where rho crosses ``level`` between samples (t0, r0) and (t1, r1)."""
    if r0 == r1:
        return t1
    s = (r0 - level) / (r0 - r1)
    return t0 + min(1.0, max(0.0, s)) * (t1 - t0)


class Episode:
    """One scenario on one compiled scene; :meth:`run` returns the Trajectory.

    ``physics`` (a (dm_control Physics, ScenePhysics) pair from :func:`build_physics`) may
    be passed to reuse a compiled model; it must have been built from the same config.
    """

    def __init__(
        self, scenario, config: MujocoConfig | None = None, seed: int = 0, physics=None
    ) -> None:
        self.config = mujoco_config(scenario) if config is None else config
        self.scenario = effective_scenario(scenario, self.config)
        self.seed = int(seed)
        self.dm_physics, self.sp = build_physics(self.config) if physics is None else physics
        self.nsub = self.config.substeps(self.sp.timestep)
        wl_cfg = self.config.wheel_layer_config()
        self.layers = {role: WheelLayer(wl_cfg) for role in C.ROLES}
        self.agent = scenario.make_agent()
        self.opponent = scenario.make_opponent()

    def reset(self) -> None:
        """Initial state: both robots at their scenario poses, at speed unless at rest."""
        sc, sp = self.scenario, self.sp
        mujoco.mj_resetData(sp.model, sp.data)
        rho, delta, gamma = sc.initial_errors
        agent_cmd = self.agent.command(0.0, rho, delta, gamma)
        opp_cmd = self.opponent.command(0.0, rho, delta, gamma)
        cmds = {C.PURSUER: agent_cmd, C.EVADER: opp_cmd}
        if sc.role == "evasion":
            cmds = {C.PURSUER: opp_cmd, C.EVADER: agent_cmd}
        poses = {C.PURSUER: sc.pursuer.as_tuple(), C.EVADER: sc.evader.as_tuple()}
        for role in C.ROLES:
            v0, w0 = (float(c) for c in cmds[role]) if self.config.start_at_speed else (0.0, 0.0)
            sp.set_planar_state(role, poses[role], v0, w0)
            self.layers[role].reset(v0, w0)
        sp.forward()

    def _open_loop_opponent(self, n: int, dt_c: float):
        """Opponent commands (v, omega) on the control grid, or None.

        A time-only strategy (its command ignores the polar errors) is evaluated once,
        vectorised, by the strategy itself (numpy over the whole grid costs less than a
        tenth of a millisecond); its wheel layer still runs in the loop, since an episode
        usually ends long before t_final.
        """
        if (
            not isinstance(self.opponent, OPEN_LOOP_STRATEGIES)
            or self.config.measured_opponent_speed
        ):
            return None
        t = np.arange(n) * dt_c
        zeros = np.zeros(n)
        v, w = self.opponent.command(t, zeros + 1.0, zeros, zeros)
        v = np.broadcast_to(np.asarray(v, dtype=float), t.shape)
        w = np.broadcast_to(np.asarray(w, dtype=float), t.shape)
        return np.stack([v, w], axis=1).tolist()

    def run(self) -> Trajectory:
        self.reset()
        sc, sp, cfg = self.scenario, self.sp, self.config
        m, d = sp.model, sp.data
        nsub = self.nsub
        dt_c = nsub * sp.timestep
        n_max = int(math.floor(sc.t_final / dt_c + 1e-9)) + 1
        is_pursuit = sc.role == "pursuit"
        rc = float(sc.capture_radius)
        rmin = float(sc.rho_min) if (sc.role == "evasion" and sc.rho_min is not None) else -1.0
        stop_on_contact = cfg.stop_on_contact and not cfg.pass_through
        measured = cfg.measured_opponent_speed

        # logs, preallocated
        POL = np.empty((n_max, 3))
        QPOS = np.empty((n_max, m.nq))
        QVEL = np.empty((n_max, m.nv))
        CMD = np.empty((n_max, 4))  # agent v, omega; opponent v, omega (law outputs)
        CTRL = np.empty((n_max, m.nu))
        SAT = np.zeros((n_max, 2))  # agent, opponent

        qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
        agent_role = C.PURSUER if is_pursuit else C.EVADER
        opp_role = C.EVADER if is_pursuit else C.PURSUER
        A, O = sp.robots[agent_role], sp.robots[opp_role]
        pa, ea = sp.pursuer.qpos, sp.evader.qpos
        a_ctrl, o_ctrl = A.ctrl_slice.start, O.ctrl_slice.start
        o_v, o_v1 = O.qvel, O.qvel + 1
        layer_a, layer_o = self.layers[agent_role], self.layers[opp_role]
        # Plain-float versions of the laws where they exist (numpy scalars cost ~5 us a call).
        agent_cmd = getattr(self.agent, "command_scalar", self.agent.command)
        opp_cmd = getattr(self.opponent, "command_scalar", self.opponent.command)
        opp_table = self._open_loop_opponent(n_max, dt_c)
        polar = PolarTracker().update
        atan2, hypot = math.atan2, math.hypot
        step = mujoco.mj_step
        chassis_p, chassis_e = sp.pursuer.chassis_geom, sp.evader.chassis_geom

        # actuation latency: a ring of set points, filled with the initial rolling ones
        lat = cfg.latency_steps
        depth = lat + 1
        fifo = [(ctrl[a_ctrl], ctrl[a_ctrl + 1], ctrl[o_ctrl], ctrl[o_ctrl + 1])] * depth
        # measurement noise on (x_p, y_p, yaw_p, x_e, y_e, yaw_e), seeded by the run's seed
        noisy = cfg.pose_noise_m > 0 or cfg.heading_noise_rad > 0
        if noisy:
            std = np.tile([cfg.pose_noise_m, cfg.pose_noise_m, cfg.heading_noise_rad], 2)
            NOISE = (np.random.default_rng(self.seed).normal(size=(n_max, 6)) * std).tolist()
            polar_meas = PolarTracker().update

        status, t_event = None, None
        half_step = 0.5 * sp.timestep
        rho_prev = 0.0
        k = 0
        while True:
            t = k * dt_c
            q = qpos.tolist()
            w, x, y, z = q[pa + 3], q[pa + 4], q[pa + 5], q[pa + 6]
            thp = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            w, x, y, z = q[ea + 3], q[ea + 4], q[ea + 5], q[ea + 6]
            the = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            rho, delta, gamma = polar(q[pa], q[pa + 1], thp, q[ea], q[ea + 1], the)
            QPOS[k] = qpos
            QVEL[k] = qvel
            POL[k] = (rho, delta, gamma)
            # --- termination, checked on the sampled state
            if rho <= rc:
                status = "captured"
                t_event = _interp_time(t - dt_c, rho_prev, t, rho, rc) if k else t
            elif rho <= rmin:
                status = "safety_breach"
                t_event = _interp_time(t - dt_c, rho_prev, t, rho, rmin) if k else t
            elif stop_on_contact and d.ncon and _chassis_touch(d, chassis_p, chassis_e):
                status, t_event = "contact", t
            elif k == n_max - 1:
                status = "time_limit"
            # --- laws, on the measured errors
            if noisy:
                z = NOISE[k]
                rho_m, delta_m, gamma_m = polar_meas(
                    q[pa] + z[0], q[pa + 1] + z[1], thp + z[2],
                    q[ea] + z[3], q[ea + 1] + z[4], the + z[5],
                )  # fmt: skip
            else:
                rho_m, delta_m, gamma_m = rho, delta, gamma
            if measured:
                va, wa = agent_cmd(
                    t, rho_m, delta_m, gamma_m, opponent_speed=hypot(qvel[o_v], qvel[o_v1])
                )
            else:
                va, wa = agent_cmd(t, rho_m, delta_m, gamma_m)
            if opp_table is None:
                vo, wo = opp_cmd(t, rho_m, delta_m, gamma_m)
            else:
                vo, wo = opp_table[k]
            CMD[k] = (va, wa, vo, wo)
            if status is not None:
                CTRL[k] = ctrl
                k += 1
                break
            ca = layer_a(va, wa)  # plain floats already (command_scalar, opp_table)
            co = layer_o(vo, wo)
            sat_o = co.saturated
            if lat:
                fifo[k % depth] = (ca.w_left, ca.w_right, co.w_left, co.w_right)
                wl_a, wr_a, wl_o, wr_o = fifo[(k - lat) % depth]
            else:
                wl_a, wr_a, wl_o, wr_o = ca.w_left, ca.w_right, co.w_left, co.w_right
            ctrl[a_ctrl] = wl_a
            ctrl[a_ctrl + 1] = wr_a
            ctrl[o_ctrl] = wl_o
            ctrl[o_ctrl + 1] = wr_o
            CTRL[k] = ctrl
            if ca.saturated:
                SAT[k, 0] = 1.0
            if sat_o:
                SAT[k, 1] = 1.0
            step(m, d, nsub)
            rho_prev = rho
            k += 1
            if d.time < k * dt_c - half_step:
                # MuJoCo reset the simulation after a NaN / huge acceleration (time went back):
                # the state is now the model default, not this run's.
                status, t_event = "diverged", None
                break

        T = np.arange(k) * dt_c
        if is_pursuit:
            SAT = SAT[:, [0, 1]]
        else:
            CMD = CMD[:, [2, 3, 0, 1]]
            SAT = SAT[:, [1, 0]]
        return self._trajectory(k, T, POL, QPOS, QVEL, CMD, CTRL, SAT, status, t_event)

    def _trajectory(self, n, T, POL, QPOS, QVEL, CMD, CTRL, SAT, status, t_event):
        sc, sp, cfg = self.scenario, self.sp, self.config
        warnings = sp.warnings()
        if any(w in warnings for w in DIVERGENCE_WARNINGS):
            # MuJoCo resets a diverged simulation to the model's default pose (both robots at
            # the origin, rho = 0), which would otherwise read as a capture.
            status, t_event = "diverged", None
        T, POL, QPOS, QVEL, CMD, CTRL, SAT = (a[:n] for a in (T, POL, QPOS, QVEL, CMD, CTRL, SAT))
        extra: dict[str, np.ndarray] = {}
        poses = {}
        kv, tau_max = cfg.motor_kv, cfg.torque_limit_nm
        for i, role in enumerate(C.ROLES):
            r = sp.robots[role]
            a, v = r.qpos, r.qvel
            qw, qx, qy, qz = (QPOS[:, a + j] for j in range(3, 7))
            yaw = np.unwrap(np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)))
            poses[role] = np.stack([QPOS[:, a], QPOS[:, a + 1], yaw], axis=1)
            vx, vy, vz = QVEL[:, v], QVEL[:, v + 1], QVEL[:, v + 2]
            fwd = (
                (1 - 2 * (qy * qy + qz * qz)) * vx
                + 2 * (qx * qy + qw * qz) * vy
                + 2 * (qx * qz - qw * qy) * vz
            )
            lat = (
                (2 * (qx * qy - qw * qz)) * vx
                + (1 - 2 * (qx * qx + qz * qz)) * vy
                + 2 * (qy * qz + qw * qx) * vz
            )
            roll = np.arctan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
            pitch = np.arcsin(np.clip(2 * (qw * qy - qz * qx), -1, 1))
            wheel = QVEL[:, r.wheel_qvel]
            wcmd = CTRL[:, r.actuators]
            extra[f"{role}_wheel_speed_rad_s"] = wheel
            extra[f"{role}_wheel_cmd_rad_s"] = wcmd
            extra[f"{role}_wheel_torque_nm"] = np.clip(kv * (wcmd - wheel), -tau_max, tau_max)
            extra[f"{role}_saturated"] = SAT[:, i].copy()
            extra[f"{role}_lateral_slip_m_s"] = lat
            extra[f"{role}_forward_speed_m_s"] = fwd
            extra[f"{role}_yaw_rate_rad_s"] = QVEL[:, v + 5].copy()
            extra[f"{role}_roll_pitch_rad"] = np.stack([roll, pitch], axis=1)
        rho, delta, gamma = POL[:, 0].copy(), POL[:, 1].copy(), POL[:, 2].copy()
        reo = np.asarray(self.agent.reorientation_error(rho, delta, gamma), dtype=float)
        # Chassis contact ends a pursuit as a (physical) capture, an evasion as a breach.
        captured = status == "captured" or (status == "contact" and sc.role == "pursuit")
        breached = status == "safety_breach" or (status == "contact" and sc.role == "evasion")
        if sc.role == "evasion" and sc.rho_min is not None:
            breached = breached or bool(np.any(rho <= sc.rho_min))
        return Trajectory(
            t=T.copy(),
            pursuer_pose=poses[C.PURSUER],
            evader_pose=poses[C.EVADER],
            rho=rho,
            delta=delta,
            gamma=gamma,
            cmd_pursuer=CMD[:, 0:2].copy(),
            cmd_evader=CMD[:, 2:4].copy(),
            reorientation_error=np.broadcast_to(reo, T.shape).copy(),
            role=sc.role,
            captured=captured,
            capture_time=float(t_event) if captured else None,
            safety_violated=breached,
            breach_time=float(t_event) if status == "safety_breach" else None,
            status=status,
            extra=extra,
            meta={
                "model": "mujoco",
                "scenario": sc.name,
                "seed": self.seed,
                "control_rate_hz": cfg.control_rate_hz,
                "timestep_s": sp.timestep,
                "substeps": self.nsub,
                "end_time": float(T[-1]),
                "event_time": None if t_event is None else float(t_event),
                "mujoco_config": _config_meta(cfg),
                "warnings": warnings,
            },
        )


def _chassis_touch(d, g_p: int, g_e: int) -> bool:
    n = d.ncon
    g1 = d.contact.geom1[:n]
    g2 = d.contact.geom2[:n]
    return bool(np.any(((g1 == g_p) & (g2 == g_e)) | ((g1 == g_e) & (g2 == g_p))))


def _config_meta(cfg: MujocoConfig) -> dict:
    out = dataclasses.asdict(cfg)
    out["low_friction_patches"] = [dataclasses.asdict(p) for p in cfg.low_friction_patches]
    return out


def simulate_mujoco(scenario, seed: int = 0, config: MujocoConfig | None = None) -> Trajectory:
    """Run ``scenario`` on the MuJoCo robots; see the module docstring for ``extra``.

    ``config`` overrides the scenario's ``mujoco`` table. The simulation is deterministic;
    ``seed`` is recorded in ``meta`` (seeded opponents take the scenario's own seed).
    """
    return Episode(scenario, config=config, seed=seed).run()


def physical_summary(traj: Trajectory) -> dict[str, float]:
    """Physical figures of a MuJoCo run (both robots; per robot with a role prefix).

    Keys: ``peak_lateral_slip_m_s`` (largest |sideways speed| of either axle, m/s),
    ``saturated_fraction`` (fraction of control steps with a saturated wheel command on
    either robot), ``peak_wheel_torque_nm`` (largest |motor torque|, N m), and the same
    with ``pursuer_`` / ``evader_`` prefixes.
    """
    ex = traj.extra
    out: dict[str, float] = {}
    for role in C.ROLES:
        out[f"{role}_peak_lateral_slip_m_s"] = float(np.max(np.abs(ex[f"{role}_lateral_slip_m_s"])))
        out[f"{role}_saturated_fraction"] = float(np.mean(ex[f"{role}_saturated"] > 0))
        out[f"{role}_peak_wheel_torque_nm"] = float(np.max(np.abs(ex[f"{role}_wheel_torque_nm"])))
    out["peak_lateral_slip_m_s"] = max(out[f"{r}_peak_lateral_slip_m_s"] for r in C.ROLES)
    sat = (ex[f"{C.PURSUER}_saturated"] > 0) | (ex[f"{C.EVADER}_saturated"] > 0)
    out["saturated_fraction"] = float(np.mean(sat))
    out["peak_wheel_torque_nm"] = max(out[f"{r}_peak_wheel_torque_nm"] for r in C.ROLES)
    return out
