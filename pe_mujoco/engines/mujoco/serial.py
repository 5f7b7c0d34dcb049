"""The fast MuJoCo episode loop: a scenario's laws driving two physical robots.

:func:`simulate_mujoco` builds the scene (pe_mujoco.engines.mujoco.arena), then at the control rate
reads
both poses, forms the relative polar errors (eq. (2), unwrapped), evaluates the agent's law
and the opponent's strategy, maps each (v, omega) through its robot's wheel layer
(pe_mujoco.engines.mujoco.wheel_layer), writes the wheel set points and advances the physics by
``round(1 / (control_rate_hz * timestep))`` sub-steps in one ``mj_step`` call (zero-order
hold). It returns a :class:`pe_mujoco.spec.trajectory.Trajectory` sampled at the control rate with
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

A team (issue 21: ``team.n`` or ``[[pursuers]]``, N = 2..8) runs in the same loop on a scene
of N + 1 robots (pursuer, evader, pursuer2 .. pursuerN): every pursuer's law or strategy on
its own pair's errors, the evader's through the threat rule
(pe_mujoco.engines.mujoco.episode.threat), capture (or a breach) by any pursuer; the
Trajectory is pe_mujoco.spec.trajectory's team format: pair 0's series in the usual fields,
``extra`` adds ``team_pursuer_pose`` (N_t, N, 3), ``team_rho``, ``team_delta``,
``team_gamma``, ``team_reorientation_error`` (N_t, N), ``team_cmd_pursuer`` (N_t, N, 2),
``team_target`` (N_t,) and every series above for pursuer i >= 1 as ``pursuer{i+1}_*``;
``meta`` adds ``n_pursuers``, ``captured_by``, ``breached_by``, ``evader_rule`` and
``teammate_contacts`` (pe_mujoco.engines.mujoco.episode.teammates). One pursuer is the
one-on-one run, bit for bit.

Every decision (capture radius, control grid, start state, noise, latency, opponent table)
comes from the episode's :class:`pe_mujoco.engines.mujoco.episode.EpisodePlan`, and every end check
from
:mod:`pe_mujoco.engines.mujoco.episode.rules`, which the batched kernel and the composer task use
too. The
hot loop does no name lookups and no per-step allocation beyond Python floats: addresses are
cached in :class:`pe_mujoco.engines.mujoco.physics.ScenePhysics` and logs are preallocated in
chunks. The control step and the logs of a sample are one compiled call
(:func:`pe_mujoco.engines.mujoco.episode.compiled.serial_step`, the batched kernel's step for
one episode) where the process runs the compiled lane (:mod:`pe_mujoco.engines.mujoco.episode.
lane`: by the work it has, or ``PE_MUJOCO_COMPILED``) and the scenario's law has a compiled
form; else the Python path (:class:`pe_mujoco.engines.mujoco.episode.controller.Controller`),
the same numbers. Hooks
(:class:`pe_mujoco.engines.mujoco.episode.EpisodeHook`) observe each control (or physics) step.

:class:`pe_mujoco.spec.config.MujocoConfig` (re-exported here) holds the options of the model and
the wheel layer (``Scenario.mujoco``). :func:`physical_summary` reduces a run to its physical
figures.
"""

from __future__ import annotations

import errno
import math
import os
import signal

import mujoco
import numpy as np

from pe_mujoco.engines.mujoco.episode import lane, rules
from pe_mujoco.engines.mujoco.episode.controller import Controller, true_sample
from pe_mujoco.engines.mujoco.episode.plan import build_plan
from pe_mujoco.engines.mujoco.episode.scene import build_physics, scene_for  # noqa: F401 - re-exported
from pe_mujoco.engines.mujoco.episode.teammates import TeammateContacts
from pe_mujoco.engines.mujoco.plausibility import (
    PlausibilityHook,
    collision_moment,
    figures_of,
    no_reduction,
)
from pe_mujoco.engines.mujoco.series import SERIES, RobotBlock
from pe_mujoco.engines.mujoco.tyre import TyreHook
from pe_mujoco.engines.mujoco.wheel_layer import WheelLayer, wheel_layer_config
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.config import (  # noqa: F401 - re-exported
    MujocoConfig,
    capture_radius,
    effective_scenario,
    mujoco_config,
)
from pe_mujoco.spec.errors import DiskFull, UserError
from pe_mujoco.spec.files import is_disk_full
from pe_mujoco.spec.metrics import PHYSICAL_METRICS, reduce_series
from pe_mujoco.spec.trajectory import Trajectory


