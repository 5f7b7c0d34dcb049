"""Batched MuJoCo episodes: N scenarios on one compiled scene, stepped with mujoco.batch.

:func:`run_batch` runs a list of :class:`BatchEpisode` (scenario, MujocoConfig, seed) that
share a compiled model (same :func:`model_key`: pass-through, patch geometry and control
sub-steps) as one :class:`mujoco.batch.Batch`. Each episode's decisions come from its
:class:`pe_mujoco.engines.mujoco.episode.EpisodePlan` (capture radius, control grid, start state,
seeded
noise, latency, opponent table) and its end checks from
:mod:`pe_mujoco.engines.mujoco.episode.rules`,
exactly as in the serial kernel (pe_mujoco.engines.mujoco.serial). What is batched:

* the physics: ``Batch.step`` over the running simulations, with the model fields given per
  simulation through ``Batch.expand``: floor and patch friction (``geom_friction``), torque
  limit (``actuator_forcerange``), wheel-speed limit (``actuator_ctrlrange``), servo gain kv
  (``actuator_gainprm`` / ``actuator_biasprm``);
* the metrics (slip, torque, saturation, plausibility), accumulated over arrays.

A team (N pursuers, issue 21) batches with teams of its size (:func:`model_key` with the
size; :func:`run_batch` splits a mixed list); its teammate contacts are read each physics
step of the intervals in which two of its pursuers are near (the whole batch then steps one
physics step at a time, the same physics), as in the serial kernel.

* the control step (issue 22): on the compiled lane (:mod:`pe_mujoco.engines.mujoco.
  episode.lane`: a process with enough work, or ``PE_MUJOCO_COMPILED=1``) one compiled call per
  control sample for every running episode
  (:func:`pe_mujoco.engines.mujoco.episode.compiled.batch_step`: true sample, end checks, measured
  errors, laws, threat rule, wheel layers, latency ring, the set points into ``ctrl``), the same
  function the serial kernel calls with one episode, on the same IEEE doubles as the Python path
  (tests/test_compiled.py). An episode whose law or opponent has no compiled form (a user's own
  class; every registered one has one) runs the batch on the Python path: each episode's
  :class:`pe_mujoco.engines.mujoco.episode.controller.Controller` on Python floats, with one
  note on stderr; so does the Python lane (a short batch in a fresh process, or
  ``PE_MUJOCO_COMPILED=0``, the tests' reference).

Either way a batched episode's set points and states are bit-identical to ``pe-mujoco
run``'s (tests/test_batch_mujoco.py), and a sweep row replays to the same status and numbers
(numpy's vectorised atan2, hypot, tanh... differ from the math module's by an ulp, and the
half-global law's branch (cos gamma > 0) turns an ulp into a different run: neither path
uses them).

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

import functools
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco.batch import Batch, SimulationError

from pe_mujoco.engines.mujoco.episode import lane, rules
from pe_mujoco.engines.mujoco.episode.controller import Controller, true_sample
from pe_mujoco.engines.mujoco.episode.plan import build_plan, write_start
from pe_mujoco.engines.mujoco.episode.scene import build_physics
from pe_mujoco.engines.mujoco.episode.teammates import TeammateContacts
from pe_mujoco.engines.mujoco.physics import ScenePhysics, floor_geom_ids, ground_pair_sources
from pe_mujoco.engines.mujoco.plausibility import KEYS as PLAUSIBILITY_KEYS
from pe_mujoco.engines.mujoco.plausibility import PlausibilityMonitor, collision_moment
from pe_mujoco.engines.mujoco.series import SERIES, RobotBlock
from pe_mujoco.engines.mujoco.tyre import BatchTyreHook
from pe_mujoco.engines.mujoco.wheel_layer import WheelLayer, wheel_layer_config
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.config import MujocoConfig
from pe_mujoco.spec.metrics import PHYSICAL_METRICS

_POLICY_CODES = {"clip": 0, "scale": 1, "steer-first": 2}

#: Keys of each episode's metrics dict.
METRIC_KEYS = (
    (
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
    )
    + PLAUSIBILITY_KEYS
)  # contact plausibility, every physics step (pe_mujoco.engines.mujoco.plausibility)


@dataclass
class BatchEpisode:
    """One episode for :func:`run_batch`: the scenario, its MujocoConfig (default
    ``scenario.mujoco``) and seed; everything else is the episode's plan
    (pe_mujoco.engines.mujoco.episode.build_plan)."""

    scenario: object
    config: MujocoConfig | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.config is None:
            self.config = self.scenario.mujoco


def model_key(config: MujocoConfig, n_pursuers: int = 1) -> tuple:
    """Episodes with equal keys share one compiled model (and one Batch): the fields that
    change the compiled model (the robot, pass-through, the patches' geometry, the sensor
    history length, and a team's size ``n_pursuers``, the scenario's); every other option is
    given per simulation (:func:`_expand_model_fields`). :func:`run_batch` splits episodes of
    different team sizes itself."""
    patches = tuple((p.center_xy, p.half_size_xy) for p in config.low_friction_patches)
    key = (config.robot, bool(config.pass_through), patches, config.substeps(C.TIMESTEP_S))
    return key if n_pursuers == 1 else (*key, int(n_pursuers))


def _controller(plan, robots: dict, ctrl_row: np.ndarray) -> Controller:
    """The serial kernel's controller of one batched episode: its own wheel layers reset to
    the plan's start commands, the latency ring filled with the start set points."""
    wl_cfg = wheel_layer_config(plan.config)
    layers = {name: WheelLayer(wl_cfg) for name in plan.robot_names}
    for name, layer in layers.items():
        layer.reset(*plan.start_commands[name])
    start = tuple(ctrl_row[int(a)] for name in plan.robot_names for a in robots[name].actuators)
    return Controller(plan, layers, start, {name: robots[name].qvel for name in plan.robot_names})


