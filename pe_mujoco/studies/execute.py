"""The execution layer of sweeps and falsification: running a group of resolved episodes in
one engine, in a worker process, and returning one raw result dict per episode.

An *episode* here is anything with ``scenario``, ``seed`` and (MuJoCo) ``config``
attributes: a sweep's :class:`pe_mujoco.studies.sweep.resolution.EpisodeTask`, a falsifier's
:class:`pe_mujoco.studies.falsify.evaluate.Candidate`. The runners:

* :func:`_run_kinematic`: the episodes together in one
  :func:`pe_mujoco.engines.kinematic.simulate_batch` (vectorised RK4), their signal verdicts
  streamed (:class:`pe_mujoco.theory.guarantees.StreamingVerdicts`) or their series recorded,
  as :class:`KinematicOptions` says;
* :func:`_run_kinematic_serial`: one episode at a time with the serial integrator
  (:func:`pe_mujoco.engines.kinematic.simulate`, what ``pe-mujoco run`` uses);
* :func:`_run_mujoco`: episodes that share a compiled model in
  :func:`pe_mujoco.engines.mujoco.batch.run_batch` (the batched kernel, the serial kernel's
  numbers to the bit);
* :func:`_run_mujoco_serial`: one episode at a time through the run service
  (:func:`pe_mujoco.studies.runs.run_model`), keeping its whole trajectory.

Raw result keys: status, message, captured, event_time (s), end_time (s), min_range,
max_range (m), final_rho (m), final_delta, final_gamma (rad), wall_time_s, verdicts (the
guarantees' signal verdicts: name -> margin, worst_time, first_violation_time, within) and,
where asked, series (t, rho, delta, gamma, v, omega, v_opp, omega_opp arrays) or trajectory.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pe_mujoco.engines.mujoco.episode.hooks import BatchHook


@dataclass(frozen=True)
class KinematicOptions:
    """How :func:`_run_kinematic` integrates a batch and what it keeps.

    rk_limit, max_dt (s): the batch RK4's step h = clip(rk_limit / stiffness, 1 ms, max_dt)
    (pe_mujoco.engines.kinematic.simulate_batch); stack_opponents: the episodes' knot
    opponents (controllers.strategies.KnotTurnRate) run stacked as one vectorised input, so
    episodes that differ only in their knots batch together; series: record every accepted
    step per episode (raw key ``series``); verdicts: stream the guarantees' signal verdicts
    (global law only)."""

    rk_limit: float = 0.3
    max_dt: float = 0.02
    stack_opponents: bool = False
    series: bool = False
    verdicts: bool = True


#: What sweeps use: the integrator's default step, verdicts streamed, no series kept.
SWEEP_KINEMATIC = KinematicOptions()


def _error_result(e: BaseException) -> dict[str, Any]:
    msg = f"{type(e).__name__}: {e}".replace("\n", " ")
    return {"status": "error", "message": msg[:500], "captured": False}


class _Recorder:
    """simulate_batch observer: every accepted step's (t, rho, delta, gamma) and the two
    robots' commands (v m/s, omega rad/s), per episode."""

    def __init__(self, role: str) -> None:
        self.parts: list[tuple] = []
        self.pursuit = role == "pursuit"

    def __call__(self, idx, t, rho, delta, gamma, cmd_p, cmd_e) -> None:
        ag, op = (cmd_p, cmd_e) if self.pursuit else (cmd_e, cmd_p)
        cols = (t, rho, delta, gamma, ag[0], ag[1], op[0], op[1])
        self.parts.append((np.array(idx), *(np.broadcast_to(a, idx.shape).copy()
                                            for a in cols)))  # fmt: skip

    def series(self, n: int) -> list[tuple[np.ndarray, ...]]:
        """Per episode: t, rho, delta, gamma, v, omega, v_opp, omega_opp."""
        ix = np.concatenate([p[0] for p in self.parts])
        order = np.argsort(ix, kind="stable")  # per episode, in time order
        cols = [np.concatenate([p[c] for p in self.parts])[order] for c in range(1, 9)]
        cuts = np.searchsorted(ix[order], np.arange(1, n))
        return list(zip(*(np.split(c, cuts) for c in cols), strict=True))


class _Observers:
    """Several simulate_batch observers as one."""

    def __init__(self, *obs) -> None:
        self.obs = [o for o in obs if o is not None]

    def __call__(self, *args) -> None:
        for o in self.obs:
            o(*args)