class Episode:
    """One scenario on one compiled scene; :meth:`run` returns the Trajectory.

    ``physics`` (a (dm_control Physics, ScenePhysics) pair from :func:`build_physics`) may
    be passed to reuse a compiled model; it must have been built from the same config.
    ``hooks`` are :class:`pe_mujoco.engines.mujoco.episode.EpisodeHook` observers. ``log_dir``: a
    folder
    where a run of more than :data:`SPILL_SAMPLES` control samples streams its logs
    (:class:`LogSpill`), so its memory does not grow with t_final; the returned
    Trajectory's series are then read-only memory maps of files in ``log_dir`` (keep the
    folder while the Trajectory is used; :func:`pe_mujoco.studies.runs.run_to_dir` removes it once
    ``trajectory.npz`` is written).
    """

    def __init__(
        self, scenario, config: MujocoConfig | None = None, seed: int = 0, physics=None,
        hooks=(), log_dir=None,
    ) -> None:  # fmt: skip
        cfg = mujoco_config(scenario) if config is None else config
        n = scenario.n_pursuers
        self.dm_physics, self.sp = build_physics(cfg, n) if physics is None else physics
        if self.sp.n_pursuers != n:
            raise ValueError(f"the physics passed has {self.sp.n_pursuers} pursuers, the "
                             f"scenario {n}")  # fmt: skip
        self.plan = build_plan(scenario, cfg, seed, self.sp.timestep)
        self.config, self.scenario, self.seed = cfg, self.plan.scenario, self.plan.seed
        self.nsub = self.plan.nsub
        self._layers: dict[str, WheelLayer] | None = None  # built when first asked for
        self.agent, self.opponent = self.plan.agent, self.plan.opponent
        self.log_dir = log_dir
        self.user_hooks = list(hooks)

    @property
    def layers(self) -> dict[str, WheelLayer]:
        """{robot name: its WheelLayer} (the Python control step's; the compiled step packs
        its own from the plan), built on first use and set to the start commands."""
        if self._layers is None:
            wl_cfg = wheel_layer_config(self.config)
            self._layers = {name: WheelLayer(wl_cfg) for name in self.plan.robot_names}
            for name, layer in self._layers.items():
                layer.reset(*self.plan.start_commands[name])
        return self._layers

    def reset(self) -> None:
        """The plan's start state (every robot at its pose, rolling unless at rest; the wheel
        layers, once built, at the start commands)."""
        self.plan.start(self.sp, self._layers)

    def run(self, interruptible: bool = False) -> Trajectory:
        """Run to the end status. ``interruptible``: Ctrl-C (KeyboardInterrupt) ends the run
        with status ``interrupted`` and the samples completed so far (else it propagates).

        With the compiled step and no Python to run per sample (no caller's hooks, no
        per-physics-step hook) the loop itself is compiled
        (:func:`pe_mujoco.engines.mujoco.episode.compiled.serial_run`: the step and MuJoCo's
        ``mj_step`` from numba, returning to Python at full logs, every PLAN_BLOCK samples
        (the opponent table's and noise's window: :func:`~pe_mujoco.engines.mujoco.episode.
        compiled.serial_window`) and every RUN_LIMIT samples, the monitor's series handed
        over at each return; a team's sample where two pursuers are near, or while a
        teammate contact is open, is Python's: its hold reads their contacts every physics
        step); the same numbers as per sample."""
        self.reset()
        plan, sp = self.plan, self.sp
        m, d = sp.model, sp.data
        nsub, dt_c, n_max = plan.nsub, plan.control_dt, plan.n_samples
        spill = None
        if self.log_dir is not None and n_max > SPILL_SAMPLES:
            spill = LogSpill(self.log_dir)
        # every run: the tyre (pe_mujoco.engines.mujoco.tyre) acts on the friction rows first,
        # then contact plausibility is measured (pe_mujoco.engines.mujoco.plausibility)
        plausibility = PlausibilityHook(log=spill)
        self.hooks = [TyreHook(), plausibility, *self.user_hooks]

        # logs: LOG_CHUNK samples; in memory they double when full (up to n_max), so memory
        # follows the samples actually logged, not t_final; spilled, each full chunk is
        # reduced to the trajectory's series and appended to the files, then reused
        cap = LOG_CHUNK if spill is not None else min(n_max, LOG_CHUNK)
        n = plan.n_pursuers
        names = plan.robot_names  # scene order: pursuer, evader, pursuer2 ..
        POL = np.empty((cap, 3 * n))  # every pair's (rho, delta, gamma), pursuer order
        # the state the series read, robot-major: each robot's freejoint qpos (x y z qw qx
        # qy qz) and its freejoint qvel (v, omega) and wheel speeds, (robot, column, sample):
        # each is then a contiguous row for _Series, and a sample writes 30 doubles, not
        # the whole qpos and qvel
        LCOL = _state_columns(sp, plan.robot_names)
        QPOS = np.empty((len(LCOL), 7, cap))
        QVEL = np.empty((len(LCOL), LCOL.shape[1] - 7, cap))
        CMD = np.empty((cap, 2 * (n + 1)))  # every robot's law output (v, omega), scene order
        CTRL = np.empty((cap, m.nu))
        SAT = np.zeros((cap, n + 1))  # every robot's wheel layer saturated, scene order
        TGT = np.zeros(cap)  # the evader's target (the threat rule)
        logs = [POL, QPOS, QVEL, CMD, CTRL, SAT, TGT]
        series = _Series(self)

        qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
        robots = [sp.robots[r] for r in names]
        adr = [r.qpos for r in robots]  # freejoint qpos address of each robot, scene order
        p_adr = [sp.robots[r].qpos for r in plan.pursuer_names]
        ctrl_cols = [int(a) for r in robots for a in r.actuators]  # set points' columns
        # the scene's actuators are the robots' wheels in scene order: ctrl is the set points
        assert ctrl_cols == list(range(m.nu))
        # the controller step (measured errors, laws, wheel layers, latency ring), the
        # batched kernel's too; the latency ring starts filled with the rolling set points
        start = tuple(ctrl[c] for c in ctrl_cols)
        pk = None  # the compiled step (episode.lane chooses), or None: the Python path
        if lane.choose(plan.n_samples):
            from pe_mujoco.engines.mujoco.episode import compiled

            pk = compiled.pack([plan], sp, ctrl, compiled.serial_window(plan.n_samples))
        if pk is None:
            controller = Controller(plan, self.layers, start,
                                    {r: sp.robots[r].qvel for r in names})  # fmt: skip
            polars, commands, set_points = (controller.polars, controller.commands,
                                            controller.set_points)  # fmt: skip
        else:
            Q1, V1 = qpos.reshape(1, -1), qvel.reshape(1, -1)  # views, C order
            ids1 = np.zeros(1, np.int64)
            wnum = d.warning.number  # live view of the warning counters
            badw = np.array(rules.DIVERGENCE_WARNINGS, dtype=np.intp)
            fs, ist, out = pk.fs, pk.ist, pk.out
            # the compiled step's arguments before the logs (the same at every call)
            head = (Q1, V1, wnum, badw, pk.bad, ids1, fs, ist, pk.fp, pk.ip, pk.fifo, pk.tab,
                    pk.noise, out, pk.ws, ctrl)  # fmt: skip
            e0, e1, rp = pk.ERR, pk.ERR + 3 * n, pk.RP
            sstep, NONE, PENDING = compiled.serial_step, compiled.S_NONE, compiled.S_PENDING
            window = pk.window  # the run's samples up to PLAN_BLOCK: one refill
        isfinite = math.isfinite
        step = mujoco.mj_step
        end_status, DIVERGED = rules.end_status, rules.DIVERGED
        touching = _Touch(d, [r.chassis_geom for r in sp.pursuers], sp.evader.chassis_geom)
        mates = TeammateContacts(plan, sp) if n > 1 else None
        # rules.diverged in plain Python: the divergence warnings' counters (live views)
        w0, w1, w2, w3 = (d.warning[w] for w in rules.DIVERGENCE_WARNINGS)

        hooks = self.hooks
        phys_hooks = [h for h in hooks if h.per_physics_step]

        def hold() -> None:
            # one hold interval (nsub physics steps) of both control paths: step by step
            # while a per-physics-step hook listens or two pursuers are near (their
            # contacts are read every step; the pursuers' positions at the sample), else in
            # one call
            near = mates is not None and mates.near([(qpos[a], qpos[a + 1]) for a in p_adr])
            if phys_hooks or near:
                for _ in range(nsub):
                    step(m, d)
                    if near:
                        mates.read(m, d)
                    for h in phys_hooks:
                        h.physics_step(sp)
            else:
                step(m, d, nsub)

        for h in hooks:
            h.start(plan, sp)
        if pk is not None:  # the compiled step does the tyre's and the monitor's sample too
            tyre_state = hooks[0].kernel_state()
            monitor = getattr(plausibility, "monitor", None)  # (a bench may replace the hook)
            # the monitor's record reduced in the step, on the history in place (no monitor:
            # no robot, no record); hcap: the records its series hold between hand-overs
            # handed over at each return of the compiled loop (at most RUN_LIMIT samples)
            reduction = (no_reduction() if monitor is None
                         else monitor.direct_reduction(compiled.RUN_LIMIT))  # fmt: skip
            hj, hcap = 0, 0 if monitor is None else reduction[8].shape[2]
            user_hooks = hooks[2:]  # the caller's, called here
            H1 = d.history.reshape(1, 1, -1)  # (k = 1, one simulation, nhistory): a view
            gather = (*tyre_state, H1, np.ones((1, 1), np.bool_), *reduction)
            # the loop itself compiled (compiled.serial_run: mj_step called from numba)
            # unless Python runs per sample: the caller's hooks, a per-physics-step hook; a
            # team's samples where two pursuers are near (their contacts are read every
            # physics step) or a teammate contact is still open are Python's too
            fast = None
            if not user_hooks and not phys_hooks:
                fn, why = compiled.mj_step_address()
                if fn is None:
                    compiled.serial_loop_note(why)
                else:
                    fast = (fn, m._address, d._address, nsub, dt_c, compiled.RUN_LIMIT,
                            window)  # fmt: skip
            near_r = 0.0 if mates is None or mates.range is None else float(mates.range)
            arena_cap = ARENA_SHARE * m.narena
            padr = np.array(p_adr, dtype=np.int64)
            srun, MORE, NEAR = compiled.serial_run, compiled.S_MORE, compiled.S_NEAR

        status = by = None
        full: DiskFull | None = None  # set when the streamed logs filled the disk
        rhos = rhos_prev = [0.0] * n
        k = 0  # control sample
        j = 0  # its row in the logs (k - base)
        base = 0  # first sample of the logs (spilled: samples before it are on disk)
        try:
            while True:
                if j == cap:
                    if spill is None:
                        with _no_sigint():
                            cap = min(n_max, 2 * cap)
                            logs = [
                                _grown(a, cap, ax) for a, ax in zip(logs, _SAMPLE_AXES, strict=True)
                            ]
                            POL, QPOS, QVEL, CMD, CTRL, SAT, TGT = logs
                    else:
                        with _no_sigint():  # a chunk is written whole
                            spill.write(series(base, cap, *logs))
                            base += cap
                            j = 0
                            SAT[:] = 0.0
                t = k * dt_c
                if pk is not None:  # the compiled step and the logs (episode.compiled)
                    row = k % window
                    if row == 0:
                        pk.refill(k, [0])
                    if fast is not None and d.maxuse_arena + d.maxuse_stack > arena_cap:
                        compiled.serial_loop_note(
                            f"a run used more than {ARENA_SHARE:.0%} of "
                            "MuJoCo's arena (<size memory=...> sets it)"
                        )
                        fast = None  # the rest of the run: a MuJoCo error is an exception
                    if fast is not None and not (mates is not None and mates.open):
                        # samples k, k + 1, .. until Python is due
                        s_, k, j, hj = srun(*fast, k, cap, hcap, *head, j, QPOS, QVEL, POL, CMD,
                                            CTRL, SAT, TGT, LCOL, *gather, hj, near_r,
                                            padr)  # fmt: skip
                        if s_ == MORE:  # samples before k done; the logs, window, monitor
                            if hj:  # the monitor's series so far, at every return
                                monitor.reduced(hj)
                                hj = 0
                            continue
                        if s_ == NEAR:  # sample k's step done, its record counted: the
                            if hcap and hj == hcap:  # hold with the teammates' contacts read
                                monitor.reduced(hj)
                                hj = 0
                            hold()
                            k += 1
                            j += 1
                            continue
                        t, row = k * dt_c, k % window  # sample k's step returned s_
                    else:
                        s_ = sstep(k, t, row, *head, j, QPOS, QVEL, POL, CMD, CTRL, SAT, TGT,
                                   LCOL, *gather, hj)  # fmt: skip
                    if s_ != NONE:
                        if s_ == PENDING:  # a chassis contact may end it: MuJoCo's contacts
                            compiled.resolve_pending(pk, 0, k, touching)
                            s_ = sstep(k, t, row, *head, j, QPOS, QVEL, POL, CMD, CTRL, SAT,
                                       TGT, LCOL, *gather, hj)  # fmt: skip
                        if s_ == compiled.S_BADCMD:  # a non-finite command: raises
                            compiled.check_commands(pk, ids1, k)
                        if s_ == compiled.S_DIVERGED:
                            status, by = DIVERGED, None
                            break
                        if s_ != NONE:
                            status, b_ = pk.status(0), int(ist[0, compiled.BY])
                            by = None if b_ < 0 else b_
                            if k and hcap:
                                hj += 1
                            for h in user_hooks:
                                h.control_step(k, sp)
                            break
                    if k and hcap:  # the step reduced the monitor's record into column hj
                        hj += 1
                        if hj == hcap:
                            monitor.reduced(hj)
                            hj = 0
                    if user_hooks:
                        for h in user_hooks:
                            h.control_step(k, sp)
                    hold()
                    k += 1
                    j += 1
                    continue
                q = qpos.tolist()
                poses, errors, rhos, check = true_sample(q, adr, polars)
                flat = [v for e in errors for v in e]
                QPOS[:, :, j] = qpos[LCOL[:, :7]]
                QVEL[:, :, j] = qvel[LCOL[:, 7:]]
                POL[j] = flat
                bad = w0.number or w1.number or w2.number or w3.number
                status, by = end_status(plan, k, rhos, bad or not isfinite(check), touching)
                if status == DIVERGED:  # no laws on MuJoCo's reset state
                    break
                # --- laws (on the measured errors), wheel layers, latency: the controller
                cmds = commands(k, t, poses, errors, qvel)
                CMD[j] = cmds
                TGT[j] = controller.target
                if status is not None:
                    CTRL[j] = ctrl
                    for h in hooks:
                        h.control_step(k, sp)
                    break
                out, sat = set_points(k, cmds)
                ctrl[:] = out
                CTRL[j] = ctrl
                for r, s_ in enumerate(sat):
                    if s_:
                        SAT[j, r] = 1.0
                if hooks:
                    for h in hooks:
                        h.control_step(k, sp)
                hold()
                rhos_prev = rhos
                k += 1
                j += 1
        except KeyboardInterrupt:
            if not interruptible or k == 0:
                raise
            status, by = rules.INTERRUPTED, None
            k -= 1  # samples 0 .. k - 1 are complete; sample k may not be
        except DiskFull as e:
            full = e

        if pk is not None:  # the ranges at the end and at the last sample that went on
            if monitor is not None:
                monitor.reduced(hj)  # the records reduced since the last hand-over
            rhos = fs[0, e0:e1:3].tolist()
            rhos_prev = fs[0, rp : rp + n].tolist() if k else [0.0] * n
        if full is None:
            i_end = 0 if by is None else by
            t_event = rules.event_time(plan, status, k, rhos_prev[i_end], rhos[i_end])
            # a diverged sample holds MuJoCo's reset state (both robots at the origin): not
            # logged
            n = max(1, k) if status == rules.DIVERGED else k + 1
            last = series(base, n - base, *logs)
            if spill is None:
                arrays = last
            else:
                try:
                    spill.write(last)
                except DiskFull as e:
                    full = e
        if full is not None:
            # the disk filled: the run ends with the samples already written (none: it
            # cannot be summarised, the error propagates)
            status, t_event, by = rules.DISK_FULL, None, None
            arrays = spill.arrays()
            n = len(arrays["t"])
            if n == 0:
                spill.close()
                raise full
        elif spill is not None:
            arrays = spill.arrays()
        contacts = None if mates is None else mates.close()
        if contacts:  # a teammate's push: its derived allowance (plausibility.Envelope)
            plausibility.monitor.allow_collision(0, collision_moment(contacts))
        traj = self._trajectory(arrays, series, status, t_event, by, contacts)
        for h in hooks:
            try:
                done = h.finish(n)
            except DiskFull:  # a hook whose streamed series could not be completed
                traj.meta.setdefault("hooks_lost", []).append(type(h).__name__)
                continue
            for key, value in done.items():
                if isinstance(value, np.ndarray) and value.ndim and len(value) == n:
                    traj.extra[key] = value
                else:
                    traj.meta.setdefault("hooks", {})[key] = value
        if spill is not None:
            spill.close()  # the series stay memory-mapped
            traj.meta["log_dir"] = str(spill.folder)
        if full is not None:
            traj.meta["disk_full"] = {"folder": str(spill.folder), "samples": n,
                                      "error": full.strerror}  # fmt: skip
        return traj

    def _trajectory(self, arrays: dict, series, status, t_event, by, contacts) -> Trajectory:
        sc, sp, cfg = self.scenario, self.sp, self.config
        T = arrays["t"]
        captured, breached = rules.outcome(status, sc.role)
        breached = breached or series.breached
        extra = {k[len(_EXTRA) :]: v for k, v in arrays.items() if k.startswith(_EXTRA)}
        fields = {k: v for k, v in arrays.items() if not k.startswith(_EXTRA)}
        meta = {
            "model": "mujoco",
            "scenario": sc.name,
            "seed": self.seed,
            "control_rate_hz": cfg.control_rate_hz,
            "timestep_s": sp.timestep,
            "substeps": self.nsub,
            "end_time": float(T[-1]),
            "event_time": None if t_event is None else float(t_event),
            "mujoco_config": cfg.as_dict(),
            "warnings": sp.warnings(),
        }
        if self.plan.n_pursuers > 1:  # the team's (pe_mujoco.spec.trajectory)
            breached_by = series.breached_by
            if breached and breached_by is None:  # a chassis contact in evasion
                breached_by = by
            meta.update({
                "n_pursuers": self.plan.n_pursuers,
                "captured_by": by if captured else None,
                "breached_by": breached_by if breached else None,
                "evader_rule": self.plan.evader_rule,
                "teammate_contacts": contacts or [],
            })  # fmt: skip
        return Trajectory(
            **fields,
            role=sc.role,
            captured=captured,
            capture_time=float(t_event) if captured else None,
            safety_violated=breached,
            breach_time=float(t_event) if status == rules.SAFETY_BREACH else None,
            status=status,
            extra=extra,
            meta=meta,
        )