#: Compiled scenes kept per process, by model_key (a worker's next task reuses its model):
#: everything a config changes beyond its model_key is given per simulation
#: (:func:`_expand_model_fields`), and ``mujoco.batch.Batch`` runs on a copy of the model.
_SCENES: dict[tuple, tuple] = {}
_SCENES_KEPT = 4


def _scene(config: MujocoConfig, n_pursuers: int = 1) -> ScenePhysics:
    """The ScenePhysics of ``config``'s model_key, compiled once per process (building
    the dm_control scene costs ~0.1 s, a tenth of a worker's 8-episode task)."""
    key = model_key(config, n_pursuers)
    if key not in _SCENES:
        if len(_SCENES) >= _SCENES_KEPT:
            _SCENES.pop(next(iter(_SCENES)))
        _SCENES[key] = build_physics(config, n_pursuers)  # (Physics: owns the model, sp)
    return _SCENES[key][1]


class _PhysicalMetrics:
    """:data:`pe_mujoco.spec.metrics.PHYSICAL_METRICS` of every episode of a batch, online.

    :meth:`record` buffers one control sample's columns (freejoint quaternion and velocity,
    wheel set points and speeds, each robot's saturation flag); every ``chunk`` samples (and in
    :meth:`results`) the buffer is reduced at once: a few numpy calls per chunk instead of per
    sample. The series are the serial kernel's, from the one definition
    (:data:`pe_mujoco.engines.mujoco.series.SERIES`, only those a metric reduces); peaks and
    fractions over the samples and every robot, as :func:`pe_mujoco.spec.metrics.reduce_series`.
    """

    def __init__(self, sp: ScenePhysics, kv, tau_max, chunk: int = 64, gather=None) -> None:
        self.gather = gather
        robots = tuple(sp.robots.values())  # scene order
        self.nr = nr = len(robots)
        n = len(kv)
        self.qcols = np.array([r.qpos + j for r in robots for j in range(3, 7)], np.intp)
        self.vcols = np.array([r.qvel + j for r in robots for j in range(6)], np.intp)
        self.wcols = np.concatenate([r.wheel_qvel for r in robots])
        self.acols = np.concatenate([r.actuators for r in robots])
        self.kv, self.tau_max = np.asarray(kv)[:, None], np.asarray(tau_max)[:, None]
        self.Q = np.zeros((chunk, n, 4 * nr))
        self.V = np.zeros((chunk, n, 6 * nr))
        self.W = np.zeros((chunk, n, 2 * nr))
        self.C = np.zeros((chunk, n, 2 * nr))
        self.sat = np.zeros((chunk, n, nr), dtype=bool)  # (pursuer, evader, pursuer2 ..)
        self.needed = {m.series for m in PHYSICAL_METRICS.values()}
        self.sampled = np.zeros((chunk, n), dtype=bool)
        self.j = 0
        self.acc = {name: np.zeros(n) for name in PHYSICAL_METRICS}

    def record(self, qpos, qvel, ctrl, sampled, running, saturated) -> None:
        """One control sample: the state, the set points just written, the indices of the
        episodes sampled (the last sample included) and running, and running's saturation
        flags (one per robot, scene order)."""
        j = self.j
        np.take(qpos, self.qcols, axis=1, out=self.Q[j])
        np.take(qvel, self.vcols, axis=1, out=self.V[j])
        np.take(qvel, self.wcols, axis=1, out=self.W[j])
        np.take(ctrl, self.acols, axis=1, out=self.C[j])
        self.sampled[j, sampled] = True
        if len(running):
            self.sat[j, running] = saturated
        self._next()

    def record_compiled(self, qpos, qvel, ctrl, sampled, out, sat_col) -> None:
        """:meth:`record` from the compiled step's output rows ``out`` (saturation flags in
        columns ``sat_col`` .., zero for the episodes that ended): one compiled gather
        (``gather``: compiled.gather_metrics, passed by the batched kernel on the compiled
        lane)."""
        self.gather(self.j, qpos, qvel, ctrl, sampled, out, sat_col, self.qcols,
                                self.vcols, self.wcols, self.acols, self.Q, self.V, self.W,
                                self.C, self.sat, self.sampled)  # fmt: skip
        self._next()

    def _next(self) -> None:
        self.j += 1
        if self.j == len(self.Q):
            self._flush()

    def _flush(self) -> None:
        k = self.j
        if k == 0:
            return
        Q = self.Q[:k].reshape(k, -1, self.nr, 4)
        V = self.V[:k].reshape(k, -1, self.nr, 6)
        per_robot = []  # {series: (k, n) or (k, n, ...)} of each robot, scene order
        for i in range(self.nr):
            block = RobotBlock(
                quat=(Q[..., i, 0], Q[..., i, 1], Q[..., i, 2], Q[..., i, 3]),
                linvel=(V[..., i, 0], V[..., i, 1], V[..., i, 2]),
                yaw_rate=V[..., i, 5],
                wheel=self.W[:k, :, 2 * i : 2 * i + 2],
                wheel_cmd=self.C[:k, :, 2 * i : 2 * i + 2],
                saturated=self.sat[:k, :, i],
                kv=self.kv,
                tau_max=self.tau_max,
            )
            per_robot.append({name: SERIES[name](block) for name in self.needed})
        m = self.sampled[:k]
        for name, mt in PHYSICAL_METRICS.items():
            xs = [r[mt.series] for r in per_robot]
            if mt.reduce == "peak_abs":  # largest |value| over the robots, per sample
                x = functools.reduce(
                    np.maximum, [np.abs(v).reshape(k, m.shape[1], -1).max(-1) for v in xs]
                )
                peak = np.where(m, x, 0.0).max(axis=0)
                self.acc[name] = np.maximum(self.acc[name], peak)
            else:  # any robot above 0 at the sample
                x = functools.reduce(
                    np.logical_or, [(v > 0).reshape(k, m.shape[1], -1).any(-1) for v in xs]
                )
                self.acc[name] = self.acc[name] + (x & m).sum(axis=0)
        self.sampled[:k] = False
        self.sat[:k] = False
        self.j = 0

    def results(self, n_samples) -> dict[str, np.ndarray]:
        """{metric: (nsim,) value}: peaks, and fractions of each episode's samples."""
        self._flush()
        out = {}
        for name, mt in PHYSICAL_METRICS.items():
            v = self.acc[name]
            out[name] = v / np.maximum(1, n_samples) if mt.reduce == "fraction" else v
        return out