def _run_kinematic(tasks, options: KinematicOptions = SWEEP_KINEMATIC) -> list[dict[str, Any]]:
    """The episodes ``tasks`` (same gains and law; initial poses and, with
    ``options.stack_opponents``, knot inputs may differ) in one batch RK4 run."""
    from controllers.strategies import KnotTurnRate
    from pe_mujoco.engines.kinematic import simulate_batch
    from pe_mujoco.theory.guarantees import StreamingVerdicts

    t0 = time.perf_counter()
    sc = tasks[0].scenario
    if sc.n_pursuers > 1:
        return _run_team_kinematic(tasks)
    P = np.array([t.scenario.pursuer.as_tuple() for t in tasks])
    E = np.array([t.scenario.evader.as_tuple() for t in tasks])
    opp = None
    if options.stack_opponents:
        opps = [t.scenario.make_opponent() for t in tasks]
        opp = KnotTurnRate.stack(opps) if isinstance(opps[0], KnotTurnRate) else None

    # the guarantees' signal verdicts, streamed (no series kept); None for baseline laws
    verdicts = (StreamingVerdicts([t.scenario for t in tasks])
                if options.verdicts and sc.law.kind == "global" else None)  # fmt: skip
    rec = _Recorder(sc.role) if options.series or sc.stl else None
    observer = verdicts if rec is None else _Observers(verdicts, rec)
    try:
        with np.errstate(all="ignore"):
            b = simulate_batch(sc, P, E, observer=observer, opponent=opp,
                               rk_limit=options.rk_limit, max_dt=options.max_dt)  # fmt: skip
    except (ArithmeticError, IndexError) as e:  # an integrator failure, not a bad input
        if len(tasks) > 1:
            raise  # run_task runs the episodes one by one: only the failing one is marked
        msg = f"integrator failed: {type(e).__name__}: {e}".replace("\n", " ")[:500]
        return [{"status": "diverged", "message": msg, "captured": False}]
    series = rec.series(len(tasks)) if rec is not None else None
    wall = (time.perf_counter() - t0) / len(tasks)
    out = []
    for i in range(len(tasks)):
        finite = np.isfinite(b.final_errors[i]).all()
        if b.captured[i]:
            status = "captured"
        elif b.breached[i]:
            status = "safety_breach"
        elif not finite:
            status = "diverged"
        else:
            status = "time_limit"
        end = b.capture_time[i] if b.captured[i] else sc.t_final
        r = {
            "status": status,
            "message": _diverged_message(b, i) if status == "diverged" else "",
            "captured": bool(b.captured[i]),
            "event_time": float(b.capture_time[i]),
            "end_time": float(end),
            "min_range": float(b.min_range[i]),
            "max_range": float(b.max_range[i]),
            "final_rho": float(b.final_errors[i, 0]),
            "final_delta": float(b.final_errors[i, 1]),
            "final_gamma": float(b.final_errors[i, 2]),
            "wall_time_s": wall,
            "verdicts": verdicts.results(i) if verdicts is not None else {},
        }
        if sc.stl:
            t, rho, delta, gamma, v, w, vo, wo = series[i]
            r["stl"] = _stl(sc, t, {"rho": rho, "delta": delta, "gamma": gamma, "v": v,
                                    "omega": w, "v_opp": vo, "omega_opp": wo, "t": t})  # fmt: skip
        if options.series:
            r["series"] = series[i]
        out.append(r)
    return out


def _run_team_kinematic(tasks) -> list[dict[str, Any]]:
    """Teams (issue 21) of one batch in the team RK4 (pe_mujoco.engines.kinematic.
    simulate_team_batch): the team's outcome, pursuer 1's range extremes, every pair's least
    range and the capturing pursuer; no per-sample verdicts (the batch keeps no series: the
    team columns are the row's judgement, pe_mujoco.studies.sweep.rows.team_columns)."""
    from pe_mujoco.engines.kinematic import simulate_team_batch

    t0 = time.perf_counter()
    sc = tasks[0].scenario
    P = np.array([[p.as_tuple() for p in t.scenario.pursuer_poses()] for t in tasks])
    E = np.array([t.scenario.evader.as_tuple() for t in tasks])
    with np.errstate(all="ignore"):
        b = simulate_team_batch(sc, P, E)
    wall = (time.perf_counter() - t0) / len(tasks)
    out = []
    for i in range(len(tasks)):
        finite = bool(np.isfinite(b.min_range[i]).all())
        status = ("captured" if b.captured[i] else "safety_breach" if b.breached[i]
                  else "time_limit" if finite else "diverged")  # fmt: skip
        out.append({
            "status": status,
            "message": "" if finite else "non-finite state (team batch)",
            "captured": bool(b.captured[i]),
            "event_time": float(b.capture_time[i]),
            "end_time": float(b.end_time[i]),
            "min_range": float(b.min_range[i, 0]),
            "max_range": float(b.max_range[i, 0]),
            "final_rho": math.nan, "final_delta": math.nan, "final_gamma": math.nan,
            "wall_time_s": wall,
            "verdicts": {},
            "n_pursuers": sc.n_pursuers,
            "captured_by": int(b.captured_by[i]),
            "breached_by": int(b.breached_by[i]),
            "team_min_range": float(np.min(b.min_range[i])),
        })  # fmt: skip
    return out