#: This kernel runs teams of pursuers (issue 21): pe_mujoco.studies.runs reads it.
TEAMS = True

#: Control samples the logs start with (64 s at 100 Hz, ~3 MB); they double when full, or,
#: spilled, are written out and reused.
LOG_CHUNK = 6400
#: Runs of more control samples than this (1000 s at 100 Hz) stream their logs to
#: ``log_dir`` when one is given (pe-mujoco run gives the run's folder).
SPILL_SAMPLES = 100_000
#: The share of MuJoCo's arena (``narena`` bytes: contacts, constraints and the stack) a run
#: may have used, at its high-water mark, for its next samples to take the compiled loop.
#: A MuJoCo error (an arena or stack overflow) inside the compiled loop ends the process,
#: where the bindings' ``mj_step`` raises ``mujoco.FatalError``; the paper's and the team
#: scenes use at most 0.5 % of their arena, a heavier model of a user's may not.
ARENA_SHARE = 0.5
#: Key prefix of the Trajectory.extra series in the kernel's series dicts (as in the .npz).
_EXTRA = "extra__"


class _no_sigint:
    """Ctrl-C held back (delivered on exit) while a log chunk is grown or written."""

    def __enter__(self):
        if hasattr(signal, "pthread_sigmask"):
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})

    def __exit__(self, *exc):
        if hasattr(signal, "pthread_sigmask"):
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _grown(a: np.ndarray, rows: int, axis: int = 0) -> np.ndarray:
    """``a`` with its sample axis grown to ``rows`` (zeros after its samples)."""
    shape = list(a.shape)
    shape[axis] = rows
    out = np.zeros(shape)
    out[(slice(None),) * axis + (slice(0, a.shape[axis]),)] = a
    return out


