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

:class:`pe_mujoco.config.MujocoConfig` (re-exported here) holds the options of the model and
the wheel layer (``Scenario.mujoco``). :func:`physical_summary` reduces a run to its physical
figures.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from dm_control import mjcf

from controllers.angles import PolarTracker
from controllers.strategies import BangBang, ConstantTurn, KnotTurnRate, RandomSmooth, Sinusoids
from pe_mujoco import constants as C
from pe_mujoco.arena import build_scene
from pe_mujoco.config import (  # noqa: F401 - MujocoConfig, capture_radius re-exported
    MujocoConfig,
    capture_radius,
    effective_scenario,
    mujoco_config,
)
from pe_mujoco.physics import ScenePhysics
from pe_mujoco.trajectory import Trajectory
from pe_mujoco.wheel_layer import WheelLayer

TWO_PI = 2.0 * math.pi
#: Warnings after which MuJoCo has reset the simulation: the run is reported "diverged".
DIVERGENCE_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC", "mjWARN_BADCTRL")
#: Opponent strategies whose command depends on time only (evaluated ahead, vectorised).
OPEN_LOOP_STRATEGIES = (Sinusoids, ConstantTurn, BangBang, RandomSmooth, KnotTurnRate)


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
                "mujoco_config": cfg.as_dict(),
                "warnings": warnings,
            },
        )


def _chassis_touch(d, g_p: int, g_e: int) -> bool:
    n = d.ncon
    g1 = d.contact.geom1[:n]
    g2 = d.contact.geom2[:n]
    return bool(np.any(((g1 == g_p) & (g2 == g_e)) | ((g1 == g_e) & (g2 == g_p))))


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