def _team_result(tr) -> dict[str, Any]:
    """A team run's keys of a raw result (as the batched kernels give them); {} for N = 1."""
    if tr.n_pursuers == 1:
        return {}
    by, br = tr.meta.get("captured_by"), tr.meta.get("breached_by")
    contacts = tr.meta.get("teammate_contacts") or []
    return {
        "n_pursuers": tr.n_pursuers,
        "captured_by": -1 if by is None else int(by),
        "breached_by": -1 if br is None else int(br),
        "team_min_range": float(np.min(tr.extra["team_rho"])),
        "teammate_contacts": len(contacts),
        "teammate_impulse_n_s": float(sum(c["impulse_n_s"] for c in contacts)),
    }


def _stl(sc, t, sig) -> list[float]:
    """Robustness at t = 0 of each of the scenario's STL properties (``stl = [...]``,
    pe_mujoco.spec.stl) on the signals ``sig`` sampled at ``t`` (s); NaN where the run's
    samples are not finite."""
    from pe_mujoco.spec.stl import robustness

    if not all(np.isfinite(np.asarray(sig[k], float)).all() for k in ("rho", "delta", "gamma")):
        return [math.nan] * len(sc.stl)
    return [robustness(f, t, sig, i) for i, f in enumerate(sc.stl)]


def _trajectory_stl(sc, traj) -> list[float]:
    """:func:`_stl` on a run's Trajectory (the signals pe-mujoco run monitors)."""
    from pe_mujoco.spec.stl import signals

    return _stl(sc, traj.t, signals(traj, sc.role)) if sc.stl else []


def _diverged_message(b, i: int) -> str:
    t = b.diverged_time[i] if b.diverged_time is not None else float("nan")
    where = f" after t = {t:.6g} s" if t == t else ""
    return f"non-finite state{where} (kinematic batch integrator, RK4)"


def _run_kinematic_serial(tasks) -> list[dict[str, Any]]:
    """Each episode with the serial integrator (:func:`pe_mujoco.engines.kinematic.simulate`, what
    ``pe-mujoco run --model kinematic`` uses): for episodes that share no batch (a gain or
    opponent sweep), where a batch of one costs ~7x a serial run."""
    from pe_mujoco.engines.kinematic import simulate

    out = []
    for t in tasks:
        if out and progress_sink is not None:
            progress_sink(len(out))
        t0 = time.perf_counter()
        try:
            with np.errstate(all="ignore"):
                tr = simulate(t.scenario)
        except (ArithmeticError, RuntimeError) as e:  # solve_ivp's failure, not bad input
            msg = f"integrator failed: {type(e).__name__}: {e}".replace("\n", " ")[:500]
            out.append({"status": "diverged", "message": msg, "captured": False})
            continue
        finite = bool(np.isfinite(tr.rho[-1]) and np.isfinite(tr.delta[-1]))
        out.append(
            _trajectory_result(
                t,
                tr,
                t0,
                finite,
                status=tr.status if finite else "diverged",
                message="" if finite else "non-finite state (kinematic serial integrator)",
                extent=(float(np.min(tr.rho)), float(np.max(tr.rho))),
            )  # fmt: skip
        )
    return out


def _trajectory_result(task, tr, t0: float, finite: bool, *, status: str, message: str,
                       extent: tuple[float, float], extra: dict | None = None,
                       judged: bool = False) -> dict:  # fmt: skip
    """The raw result of a serially run episode from its trajectory (both serial runners):
    outcome, event and end times (s), range extremes ``extent`` (m), final errors, then
    ``extra`` (a runner's own figures), the wall time, the signal verdicts (with ``judged``,
    the run's whole judgement, as its summary.json: :func:`_judge`) and STL."""
    from pe_mujoco.theory.guarantees import run_verdicts

    one = tr.pair(0)  # a team: pursuer 1's pair, as the row's one-pair columns
    if not finite:
        judgement = {"verdicts": {}}
    elif judged:
        judgement = _judge(task.scenario, one)
    else:
        judgement = run_verdicts(task.scenario, one, judged=False) or {"verdicts": {}}
    return {
        "status": status,
        "message": message,
        "captured": bool(tr.captured),
        "event_time": float(tr.capture_time) if tr.captured else math.nan,
        "end_time": float(tr.t[-1]),
        "min_range": extent[0],
        "max_range": extent[1],
        "final_rho": float(tr.rho[-1]),
        "final_delta": float(tr.delta[-1]),
        "final_gamma": float(tr.gamma[-1]),
        **(extra or {}),
        "wall_time_s": time.perf_counter() - t0,
        **judgement,
        "stl": _trajectory_stl(task.scenario, tr),
        **_team_result(tr),
    }