#: The sample axis of each log (POL, QPOS, QVEL, CMD, CTRL, SAT, TGT): the state's last.
_SAMPLE_AXES = (0, 2, 2, 0, 0, 0, 0)


def _state_columns(sp, names) -> np.ndarray:
    """(R, 15) int: robot r's (scene order ``names``) freejoint qpos columns (7), then its
    freejoint qvel columns (6) and wheel speed columns (2): where the state logs' rows come
    from."""
    rows = []
    for name in names:
        r = sp.robots[name]
        rows.append([r.qpos + c for c in range(7)] + [r.qvel + c for c in range(6)]
                    + [int(w) for w in r.wheel_qvel])  # fmt: skip
    return np.array(rows, dtype=np.intp)


class _Unwrap:
    """``np.unwrap`` along the last axis of series given in consecutive chunks (each row its
    own series: every robot's yaw at once), bit for bit the same as one call on each whole
    series (the carried correction continues the same running sum, row by row)."""

    def __init__(self) -> None:
        self.last = None  # last raw value of each row of the previous chunk
        self.corr = 0.0  # last cumulative correction of each row (rad)

    def __call__(self, p: np.ndarray) -> np.ndarray:
        if p.shape[-1] == 0:
            return p.copy()
        first = self.last is None
        x = p if first else np.concatenate((self.last[..., None], p), axis=-1)
        dd = np.diff(x, axis=-1)
        keep = ~(np.abs(dd) < math.pi)  # the steps np.unwrap corrects (a NaN's too)
        steps = bool(keep.any())
        if first and not steps:
            # no step of pi or more (most runs' one block): np.unwrap's corrections are all
            # +0.0, so its result is p with p[1:] + 0.0 (which turns a -0.0 into +0.0)
            up = p.astype(float, copy=True)
            up[..., 1:] += 0.0
            if p.shape[-1] > 1:  # the last cumulative correction, as below
                self.corr = np.zeros(p.shape[:-1])
            self.last = p[..., -1]
            return up
        # np.unwrap's correction, elementwise, computed on the corrected steps only (np.mod
        # is most of its cost); the others' is +0.0, as np.unwrap sets them
        ph = np.zeros(dd.shape)
        if steps:
            dk = dd[keep]
            dm = np.mod(dk + math.pi, 2 * math.pi) - math.pi
            np.copyto(dm, math.pi, where=(dm == -math.pi) & (dk > 0))
            ph[keep] = dm - dk
        up = np.array(p, dtype=float)
        if first:
            cs = ph.cumsum(axis=-1)
            up[..., 1:] = p[..., 1:] + cs
        else:
            corr = np.broadcast_to(self.corr, p.shape[:-1])[..., None]  # 0.0 until a step
            cs = np.concatenate((corr, ph), axis=-1).cumsum(axis=-1)[..., 1:]
            up[...] = p + cs
        if cs.shape[-1]:
            self.corr = cs[..., -1]
        self.last = p[..., -1]
        return up


