"""Executing episodes: grouping those that batch together into tasks, and running one
task (kinematic batch integrator or batched MuJoCo) in a worker."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from pe_mujoco.engines.mujoco.episode.hooks import BatchHook
from pe_mujoco.spec.registry import Engine
from pe_mujoco.spec.scenarios import non_default
from pe_mujoco.studies.sweep.resolution import EpisodeTask, batch_key


def _error_result(e: BaseException) -> dict[str, Any]:
    msg = f"{type(e).__name__}: {e}".replace("\n", " ")
    return {"status": "error", "message": msg[:500], "captured": False}


def _run_kinematic(tasks: list[EpisodeTask]) -> list[dict[str, Any]]:
    from pe_mujoco.engines.kinematic import simulate_batch

    t0 = time.perf_counter()
    sc = tasks[0].scenario
    P = np.array([t.scenario.pursuer.as_tuple() for t in tasks])
    E = np.array([t.scenario.evader.as_tuple() for t in tasks])
    from pe_mujoco.theory.guarantees import StreamingVerdicts

    # the guarantees' signal verdicts, streamed (no series kept); None for baseline laws
    verdicts = StreamingVerdicts([t.scenario for t in tasks]) if sc.law.kind == "global" else None
    try:
        with np.errstate(all="ignore"):
            b = simulate_batch(sc, P, E, observer=verdicts)
    except (ArithmeticError, IndexError) as e:  # an integrator failure, not a bad input
        if len(tasks) > 1:
            raise  # run_task runs the episodes one by one: only the failing one is marked
        msg = f"integrator failed: {type(e).__name__}: {e}".replace("\n", " ")[:500]
        return [{"status": "diverged", "message": msg, "captured": False}]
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
        out.append(
            {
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
        )
    return out


def _diverged_message(b, i: int) -> str:
    t = b.diverged_time[i] if b.diverged_time is not None else float("nan")
    where = f" after t = {t:.6g} s" if t == t else ""
    return f"non-finite state{where} (kinematic batch integrator, RK4)"


def _run_kinematic_serial(tasks: list[EpisodeTask]) -> list[dict[str, Any]]:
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
        status = tr.status if finite else "diverged"
        out.append(
            {
                "status": status,
                "message": "" if finite else "non-finite state (kinematic serial integrator)",
                "captured": bool(tr.captured),
                "event_time": float(tr.capture_time) if tr.captured else math.nan,
                "end_time": float(tr.t[-1]),
                "min_range": float(np.min(tr.rho)),
                "max_range": float(np.max(tr.rho)),
                "final_rho": float(tr.rho[-1]),
                "final_delta": float(tr.delta[-1]),
                "final_gamma": float(tr.gamma[-1]),
                "wall_time_s": time.perf_counter() - t0,
                "verdicts": _serial_verdicts(t.scenario, tr) if finite else {},
            }
        )
    return out


def _serial_verdicts(sc, tr) -> dict[str, dict[str, Any]]:
    """The guarantees' signal verdicts of a serial run, in the form StreamingVerdicts gives
    for batched rows (capture by T2 comes from the row's scalars, as there)."""
    from pe_mujoco.theory.guarantees import theorem_bounds, verdicts

    if sc.law.kind != "global":
        return {}
    b = theorem_bounds(sc)
    if b is None:
        return {}
    out = {}
    for name, v in verdicts(sc, tr, b, True).items():
        if name == "capture_by_T2" or v.margin is None or not math.isfinite(v.margin):
            continue
        out[name] = {
            "margin": float(v.margin),
            "worst_time": v.worst_time,
            "first_violation_time": v.first_violation_time,
            "within": v.first_violation_time is None,
        }
    return out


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


def _run_mujoco(tasks: list[EpisodeTask], nthread: int) -> list[dict[str, Any]]:
    from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch

    eps = [BatchEpisode(t.scenario, t.config, t.seed) for t in tasks]
    hooks = [_BatchProgress(progress_sink)] if progress_sink is not None else []
    return run_batch(eps, nthread=nthread, hooks=hooks)


def run_task(task: tuple[str, list[EpisodeTask], int]) -> list[tuple[str, dict]]:
    """Run one task (model, episodes that batch together, threads); [(episode_id, raw)].

    A batch that raises is retried one episode at a time so that only the episode at fault
    is recorded as an error."""
    model, eps, nthread = task

    def run(group):
        if model == Engine.KINEMATIC:
            return _run_kinematic(group)
        if model == "kinematic-serial":
            return _run_kinematic_serial(group)
        return _run_mujoco(group, nthread)

    try:
        res = run(eps)
    except Exception:  # noqa: BLE001 - isolate the failing episode below
        res = []
        for t in eps:
            try:
                res.extend(run([t]))
            except Exception as e:  # noqa: BLE001 - recorded in the table
                res.append(_error_result(e))
    return [(t.episode_id, r) for t, r in zip(eps, res, strict=True)]


#: Most episodes in one kinematic task: a batch's cost per episode falls with its size (the
#: integrator's per-step overhead is shared) until the arrays outgrow the caches.
KINEMATIC_CHUNK = 5000
#: Kinematic groups smaller than this run on the serial integrator, one episode at a time
#: (a batch's cost is nearly that of its longest episode: a batch of one costs ~7 serial runs).
SERIAL_BELOW = 8


def kinematic_task_size(n: int, workers: int, chunk: int = KINEMATIC_CHUNK) -> int:
    """Episodes per task for ``n`` kinematic episodes that batch together: a whole number of
    tasks per worker, none above ``chunk``, so no worker is left idle while another runs a
    last task (10k episodes, 2 workers: 2 x 5000, not 5000 + 5000 split 3 ways)."""
    workers = max(1, workers)
    n_tasks = workers * math.ceil(max(1, n) / (workers * chunk))
    return max(SERIAL_BELOW, math.ceil(max(1, n) / n_tasks))


def make_tasks(
    episodes: list[EpisodeTask],
    workers: int,
    mujoco_chunk: int = 64,
    kinematic_chunk: int = KINEMATIC_CHUNK,
) -> list[tuple[str, list[EpisodeTask], int]]:
    """Group episodes that can batch together, then cut the groups into tasks sized to the
    work and the workers: every worker gets a share of a large group (at most
    ``kinematic_chunk`` episodes a task), kinematic groups of fewer than
    :data:`SERIAL_BELOW` episodes are pooled into serial-integrator tasks, and MuJoCo groups
    are cut into about two tasks per worker (at most ``mujoco_chunk`` episodes each)."""
    from pe_mujoco.engines.mujoco.batch import model_key

    workers = max(1, workers)
    groups: dict[Any, list[EpisodeTask]] = {}
    for t in episodes:
        if t.model == Engine.KINEMATIC:
            key = ("kinematic", t.group or batch_key(non_default(t.scenario)))
        else:
            key = ("mujoco", model_key(t.config))
        groups.setdefault(key, []).append(t)
    tasks = []
    serial: list[EpisodeTask] = []
    n_total = len(episodes)
    for key, group in groups.items():
        if key[0] == Engine.MUJOCO:
            # episodes with the same laws next to each other: fewer law groups per step
            group = sorted(group, key=lambda t: (repr(t.scenario.make_agent()), t.episode_id))
            per = max(1, min(mujoco_chunk, math.ceil(n_total / workers / 2)))
        elif len(group) < SERIAL_BELOW:
            serial.extend(group)
            continue
        else:
            per = kinematic_task_size(len(group), workers, kinematic_chunk)
        for i in range(0, len(group), per):
            tasks.append((key[0], group[i : i + per], 1))
    # serial episodes: about four tasks per worker, so they spread and the bar moves
    per = max(1, math.ceil(len(serial) / (4 * workers)))
    for i in range(0, len(serial), per):
        tasks.append(("kinematic-serial", serial[i : i + per], 1))
    return tasks