def _judge(scenario, traj) -> dict[str, Any]:
    """A MuJoCo run's judgement for its sweep row, as its summary.json has it
    (:func:`pe_mujoco.theory.guarantees.run_verdicts` on the scenario with the capture radius
    in effect, which ``pe-mujoco run`` judges): the signal verdicts, ``applies``,
    ``assumptions_met``, ``counterexamples``; both MuJoCo runners call it."""
    from pe_mujoco.spec.config import effective_scenario
    from pe_mujoco.theory.guarantees import run_verdicts

    return run_verdicts(effective_scenario(scenario), traj) or {"verdicts": {}}


#: Set by a worker process around each task (pe_mujoco.studies.sweep.backends): called with how many
#: of the task's episodes have finished, as they finish, so that the sweep's progress moves
#: inside a long MuJoCo batch rather than once per task. None: nobody listens.
progress_sink: Callable[[int], None] | None = None


class _BatchProgress(BatchHook):
    """Reports to :data:`progress_sink` each time episodes of the batch finish (the batched
    kernel's control_step sees the episodes still sampled)."""

    def __init__(self, report: Callable[[int], None]) -> None:
        self.report = report
        self.n = 0
        self.done = 0

    def start(self, plans, batch, sp) -> None:
        self.n = len(plans)

    def control_step(self, k: int, batch, ids) -> None:
        done = self.n - len(ids)
        if done != self.done:
            self.done = done
            self.report(done)


def _run_mujoco(tasks, nthread: int, verdicts: bool = True) -> list[dict[str, Any]]:
    """The episodes ``tasks`` (one compiled model: pe_mujoco.engines.mujoco.batch.model_key)
    in one batched MuJoCo run. ``verdicts``: each global-law episode's series is rebuilt as
    it runs (pe_mujoco.engines.mujoco.batch_series, only the series the verdicts read) and
    judged when it ends (:func:`_judge`, as the serial runner's rows and the run's
    summary.json), so its row carries the run's verdicts, not only the static check."""
    from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch

    eps = [BatchEpisode(t.scenario, t.config, t.seed) for t in tasks]
    hooks: list[BatchHook] = []
    if progress_sink is not None:
        hooks.append(_BatchProgress(progress_sink))
    keep = [t.scenario.law.kind == "global" for t in tasks]
    one_on_one = all(t.scenario.n_pursuers == 1 for t in tasks)  # teams: theory.team, serial
    if verdicts and any(keep) and one_on_one:
        from pe_mujoco.engines.mujoco.batch_series import EpisodeSeries
        from pe_mujoco.theory.guarantees import VERDICT_SERIES

        hooks.append(EpisodeSeries(VERDICT_SERIES, _judge, keep))
    return run_batch(eps, nthread=nthread, hooks=hooks)


def _run_mujoco_serial(tasks, keep_trajectory: bool = True) -> list[dict[str, Any]]:
    """Each episode through the run service (:func:`pe_mujoco.studies.runs.run_model`, the
    serial episode loop of ``pe-mujoco run``): the metrics of its summary.json (physical
    figures, plausibility), its judgement (signal verdicts, applies, assumptions_met,
    counterexamples: :func:`_judge`), its STL robustness and, with ``keep_trajectory``, its
    whole trajectory (raw key ``trajectory``; a replay gives the same samples, bit for bit). An
    episode that raises is an error result; the others go on."""
    from pe_mujoco.engines.mujoco.plausibility import figures_of
    from pe_mujoco.spec.metrics import PHYSICAL_METRICS
    from pe_mujoco.studies.runs import run_model

    out = []
    for t in tasks:
        if out and progress_sink is not None:
            progress_sink(len(out))
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                traj, summary = run_model(t.scenario, "mujoco", seed=t.seed)
        except Exception as e:  # noqa: BLE001 - recorded as the episode's result
            out.append(_error_result(e) | {"wall_time_s": time.perf_counter() - t0})
            continue
        finite = bool(np.isfinite(traj.rho).all() and np.isfinite(traj.delta).all())
        warn = summary.get("warnings") or {}
        extra = {
            **{k: float(summary[k]) for k in PHYSICAL_METRICS if k in summary},
            **figures_of(traj),  # contact plausibility, as the batched kernel's rows
            "warnings": ";".join(f"{k}={v}" for k, v in sorted(warn.items())),
        }
        r = _trajectory_result(
            t, traj, t0, finite, status=traj.status, message="",
            extent=(float(summary["min_range"]), float(summary["max_range"])), extra=extra,
            judged=True,
        )  # fmt: skip
        if keep_trajectory:
            r["trajectory"] = traj
        out.append(r)
    return out