class _Series:
    """The Trajectory's series of a block of the kernel's logs (rows 0 .. rows - 1 of the
    log arrays, samples base ..): elementwise, with the yaw unwrapped across blocks, so the
    series of a run logged in chunks equal those of the run logged at once. A team run
    (N > 1) adds the team series (pe_mujoco.spec.trajectory: ``team_*`` stacked over the
    pursuers, ``team_target``) and pursuer i's model series under ``pursuer{i+1}_*``."""

    def __init__(self, ep: Episode) -> None:
        self.ep = ep
        self.yaw = _Unwrap()  # every robot's yaw, one row each (scene order)
        self.breached = False  # rho <= rho_min at some sample (evasion), any pair
        self.breached_by: int | None = None  # the pair that came within rho_min first

    def __call__(self, base, rows, POL, QPOS, QVEL, CMD, CTRL, SAT, TGT) -> dict[str, np.ndarray]:
        ep = self.ep
        sc, sp, cfg, plan = ep.scenario, ep.sp, ep.config, ep.plan
        POL, CMD, CTRL, SAT, TGT = (a[:rows] for a in (POL, CMD, CTRL, SAT, TGT))
        # the state logs are robot-major already, (robot, column, sample): views of rows
        qa, va = QPOS[:, :, :rows], QVEL[:, :, :rows]  # x y z qw qx qy qz; v, omega, wheels
        T = np.arange(base, base + rows) * plan.control_dt
        n = plan.n_pursuers
        extra: dict[str, np.ndarray] = {}
        names = plan.robot_names
        robots = [sp.robots[name] for name in names]
        R = len(robots)
        # each series below is one numpy call for all robots on contiguous rows (elementwise:
        # the same doubles as robot by robot); what a series returns as it is (yaw rate,
        # wheel speeds) is a copy, as the logs are reused by block
        quat = (qa[:, 3], qa[:, 4], qa[:, 5], qa[:, 6])
        qw, qx, qy, qz = quat
        yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))  # (R, rows)
        yaw = self.yaw(yaw)  # unwrapped across blocks, row by row
        xyyaw = np.stack([qa[:, 0], qa[:, 1], yaw], axis=-1)  # (R, rows, 3), one call
        poses = {name: xyyaw[i] for i, name in enumerate(names)}
        block = RobotBlock(
            quat=quat,
            linvel=(va[:, 0], va[:, 1], va[:, 2]),
            yaw_rate=va[:, 5].copy(),
            wheel=np.ascontiguousarray(va[:, 6:8].transpose(0, 2, 1)),  # (R, rows, 2)
            wheel_cmd=np.stack([CTRL[:, r.actuators] for r in robots]),
            saturated=np.ascontiguousarray(SAT[:, :R].T),
            kv=cfg.motor_kv,
            tau_max=cfg.torque_limit_nm,
        )
        values = {key: series(block) for key, series in SERIES.items()}  # (R, rows, ...)
        for i, name in enumerate(names):  # robot by robot, as the Trajectory lists them
            for key, v in values.items():
                extra[f"{name}_{key}"] = v[i]
        rho, delta, gamma = (POL[:, c::3].copy() for c in range(3))  # (rows, n)
        reo = [
            np.broadcast_to(np.asarray(plan.agents[i].reorientation_error(
                *(np.ascontiguousarray(x[:, i]) for x in (rho, delta, gamma))), dtype=float),
                T.shape)
            for i in range(n)]  # fmt: skip
        if sc.role == "evasion" and sc.rho_min is not None and rows:
            hit = rho <= sc.rho_min
            if not self.breached and np.any(hit):
                first = np.argmax(hit, axis=0)  # first sample of each pair within rho_min
                cand = [i for i in range(n) if hit[first[i], i]]
                self.breached_by = min(cand, key=lambda i: (first[i], rho[first[i], i], i))
            self.breached = self.breached or bool(np.any(hit))
        CMD = CMD.reshape(rows, n + 1, 2)  # (v, omega) of every robot, scene order
        out = {
            "t": T,
            "pursuer_pose": poses[C.PURSUER],
            "evader_pose": poses[C.EVADER],
            "rho": rho[:, 0].copy(),
            "delta": delta[:, 0].copy(),
            "gamma": gamma[:, 0].copy(),
            "cmd_pursuer": CMD[:, 0].copy(),
            "cmd_evader": CMD[:, 1].copy(),
            "reorientation_error": reo[0].copy(),
        }
        if n > 1:
            pursuers = [poses[name] for name in plan.pursuer_names]
            cmd_p = CMD[:, [0, *range(2, n + 1)], :]  # (rows, n, 2): pursuer 1, 2, ..
            extra.update({
                "team_pursuer_pose": np.stack(pursuers, axis=1),
                "team_rho": rho, "team_delta": delta, "team_gamma": gamma,
                "team_cmd_pursuer": cmd_p.copy(),
                "team_reorientation_error": np.stack(reo, axis=1),
                "team_target": TGT.copy(),
            })  # fmt: skip
        out.update({_EXTRA + k: v for k, v in extra.items()})
        return out


