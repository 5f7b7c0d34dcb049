"""Batched MuJoCo episodes: N scenarios on one compiled scene, stepped with mujoco.batch.

:func:`run_batch` runs a list of :class:`BatchEpisode` (scenario, MujocoConfig, seed) that
share a compiled model (same :func:`model_key`: pass-through, patch geometry and control
sub-steps) as one :class:`mujoco.batch.Batch`. Each episode's decisions come from its
:class:`pe_mujoco.episode.EpisodePlan` (capture radius, control grid, start state, seeded
noise, latency, opponent table) and its end checks from :mod:`pe_mujoco.episode.rules`,
exactly as in the serial kernel (pe_mujoco.mujoco_sim); what differs is only that the loop
runs over arrays:

* model fields given per simulation through ``Batch.expand``: floor and patch friction
  (``geom_friction``), torque limit (``actuator_forcerange``), wheel-speed limit
  (``actuator_ctrlrange``), servo gain kv (``actuator_gainprm`` / ``actuator_biasprm``);
* the controller, vectorised over the batch: polar errors with unwrapping
  (``PolarTracker.update_array``), the agent's law and the opponent's strategy (grouped by
  equal law objects, each group one numpy call; time-only opponents from the plans'
  tables), the wheel layer (hold compensation, ROS-style acceleration/jerk limits, inverse
  kinematics with the IK radius/track scales, the three saturation policies with
  anti-windup) written for arrays, the latency FIFO per episode. Tests compare it with the
  serial kernel and the composer task.

Per episode :func:`run_batch` returns a dict of metrics (see :data:`METRIC_KEYS`): status
("captured", "safety_breach", "contact", "time_limit", "diverged", "error"), capture or
breach time (interpolated between control samples as in mujoco_sim), min/max range, the
final (rho, delta, gamma), peak lateral slip of either axle (m/s), the fraction of control
steps with a saturated wheel command on either robot, the peak wheel torque (kv times the
speed error at the start of each hold interval, clipped to the torque limit, as
mujoco_sim's ``*_wheel_torque_nm``), the MuJoCo warnings and the episode's share of the
batch's wall time. A simulation that diverges (rules.DIVERGED) ends with that status and the
warnings' names; one whose step raises ends with status "error" and the message; the others
go on.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco.batch import Batch, SimulationError

from controllers.angles import PolarTracker
from pe_mujoco import constants as C
from pe_mujoco.config import MujocoConfig
from pe_mujoco.episode import rules
from pe_mujoco.episode.plan import build_plan, write_start
from pe_mujoco.episode.scene import build_physics
from pe_mujoco.metrics import PHYSICAL_METRICS
from pe_mujoco.physics import ScenePhysics, floor_geom_ids
from pe_mujoco.plausibility import KEYS as PLAUSIBILITY_KEYS
from pe_mujoco.plausibility import PlausibilityMonitor

_POLICY_CODES = {"clip": 0, "scale": 1, "steer-first": 2}

#: Keys of each episode's metrics dict.
METRIC_KEYS = (
    "status",
    "message",
    "captured",
    "event_time",
    "end_time",
    "min_range",
    "max_range",
    "final_rho",
    "final_delta",
    "final_gamma",
    *PHYSICAL_METRICS,
    "warnings",
    "wall_time_s",
) + PLAUSIBILITY_KEYS  # contact plausibility, every physics step (pe_mujoco.plausibility)


@dataclass
class BatchEpisode:
    """One episode for :func:`run_batch`: the scenario, its MujocoConfig (default
    ``scenario.mujoco``) and seed; everything else is the episode's plan
    (pe_mujoco.episode.build_plan)."""

    scenario: object
    config: MujocoConfig | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.config is None:
            self.config = self.scenario.mujoco


def model_key(config: MujocoConfig) -> tuple:
    """Episodes with equal keys share one compiled model (and one Batch)."""
    patches = tuple((p.center_xy, p.half_size_xy) for p in config.low_friction_patches)
    return (bool(config.pass_through), patches, config.substeps(C.TIMESTEP_S))


class _VecLimiter:
    """controllers.wheels.SpeedLimiter for arrays (per-episode bounds, +-inf = none)."""

    def __init__(self, acc, jerk) -> None:
        self.a_hi = np.array([math.inf if a is None else float(a) for a in acc])
        self.j_hi = np.array([math.inf if j is None else float(j) for j in jerk])
        self.a_lo, self.j_lo = -self.a_hi, -self.j_hi
        self.has_jerk = bool(np.isfinite(self.j_hi).any())
        self.x0 = np.zeros(len(self.a_hi))
        self.x1 = np.zeros(len(self.a_hi))

    def reset(self, value) -> None:
        self.x0 = np.array(value, dtype=float)
        self.x1 = self.x0.copy()

    def limit(self, x, dt):
        x0 = self.x0
        if self.has_jerk:
            dx0 = x0 - self.x1
            dda = (x - x0) - dx0
            speeding = dda * (x - x0) > 0.0
            dt2 = dt * dt
            hi, lo = self.j_hi * dt2, self.j_lo * dt2
            x = np.where(speeding & (dda > hi), x0 + dx0 + hi, x)
            x = np.where(speeding & (dda < lo), x0 + dx0 + lo, x)
        dx = x - x0
        hi, lo = self.a_hi * dt, self.a_lo * dt
        x = np.where(dx > hi, x0 + hi, np.where(dx < lo, x0 + lo, x))
        self.x1 = x0
        self.x0 = x
        return x


class _VecWheelLayer:
    """pe_mujoco.wheel_layer.WheelLayer for arrays: one robot in each of n episodes."""

    def __init__(self, configs: list[MujocoConfig]) -> None:
        wl = [c.wheel_layer_config() for c in configs]
        self.dt = np.array([w.control_dt for w in wl])
        self.r = np.array([w.radius for w in wl])
        self.half_track = 0.5 * np.array([w.track for w in wl])
        self.w_max = np.array([math.inf if w.w_max is None else float(w.w_max) for w in wl])
        self.policy = np.array([_POLICY_CODES[w.policy] for w in wl])
        self.compensate = np.array([w.hold_compensation for w in wl])
        self.lead = np.array([(0.5 * w.control_dt + w.servo_lag_s) / w.control_dt for w in wl])
        self.lin = _VecLimiter(
            [c.max_linear_acceleration for c in configs], [c.max_linear_jerk for c in configs]
        )
        self.ang = _VecLimiter(
            [c.max_angular_acceleration for c in configs], [c.max_angular_jerk for c in configs]
        )
        self.v_prev = np.zeros(len(wl))
        self.w_prev = np.zeros(len(wl))

    def reset(self, v0, w0) -> None:
        self.lin.reset(v0)
        self.ang.reset(w0)
        self.v_prev = np.array(v0, dtype=float)
        self.w_prev = np.array(w0, dtype=float)

    def __call__(self, v, w):
        """(w_left, w_right, saturated) arrays for the laws' (v m/s, omega rad/s) arrays."""
        v_hold = np.where(self.compensate, v + self.lead * (v - self.v_prev), v)
        w_hold = np.where(self.compensate, w + self.lead * (w - self.w_prev), w)
        self.v_prev, self.w_prev = v, w
        v_lim = self.lin.limit(v_hold, self.dt)
        om_lim = self.ang.limit(w_hold, self.dt)
        half = self.half_track * om_lim
        wl = (v_lim - half) / self.r
        wr = (v_lim + half) / self.r
        wl, wr, sat = saturate_wheels_batch(wl, wr, self.w_max, self.policy)
        if sat.any():
            v_app = 0.5 * self.r * (wr + wl)
            om_app = self.r * (wr - wl) / (2.0 * self.half_track)
            self.lin.x0 = np.where(sat, v_app, self.lin.x0)
            self.ang.x0 = np.where(sat, om_app, self.ang.x0)
        return wl, wr, sat