def _expand_model_fields(batch: Batch, sp: ScenePhysics, configs: list[MujocoConfig]) -> None:
    m = sp.model
    fr = batch.expand("geom_friction")
    for floor in floor_geom_ids(m):  # the plane and any floor tiles around patches
        fr[:, floor, 0] = [c.floor_friction for c in configs]
    for j in range(len(configs[0].low_friction_patches)):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{C.PATCH_PREFIX}{j}")
        fr[:, g, 0] = [c.low_friction_patches[j].friction for c in configs]
    pf = batch.expand("pair_friction")  # the wheels touch the ground through pairs
    for p, j in ground_pair_sources(m):
        mu = [c.floor_friction if j < 0 else c.low_friction_patches[j].friction for c in configs]
        pf[:, p, 0] = mu
        pf[:, p, 1] = mu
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

    Episodes of different team sizes (``scenario.n_pursuers``) run as one Batch per size,
    their rows returned in the order given. ``hooks`` are
    :class:`pe_mujoco.engines.mujoco.episode.hooks.BatchHook` observers (per control or
    physics step, all episodes at once; one team size; those with ``wants_samples`` also get
    each sampled episode's first pair's polar errors, the commands and saturation flags);
    their ``finish`` keys join each metrics dict. A team's row (N > 1) adds
    :data:`TEAM_KEYS` and every pursuer's plausibility figures; its range figures
    (``min_range`` .. ``final_gamma``) are pair 0's, as the Trajectory's series."""
    if not episodes:
        return []
    keys = {model_key(e.config) for e in episodes}
    if len(keys) != 1:
        raise ValueError(f"run_batch: episodes need one model_key, got {len(keys)}")
    sizes = sorted({e.scenario.n_pursuers for e in episodes})
    if len(sizes) == 1:
        if nthread > 1 and not hooks and len(episodes) > 1:
            return _run_threads(episodes, nthread)
        return _run_batch(episodes, nthread, hooks)
    if hooks:
        raise ValueError(f"run_batch: hooks need episodes of one team size, got {sizes}")
    out: list = [None] * len(episodes)
    for size in sizes:
        ids = [i for i, e in enumerate(episodes) if e.scenario.n_pursuers == size]
        for i, row in zip(ids, run_batch([episodes[i] for i in ids], nthread), strict=True):
            out[i] = row  # (one team size: the branch above)
    return out


def _run_threads(episodes: list[BatchEpisode], nthread: int) -> list[dict]:
    """Episodes of one team size, no hooks, on ``nthread`` threads: split round-robin into
    ``nthread`` groups, each group one :func:`_run_batch` on a one-thread Batch of its own,
    the groups on Python threads at once (MuJoCo's step and the compiled control step run
    without the GIL). One Batch of ``nthread`` threads ends each 5-step call when its
    slowest thread does, so a core another process holds stalls both (README, Performance:
    `Batch.step` per control step on 2 threads 0.866 of rollout's on 1 with one core busy);
    here each group goes on by itself. A row does not depend on the other episodes of its
    batch (tests/test_batch_mujoco.py: batched rows equal serial runs to the bit), so the
    rows are the same as one Batch's, in the order given."""
    n = len(episodes)
    groups = [list(range(g, n, nthread)) for g in range(min(nthread, n))]
    out: list = [None] * n
    with ThreadPoolExecutor(len(groups), thread_name_prefix="pe-mujoco-batch") as pool:
        futures = [pool.submit(_run_batch, [episodes[i] for i in g], 1) for g in groups]
        for g, f in zip(groups, futures, strict=True):
            for i, row in zip(g, f.result(), strict=True):
                out[i] = row
    return out


#: Keys a team's metrics row adds (N > 1): the team's size, the pursuer (0-based) that
#: captured or breached (-1: none), the smallest range of any pair (m), and the teammate
#: chassis contacts (pe_mujoco.engines.mujoco.episode.teammates): how many, their summed
#: normal impulse (N s) and largest normal force (N).
TEAM_KEYS = ("n_pursuers", "captured_by", "breached_by", "team_min_range",
             "teammate_contacts", "teammate_impulse_n_s", "teammate_peak_force_n")  # fmt: skip


def _hold(
    batch: Batch, ri, ids, nsub: int, near, mates, m, scratch, phys_hooks, t: float, ends
) -> set[int]:
    """One hold interval (``nsub`` physics steps) of the running simulations ``ri``, the same
    in both control paths: step by step while a per-physics-step hook listens or a team has
    two pursuers near (``near``: their simulations; their contacts are read every step),
    else one ``Batch.step`` of ``nsub`` steps over ``ids`` (None: every simulation).

    A simulation whose step raises ends with status "error" at time ``t`` (s): ``ends`` is
    (status, message, end_time, stepped), written for it. Returns the failed simulations."""
    try:
        if phys_hooks or near:
            for _ in range(nsub):
                batch.step(ids=ri, nstep=1)
                for i in near:
                    mates[i].read(m, batch.get_data(i, scratch))
                for h in phys_hooks:
                    h.physics_step(batch, ri)
        else:
            batch.step(ids=ids, nstep=nsub)
    except SimulationError as err:
        status, message, end_time, stepped = ends
        failed = {int(i) for i in err.ids}
        for i in failed:
            status[i] = rules.ERROR
            message[i] = batch.error(i) or str(err)
            end_time[i] = t
            stepped[i] = False
        return failed
    return set()


def _run_batch(episodes: list[BatchEpisode], nthread: int = 1, hooks=()) -> list[dict]:
    """:func:`run_batch` of episodes of one team size; the tyre
    (pe_mujoco.engines.mujoco.tyre) runs first among the hooks."""
    t_wall0 = time.perf_counter()
    n = len(episodes)
    cfgs = [e.config for e in episodes]
    team = episodes[0].scenario.n_pursuers
    sp = _scene(cfgs[0], team)
    m = sp.model
    plans = [build_plan(e.scenario, e.config, e.seed, sp.timestep) for e in episodes]
    dt_c = plans[0].control_dt
    nsub = plans[0].nsub
    batch = Batch(m, n, nthread=nthread, persistent=True)
    _expand_model_fields(batch, sp, cfgs)
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    warning = batch.warning

    # --- the plans' start states; each episode's controller as the serial kernel's
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    write_start(qpos, qvel, ctrl, sp.robots, plans)
    batch.forward()
    # the compiled control step (episode.lane chooses; before the hooks and the monitor,
    # which take their compiled forms on that lane), or None: the Python path
    pk = None
    if lane.choose(sum(p.n_samples for p in plans)):
        from pe_mujoco.engines.mujoco.episode import compiled

        pk = compiled.pack(plans, sp, ctrl)
    hooks = (BatchTyreHook(compiled.batch_tyre_step if pk is not None else None), *hooks)
    # every physics step, from sensor histories; each episode's envelope from its friction
    mu = [max([c.floor_friction] + [p.friction for p in c.low_friction_patches]) for c in cfgs]
    tau = np.array([c.torque_limit_nm for c in cfgs])
    monitor = PlausibilityMonitor(
        m, nsim=n, mu=np.array(mu), robot=sp.robot_spec, torque_limit_nm=tau
    )
    physical = _PhysicalMetrics(
        sp,
        [c.motor_kv for c in cfgs],
        [c.torque_limit_nm for c in cfgs],
        gather=compiled.gather_metrics if pk is not None else None,
    )
    history = batch.bind("history")
    stepped = np.zeros(n, dtype=bool)
    for h in hooks:
        h.start(plans, batch, sp)
    phys_hooks = [h for h in hooks if h.per_physics_step]
    sample_hooks = [h for h in hooks if h.wants_samples]
    names = plans[0].robot_names  # scene order: the set points' columns are ctrl's
    act_cols = np.concatenate([sp.robots[r].actuators for r in names])
    measured = any(p.measured_opponent_speed for p in plans)
    controllers = None if pk is not None else [
        _controller(p, sp.robots, ctrl[i]) for i, p in enumerate(plans)
    ]  # fmt: skip

    # --- per episode: end, sampled figures (Python floats, as the serial kernel's logs)
    status: list[str | None] = [None] * n
    ended_by: list[int | None] = [None] * n
    message = [""] * n
    t_event = [math.nan] * n
    end_time = [0.0] * n
    rho_min_seen = [math.inf] * n
    rho_max_seen = [-math.inf] * n
    team_min = [math.inf] * n
    final = [(math.nan, math.nan, math.nan)] * n
    ends = (status, message, end_time, stepped)  # what _hold writes for a failed step
    n_samples = [0] * n
    rho_prev = [[0.0] * team] * n
    active = list(range(n))
    pursuer_geoms = [r.chassis_geom for r in sp.pursuers]
    touch = [_BatchTouch(batch, i, pursuer_geoms, sp.evader.chassis_geom) for i in range(n)]
    mates = [TeammateContacts(p, sp) for p in plans] if team > 1 else None
    scratch = mujoco.MjData(m) if team > 1 else None
    bad_warnings = np.array(rules.DIVERGENCE_WARNINGS, dtype=np.intp)
    adr = [int(sp.robots[r].qpos) for r in names]
    p_adr = [int(r.qpos) for r in sp.pursuers]
    isfinite = math.isfinite
    end_status, event_time, DIVERGED = rules.end_status, rules.event_time, rules.DIVERGED

    k = 0
    ids = np.arange(n, dtype=np.int64)
    acols = act_cols.astype(np.int64)
    if pk is not None:
        stepped[:] = True  # every step below updates it only where ids shrink
    while pk is not None:  # the compiled control step (episode.compiled)
        t = k * dt_c
        if compiled.step(pk, k, t, qpos, qvel, warning, bad_warnings, ids, touch, ctrl, acols):
            st = pk.ist[ids, compiled.ST]
            for i in ids[st == compiled.S_DIVERGED].tolist():
                status[i], end_time[i] = DIVERGED, t
                message[i] = rules.divergence_message(pk.finite(i), warning[i, bad_warnings, 1])
            sampled = ids[st != compiled.S_DIVERGED]
            running = ids[st == compiled.S_NONE]
        else:
            sampled = running = ids
        ends = {}
        if len(running) < len(sampled):
            for i in sampled[pk.ist[sampled, compiled.ST] != compiled.S_NONE].tolist():
                stn, by = pk.status(i), int(pk.ist[i, compiled.BY])
                status[i], end_time[i], ended_by[i] = stn, t, (None if by < 0 else by)
                j_end = max(0, by)
                te = event_time(plans[i], stn, k, float(pk.fs[i, pk.RP + j_end]),
                                float(pk.fs[i, pk.ERR + 3 * j_end]))  # fmt: skip
                t_event[i] = math.nan if te is None else te
                ends[i] = (stn, t_event[i])
        R = team + 1
        if len(sampled):
            physical.record_compiled(qpos, qvel, ctrl, sampled, pk.out, 4 * R)
            if hooks:
                for h in hooks:
                    h.control_step(k, batch, sampled)
                if sample_hooks:
                    e, o = pk.fs[sampled], pk.out[sampled]
                    logged = np.concatenate((e[:, pk.ERR : pk.ERR + 3], o[:, 2 * R : 2 * R + 4],
                                             o[:, 4 * R : 4 * R + 2]), axis=1)  # fmt: skip
                    for h in sample_hooks:
                        h.samples(k, sampled, logged, ends)
        if not len(running):
            break
        near = []
        if mates is not None and plans[0].teammate_range is not None:
            for i in running.tolist():
                q = qpos[i]
                if mates[i].near([(q[a], q[a + 1]) for a in p_adr]):
                    near.append(i)
        ri = running
        if len(ri) < len(ids):
            stepped[:] = False
            stepped[ri] = True
        ids = running
        # ids None when every simulation runs: Batch.step has no ids to check
        failed = _hold(batch, ri, None if len(ri) == n else ri.astype(np.int32), nsub, near,
                       mates, m, scratch, phys_hooks, t, ends)  # fmt: skip
        if failed:
            ids = np.array([i for i in running.tolist() if i not in failed], dtype=np.int64)
        monitor.record(history, stepped)
        k += 1
    if pk is not None:
        rho_min_seen, rho_max_seen = pk.fs[:, 0].tolist(), pk.fs[:, 1].tolist()
        team_min = pk.fs[:, 2].tolist()
        final = pk.fs[:, pk.FIN : pk.FIN + 3].tolist()
        n_samples = pk.ist[:, compiled.NSAMP].tolist()

    while pk is None:  # the Python path: the same step per episode on Python floats
        t = k * dt_c
        Q = qpos.tolist()
        V = qvel.tolist() if measured else None
        bad = warning[:, bad_warnings, 1].any(axis=1).tolist()  # counters, >= 0
        running, out, sat, sampled, near = [], [], [], [], []
        logged, ends = [], {}  # for sample hooks: what the serial kernel logs, and the ends
        # --- per episode, the serial kernel's step (rules.end_status on the true sample,
        # then the controller on the measured one): Python floats, the math module
        for i in active:
            c = controllers[i]
            q = Q[i]
            poses, errors, rhos, check = true_sample(q, adr, c.polars)
            err = errors[0]
            finite = isfinite(check)
            st, by = end_status(c.plan, k, rhos, bad[i] or not finite, touch[i])
            if st == DIVERGED:  # MuJoCo's reset state: not a sample of this run
                status[i], end_time[i] = st, t
                message[i] = rules.divergence_message(finite, warning[i, bad_warnings, 1])
                continue
            sampled.append(i)
            n_samples[i] += 1
            rho = err[0] if team == 1 else rhos[0]
            if rho < rho_min_seen[i]:
                rho_min_seen[i] = rho
            if rho > rho_max_seen[i]:
                rho_max_seen[i] = rho
            if team > 1:
                team_min[i] = min(team_min[i], *rhos)
            final[i] = errors[0]
            # the laws at every sample, the last one included (the serial kernel logs them)
            cmds = c.commands(k, t, poses, errors, V[i] if measured else None)
            if st is None:
                set_points, saturated = c.set_points(k, cmds)
                running.append(i)
                out.append(set_points)
                sat.append(saturated)
                rho_prev[i] = rhos
                if mates is not None and mates[i].near([(q[a], q[a + 1]) for a in p_adr]):
                    near.append(i)
                if sample_hooks:
                    logged.append((*errors[0], *cmds[:4], *saturated[:2]))
                continue
            status[i], end_time[i], ended_by[i] = st, t, by
            j_end = 0 if by is None else by
            te = event_time(c.plan, st, k, rho_prev[i][j_end], rhos[j_end])
            t_event[i] = math.nan if te is None else te
            if sample_hooks:
                logged.append((*errors[0], *cmds[:4], False, False))
                ends[i] = (st, t_event[i])
        if running:
            ctrl[np.array(running)[:, None], act_cols] = out
        if sampled:
            physical.record(qpos, qvel, ctrl, sampled, running, sat)
            if hooks:
                ai = np.array(sampled, dtype=np.intp)
                for h in hooks:
                    h.control_step(k, batch, ai)
                for h in sample_hooks:
                    h.samples(k, ai, logged, ends)
        if not running:
            break
        ri = np.array(running, dtype=np.intp)
        stepped[:] = False
        stepped[ri] = True
        active = running
        failed = _hold(batch, ri, ri, nsub, near, mates, m, scratch, phys_hooks, t, ends)
        if failed:
            active = [i for i in running if i not in failed]
        monitor.record(history, stepped)
        k += 1

    wall = time.perf_counter() - t_wall0
    n_samples = np.array(n_samples, dtype=np.intp)
    share = n_samples / max(1, int(n_samples.sum()))
    if mates is not None:  # a teammate's push: its derived allowance (plausibility.Envelope)
        for i, mt in enumerate(mates):
            monitor.allow_collision(i, collision_moment(mt.close()))
    plausibility = monitor.results()
    figures = physical.results(n_samples)
    out = []
    for i in range(n):
        warn = {
            mujoco.mjtWarning(j).name: int(warning[i, j, 1])
            for j in range(warning.shape[1])
            if warning[i, j, 1]
        }
        captured, breached = rules.outcome(status[i], plans[i].role)
        row = {
            "status": status[i],
            "message": message[i],
            "captured": bool(captured),
            "event_time": float(t_event[i]),
            "end_time": float(end_time[i]),
            "min_range": float(rho_min_seen[i]) if n_samples[i] else math.nan,
            "max_range": float(rho_max_seen[i]) if n_samples[i] else math.nan,
            "final_rho": float(final[i][0]),
            "final_delta": float(final[i][1]),
            "final_gamma": float(final[i][2]),
            **{name: float(v[i]) for name, v in figures.items()},
            "warnings": ";".join(f"{k_}={v_}" for k_, v_ in sorted(warn.items())),
            "wall_time_s": float(wall * share[i]),
            **plausibility[i],
        }
        if team > 1:
            events = mates[i].close()
            by = ended_by[i]
            row.update({
                "n_pursuers": team,
                "captured_by": by if captured and by is not None else -1,
                "breached_by": by if breached and by is not None else -1,
                "team_min_range": float(team_min[i]) if n_samples[i] else math.nan,
                "teammate_contacts": len(events),
                "teammate_impulse_n_s": float(sum(e["impulse_n_s"] for e in events)),
                "teammate_peak_force_n": float(max((e["peak_force_n"] for e in events),
                                                   default=0.0)),
            })  # fmt: skip
        out.append(row)
    for h in hooks:
        for row, extra in zip(out, h.finish(n_samples), strict=True):
            row.update(extra)
    return out


class _BatchTouch:
    """rules.chassis_touch of pursuer j and the evader in one simulation of a Batch, as a
    callable of j."""

    def __init__(self, batch: Batch, i: int, g_pursuers, g_e: int) -> None:
        self.batch, self.i, self.g_p, self.g_e = batch, int(i), list(g_pursuers), g_e

    def __call__(self, j: int) -> bool:
        return rules.chassis_touch(self.batch.get_data(self.i), self.g_p[j], self.g_e)