class LogSpill:
    """A run's logs streamed to files in ``folder``: one raw float64 file per series
    (``<name>.f64``, rows appended in order), written a block at a time and read back as
    read-only memory maps. What a block appends is committed only once every series has it,
    so a run interrupted mid-write keeps its complete samples. The files are unbuffered:
    a failed write (a full disk) fails at once, with every committed row on file."""

    def __init__(self, folder) -> None:
        from pathlib import Path

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._files: dict = {}
        self._tail: dict[str, tuple] = {}
        self._rows: dict[str, int] = {}  # committed rows per series
        self._blocks: list[str] = []  # the series written by write()

    def _file(self, name: str, tail: tuple):
        f = self._files.get(name)
        if f is None:
            f = self._files[name] = open(self.folder / f"{name}.f64", "wb", buffering=0)  # noqa: SIM115
            self._tail[name], self._rows[name] = tail, 0
        return f

    def append(self, name: str, values: np.ndarray) -> None:
        """Append rows to one series (a hook's series: committed at once)."""
        values = np.ascontiguousarray(values, dtype=float)
        try:
            _write_all(self._file(name, values.shape[1:]), values)
        except OSError as e:
            raise self._error(e) from None
        self._rows[name] += len(values)

    def write(self, block: dict[str, np.ndarray]) -> None:
        """Append one block of rows to each of its series, committed together."""
        try:
            for name, values in block.items():
                values = np.ascontiguousarray(values, dtype=float)
                if name not in self._files:
                    self._blocks.append(name)
                f = self._file(name, values.shape[1:])
                f.seek(self._rows[name] * 8 * math.prod(self._tail[name]))
                f.truncate()
                _write_all(f, values)
        except OSError as e:
            raise self._error(e) from None
        for name, values in block.items():
            self._rows[name] += len(values)

    def _error(self, e: OSError) -> UserError:
        """A failed write: one line naming the folder and how far it got (a :class:`DiskFull`
        for a full disk or quota)."""
        done = min((self._rows[n] for n in self._blocks if n in self._rows), default=0)
        msg = (f"cannot write the run's streamed logs to {str(self.folder)!r} after "
               f"{done:,} control samples: {e.strerror or e}; free disk space or shorten "
               "t_final")  # fmt: skip
        if is_disk_full(e):  # the other write errors stay errors of the run
            return DiskFull(msg, self.folder, done, e.strerror or str(e))
        return UserError(msg)

    def series(self, name: str, n: int, fill: float = math.nan) -> np.ndarray:
        """Series ``name`` as n rows (memory-mapped; padded with ``fill`` when shorter)."""
        f = self._files[name]
        if self._rows[name] < n:
            self.append(name, np.full((n - self._rows[name], *self._tail[name]), fill))
        self._flush(f)
        return np.memmap(f.name, dtype=float, mode="r", shape=(n, *self._tail[name]))

    def _flush(self, f) -> None:
        try:
            f.flush()
        except OSError as e:
            raise self._error(e) from None

    def arrays(self) -> dict[str, np.ndarray]:
        """Every series written by :meth:`write`, memory-mapped, at their committed rows."""
        out = {}
        for name in self._blocks:
            self._flush(self._files[name])
            shape = (self._rows[name], *self._tail[name])
            out[name] = np.memmap(self._files[name].name, dtype=float, mode="r", shape=shape)
        return out

    def close(self) -> None:
        for f in self._files.values():
            f.close()