def saturate_wheels_batch(wl, wr, w_max, policy):
    """:func:`controllers.wheels.saturate_wheels` for arrays.

    ``policy`` is an int array (0 clip, 1 scale, 2 steer-first) or one code; ``w_max``
    (rad/s) an array or a float. Returns (w_left, w_right, saturated).
    """
    wl = np.asarray(wl, dtype=float)
    wr = np.asarray(wr, dtype=float)
    w_max = np.broadcast_to(np.asarray(w_max, dtype=float), wl.shape)
    policy = np.broadcast_to(np.asarray(policy), wl.shape)
    sat = (np.abs(wl) > w_max) | (np.abs(wr) > w_max)
    if not sat.any():
        return wl, wr, sat
    with np.errstate(divide="ignore", invalid="ignore"):
        # scale: the larger wheel lands on the limit, the other keeps the ratio
        left_big = np.abs(wl) >= np.abs(wr)
        sl = np.where(
            left_big, np.copysign(w_max, wl), np.clip(wl * (w_max / np.abs(wr)), -w_max, w_max)
        )
        sr = np.where(
            left_big, np.clip(wr * (w_max / np.abs(wl)), -w_max, w_max), np.copysign(w_max, wr)
        )
        # steer-first: keep the difference, shift the mean toward zero
        half_diff = 0.5 * (wr - wl)
        room = w_max - np.abs(half_diff)
        mean = np.clip(0.5 * (wr + wl), -np.maximum(room, 0.0), np.maximum(room, 0.0))
        fl = np.clip(mean - half_diff, -w_max, w_max)
        fr = np.clip(mean + half_diff, -w_max, w_max)
        steer_ok = room >= 0.0
        out_l = np.where(
            policy == 0,
            np.clip(wl, -w_max, w_max),
            np.where((policy == 2) & steer_ok, fl, sl),
        )
        out_r = np.where(
            policy == 0,
            np.clip(wr, -w_max, w_max),
            np.where((policy == 2) & steer_ok, fr, sr),
        )
    return np.where(sat, out_l, wl), np.where(sat, out_r, wr), sat