def _write_all(f, values: np.ndarray) -> None:
    """All of ``values``' bytes to the unbuffered file ``f`` (a raw write may write fewer;
    the next one then raises the error, ENOSPC on a full disk)."""
    view = memoryview(values.tobytes())
    while view:
        wrote = f.write(view)
        if not wrote:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        view = view[wrote:]


class _Touch:
    """rules.chassis_touch(d, g_i, g_e) of pursuer i and the evader as a callable of i
    (built once per run)."""

    def __init__(self, d, g_pursuers, g_e: int) -> None:
        self.d, self.g_p, self.g_e = d, list(g_pursuers), g_e

    def __call__(self, i: int) -> bool:
        return rules.chassis_touch(self.d, self.g_p[i], self.g_e)


def simulate_mujoco(
    scenario, seed: int = 0, config: MujocoConfig | None = None, hooks=(), log_dir=None,
    interruptible: bool = False,
) -> Trajectory:  # fmt: skip
    """Run ``scenario`` on the MuJoCo robots; see the module docstring for ``extra``.

    ``config`` overrides ``scenario.mujoco``. Deterministic: ``seed`` draws the measurement
    noise (seeded opponents take the scenario's own seed) and is recorded in ``meta``.
    ``log_dir`` and ``interruptible``: see :class:`Episode` and :meth:`Episode.run`.
    """
    ep = Episode(scenario, config=config, seed=seed, hooks=hooks, log_dir=log_dir)
    return ep.run(interruptible=interruptible)


def physical_summary(traj: Trajectory) -> dict[str, float]:
    """The physical metrics of a MuJoCo run (pe_mujoco.spec.metrics.PHYSICAL_METRICS): over
    every robot (the name) and of each robot (with a ``pursuer_`` / ``evader_`` prefix, and
    ``pursuer2_`` .. for a team's further pursuers)."""
    ex, out = traj.extra, {}
    names = C.scene_robots(traj.n_pursuers)
    for name, m in PHYSICAL_METRICS.items():
        for role in names:
            out[f"{role}_{name}"] = reduce_series(m, [ex[f"{role}_{m.series}"]])
        out[name] = reduce_series(m, [ex[f"{role}_{m.series}"] for role in names])
    out.update(figures_of(traj))  # contact plausibility (pe_mujoco.engines.mujoco.plausibility)
    return out