def _yaw(q, a):
    w, x, y, z = q[:, a + 3], q[:, a + 4], q[:, a + 5], q[:, a + 6]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _lateral(q, v, a, dv):
    w, x, y, z = q[:, a + 3], q[:, a + 4], q[:, a + 5], q[:, a + 6]
    vx, vy, vz = v[:, dv], v[:, dv + 1], v[:, dv + 2]
    return 2 * (x * y - w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z + w * x) * vz


def _groups(objs) -> list[tuple[object, np.ndarray]]:
    """[(obj, indices)] of equal objects (laws are frozen dataclasses: hashable)."""
    out: dict = {}
    for i, o in enumerate(objs):
        out.setdefault(o, []).append(i)
    return [(o, np.array(ix, dtype=np.intp)) for o, ix in out.items()]


def _eval(groups, n, t, rho, delta, gamma, opp_speed=None):
    v, w = np.empty(n), np.empty(n)
    for obj, ix in groups:
        if opp_speed is not None:
            vi, wi = obj.command(t, rho[ix], delta[ix], gamma[ix], opponent_speed=opp_speed[ix])
        else:
            vi, wi = obj.command(t, rho[ix], delta[ix], gamma[ix])
        v[ix], w[ix] = vi, wi
    return v, w


def _expand_model_fields(batch: Batch, sp: ScenePhysics, configs: list[MujocoConfig]) -> None:
    m = sp.model
    fr = batch.expand("geom_friction")
    for floor in floor_geom_ids(m):  # the plane and any floor tiles around patches
        fr[:, floor, 0] = [c.floor_friction for c in configs]
    for j in range(len(configs[0].low_friction_patches)):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{C.PATCH_PREFIX}{j}")
        fr[:, g, 0] = [c.low_friction_patches[j].friction for c in configs]
    acts = np.concatenate([r.actuators for r in sp.robots.values()])
    tau = np.array([c.torque_limit_nm for c in configs])
    wmax = np.array([c.wheel_speed_limit_rad_s for c in configs])
    kv = np.array([c.motor_kv for c in configs])
    force = batch.expand("actuator_forcerange")
    ctrl = batch.expand("actuator_ctrlrange")
    gain = batch.expand("actuator_gainprm")
    bias = batch.expand("actuator_biasprm")
    for a in acts:
        force[:, a, 0], force[:, a, 1] = -tau, tau
        ctrl[:, a, 0], ctrl[:, a, 1] = -wmax, wmax
        gain[:, a, 0] = kv
        bias[:, a, 2] = -kv


def run_batch(episodes: list[BatchEpisode], nthread: int = 1, hooks=()) -> list[dict]:
    """Run episodes sharing a :func:`model_key` together; one metrics dict each.

    ``hooks`` are :class:`pe_mujoco.episode.hooks.BatchHook` observers (per control or
    physics step, all episodes at once); their ``finish`` keys join each metrics dict."""
    if not episodes:
        return []
    keys = {model_key(e.config) for e in episodes}
    if len(keys) != 1:
        raise ValueError(f"run_batch: episodes need one model_key, got {len(keys)}")
    t_wall0 = time.perf_counter()
    n = len(episodes)
    cfgs = [e.config for e in episodes]
    dm_physics, sp = build_physics(cfgs[0])
    m = sp.model
    plans = [build_plan(e.scenario, e.config, e.seed, sp.timestep) for e in episodes]
    dt_c = plans[0].control_dt
    nsub = plans[0].nsub
    batch = Batch(m, n, nthread=nthread, persistent=True)
    _expand_model_fields(batch, sp, cfgs)
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    warning = batch.warning

    P, E = sp.pursuer, sp.evader
    is_pursuit = np.array([p.is_pursuit for p in plans])
    n_max = np.array([p.n_samples for p in plans])
    measured = np.array([p.measured_opponent_speed for p in plans])
    agent_groups = _groups([(p.agent, bool(mz)) for p, mz in zip(plans, measured, strict=True)])
    agent_groups = [(key[0], ix) for key, ix in agent_groups]
    meas_ix = np.flatnonzero(measured)
    # the opponent: the plan's table on the control grid where it has one, else the strategy
    table_ix = np.array([i for i, p in enumerate(plans) if p.open_loop is not None], np.intp)
    opp_groups = _groups([p.opponent for p in plans if p.open_loop is None])
    live_ix = np.array([i for i, p in enumerate(plans) if p.open_loop is None], np.intp)
    opp_groups = [(o, live_ix[ix]) for o, ix in opp_groups]
    table = np.zeros((int(n_max.max()), n, 2))
    for i in table_ix:
        table[: n_max[i], i] = plans[i].open_loop
    kv = np.array([c.motor_kv for c in cfgs])
    tau_max = np.array([c.torque_limit_nm for c in cfgs])

    # --- the plans' start states, steady wheel layers
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    write_start(qpos, qvel, ctrl, sp.robots, plans)
    batch.forward()
    monitor = PlausibilityMonitor(m, nsim=n)  # every physics step, from sensor histories
    history = batch.bind("history")
    stepped = np.zeros(n, dtype=bool)
    layer_p, layer_e = _VecWheelLayer(cfgs), _VecWheelLayer(cfgs)
    for h in hooks:
        h.start(plans, batch, sp)
    phys_hooks = [h for h in hooks if h.per_physics_step]
    layer_p.reset(*np.array([p.start_commands[C.PURSUER] for p in plans]).T)
    layer_e.reset(*np.array([p.start_commands[C.EVADER] for p in plans]).T)

    # --- latency FIFO and measurement noise (the plans')
    lat = np.array([p.latency_steps for p in plans], dtype=np.intp)
    depth = int(lat.max()) + 1
    act_cols = np.concatenate([P.actuators, E.actuators])
    fifo = np.repeat(ctrl[:, act_cols][None], depth, axis=0)  # (depth, n, 4)
    noise = None
    if any(p.noise is not None for p in plans):
        noise = np.zeros((int(n_max.max()), n, 6))
        for i, p in enumerate(plans):
            if p.noise is not None:
                noise[: n_max[i], i] = p.noise

    # --- metrics accumulated online
    status: list[str | None] = [None] * n
    message = [""] * n
    t_event = np.full(n, np.nan)
    end_time = np.zeros(n)
    rho_min_seen = np.full(n, np.inf)
    rho_max_seen = np.full(n, -np.inf)
    final = np.full((n, 3), np.nan)
    acc = {name: np.zeros(n) for name in PHYSICAL_METRICS}  # online reductions
    sat_any = np.zeros(n, dtype=bool)
    n_samples = np.zeros(n, dtype=np.intp)
    active = np.ones(n, dtype=bool)
    rho_prev = np.zeros(n)
    polar_true, polar_meas = PolarTracker().update_array, PolarTracker().update_array
    wq_p = np.concatenate([P.wheel_qvel, E.wheel_qvel])
    touch = [_BatchTouch(batch, i, P.chassis_geom, E.chassis_geom) for i in range(n)]
    bad_warnings = list(rules.DIVERGENCE_WARNINGS)

    k = 0
    while active.any():
        t = k * dt_c
        q, v = qpos, qvel
        xp, yp, thp = q[:, P.qpos], q[:, P.qpos + 1], _yaw(q, P.qpos)
        xe, ye, the = q[:, E.qpos], q[:, E.qpos + 1], _yaw(q, E.qpos)
        with np.errstate(invalid="ignore"):
            rho, delta, gamma = polar_true(xp, yp, thp, xe, ye, the)
        if noise is not None:
            z = noise[min(k, noise.shape[0] - 1)]
            rho_m, delta_m, gamma_m = polar_meas(
                xp + z[:, 0], yp + z[:, 1], thp + z[:, 2], xe + z[:, 3], ye + z[:, 4], the + z[:, 5]
            )
        else:
            rho_m, delta_m, gamma_m = rho, delta, gamma
        # --- the end checks (pe_mujoco.episode.rules), on the sampled true state
        finite = np.isfinite(rho + gamma)
        bad = (warning[:, bad_warnings, 1] > 0).any(axis=1) | ~finite
        done = np.zeros(n, dtype=bool)
        for i in np.flatnonzero(active):
            st = rules.end_status(plans[i], k, rho[i], bad[i], touch[i])
            if st is None:
                continue
            done[i] = True
            status[i] = st
            end_time[i] = t
            if st == rules.DIVERGED:  # MuJoCo's reset state: not a sample of this run
                message[i] = rules.divergence_message(finite[i], warning[i, bad_warnings, 1])
                active[i] = False
            else:
                te = rules.event_time(plans[i], st, k, rho_prev[i], rho[i])
                t_event[i] = np.nan if te is None else te
        ai = np.flatnonzero(active)
        if ai.size == 0:
            break
        # --- sampled metrics
        n_samples[ai] += 1
        np.minimum.at(rho_min_seen, ai, rho[ai])
        np.maximum.at(rho_max_seen, ai, rho[ai])
        slip = np.maximum(
            np.abs(_lateral(q, v, P.qpos, P.qvel)), np.abs(_lateral(q, v, E.qpos, E.qvel))
        )
        final[ai] = np.stack([rho[ai], delta[ai], gamma[ai]], axis=1)
        # --- laws (on measured errors) and wheel layers
        meas_speed = None
        if meas_ix.size:
            # the opponent's measured planar speed (agent pursuer: evader's speed)
            ve = np.hypot(v[:, E.qvel], v[:, E.qvel + 1])
            vp = np.hypot(v[:, P.qvel], v[:, P.qvel + 1])
            meas_speed = np.where(is_pursuit, ve, vp)
        with np.errstate(all="ignore"):
            va, wa = _eval(agent_groups, n, t, rho_m, delta_m, gamma_m, meas_speed)
            vo, wo = _eval(opp_groups, n, t, rho_m, delta_m, gamma_m)
            if table_ix.size:
                vo[table_ix], wo[table_ix] = table[k, table_ix, 0], table[k, table_ix, 1]
            vp_cmd = np.where(is_pursuit, va, vo)
            wp_cmd = np.where(is_pursuit, wa, wo)
            ve_cmd = np.where(is_pursuit, vo, va)
            we_cmd = np.where(is_pursuit, wo, wa)
        running = active & ~done
        wheel = v[:, wq_p]
        if running.any():
            with np.errstate(all="ignore"):
                lpl, lpr, sat_p = layer_p(vp_cmd, wp_cmd)
                lel, ler, sat_e = layer_e(ve_cmd, we_cmd)
            fifo[k % depth] = np.stack([lpl, lpr, lel, ler], axis=1)
            applied = fifo[(k - lat) % depth, np.arange(n)]
            ri = np.flatnonzero(running)
            c = ctrl[ri]
            c[:, act_cols] = applied[ri]
            ctrl[ri] = c
            sat_any = running & (sat_p | sat_e)
        else:
            sat_any = np.zeros(n, dtype=bool)
        tau = np.abs(np.clip(kv[:, None] * (ctrl[:, act_cols] - wheel), -tau_max[:, None],
                             tau_max[:, None]))  # fmt: skip
        series = {"lateral_slip_m_s": slip, "saturated": sat_any, "wheel_torque_nm": tau.max(1)}
        for name, mt in PHYSICAL_METRICS.items():  # pe_mujoco.metrics' reductions, online
            x = series[mt.series][ai]
            if mt.reduce == "peak_abs":
                acc[name][ai] = np.maximum(acc[name][ai], np.abs(x))
            else:
                acc[name][ai] += x > 0
        for h in hooks:
            h.control_step(k, batch, ai)
        active &= ~done
        ri = np.flatnonzero(active)
        if ri.size == 0:
            break
        stepped[:] = False
        stepped[ri] = True
        try:
            if phys_hooks:
                for _ in range(nsub):
                    batch.step(ids=ri, nstep=1)
                    for h in phys_hooks:
                        h.physics_step(batch, ri)
            else:
                batch.step(ids=ri, nstep=nsub)
        except SimulationError as err:
            for i in err.ids:
                status[i] = rules.ERROR
                message[i] = batch.error(int(i)) or str(err)
                end_time[i] = t
                active[i] = False
                stepped[i] = False
        monitor.record(history, stepped)
        rho_prev = rho
        k += 1

    wall = time.perf_counter() - t_wall0
    share = n_samples / max(1, int(n_samples.sum()))
    plausibility = monitor.results()
    out = []
    for i in range(n):
        warn = {
            mujoco.mjtWarning(j).name: int(warning[i, j, 1])
            for j in range(warning.shape[1])
            if warning[i, j, 1]
        }
        captured, _ = rules.outcome(status[i], plans[i].role)
        out.append(
            {
                "status": status[i],
                "message": message[i],
                "captured": bool(captured),
                "event_time": float(t_event[i]),
                "end_time": float(end_time[i]),
                "min_range": float(rho_min_seen[i]) if n_samples[i] else math.nan,
                "max_range": float(rho_max_seen[i]) if n_samples[i] else math.nan,
                "final_rho": float(final[i, 0]),
                "final_delta": float(final[i, 1]),
                "final_gamma": float(final[i, 2]),
                **{
                    name: float(
                        acc[name][i] / (max(1, n_samples[i]) if mt.reduce == "fraction" else 1)
                    )
                    for name, mt in PHYSICAL_METRICS.items()
                },
                "warnings": ";".join(f"{k_}={v_}" for k_, v_ in sorted(warn.items())),
                "wall_time_s": float(wall * share[i]),
                **plausibility[i],
            }
        )
    for h in hooks:
        for row, extra in zip(out, h.finish(n_samples), strict=True):
            row.update(extra)
    del dm_physics
    return out


class _BatchTouch:
    """rules.chassis_touch of one simulation of a Batch, as a no-argument callable."""

    def __init__(self, batch: Batch, i: int, g_p: int, g_e: int) -> None:
        self.batch, self.i, self.g_p, self.g_e = batch, int(i), g_p, g_e

    def __call__(self) -> bool:
        return rules.chassis_touch(self.batch.get_data(self.i), self.g_p, self.g_e)
