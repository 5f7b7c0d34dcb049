"""Evaluating candidates: robustness of a property on each resolved episode, in parallel.

A *job* is (model, property name, [(generation, index, scenario, seed, x), ...]). Workers
run it through the sweep backends (pe_mujoco.studies.sweep: a local process pool or Ray tasks):

* kinematic: the job's episodes run together in one
:func:`pe_mujoco.engines.kinematic.simulate_batch`
  (vectorised RK4, every accepted step observed), their knot inputs stacked into one
  :class:`controllers.strategies.KnotTurnRateBatch`; episodes that differ in more than the
  initial poses and the knots (a searched gain) form separate batches. The search runs the
  batch integrator at a coarser step than sweeps (:data:`SEARCH_RK_LIMIT`,
  :data:`SEARCH_MAX_DT`): 2.5 times faster, capture times within 3.2e-4 relative and ranges
  within 2.6 mm of the default step on 64 random inputs of study (a); the worst cases are
  re-evaluated with the DOP853 reference of ``pe-mujoco run`` before they are reported
  (pe_mujoco.studies.falsify.run), so the coarse step only ranks candidates.
* mujoco, properties that need only the run's end and extremes (capture-time, max-range):
  the job's episodes that share a compiled model run together in
  :func:`pe_mujoco.engines.mujoco.batch.run_batch` (mujoco.batch, the sweep's batched kernel); the
  best candidates are re-evaluated with the serial run service before they are reported.
* mujoco, properties over time (range-majorant, safety-lower, rho-min): each episode through
  the run service (pe_mujoco.studies.runs.run_model, the serial episode loop ``pe-mujoco run``
  uses),
  which records the whole trajectory; the value is what a replay gives, bit for bit.

An episode that raises is a row with status "error" and robustness NaN; the search goes on.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from typing import Any, NamedTuple

import numpy as np

from pe_mujoco.spec.registry import Engine
from pe_mujoco.studies.falsify.properties import Signals, property_from_key

#: h = clip(SEARCH_RK_LIMIT / stiffness, 1 ms, SEARCH_MAX_DT) in the batch RK4 (sweeps: 0.3,
#: 0.02 s); RK4's stability limit is h * stiffness < 2.78.
SEARCH_RK_LIMIT = 1.0
SEARCH_MAX_DT = 0.05

#: Columns of the evaluation table (one row per evaluated candidate).
COLUMNS = (
    "episode_id", "generation", "index", "model", "robustness", "margin", "value", "bound",
    "worst_time", "undecided", "hypotheses_hold", "status", "capture_time", "min_range",
    "max_range", "x", "message", "wall_time_s",
)  # fmt: skip


class Candidate(NamedTuple):
    """One point to evaluate: where it sits in the search, its resolved episode."""

    generation: int
    index: int
    scenario: Any
    seed: int
    x: np.ndarray
    episode_id: str


def hypotheses_hold(scenario) -> bool:
    """The theorem's sufficient conditions hold and the opponent's turn rate is bounded by
    omega_max (the knot input is, by construction: checked, not assumed)."""
    rep = scenario.conditions()
    opp = scenario.make_opponent()
    return bool(rep is not None and rep.all_hold and opp.omega_bound <= scenario.omega_max)


def _row(item, model: str, res: dict[str, Any], status: str, ct, rmin, rmax, wall, msg=""):
    gen, idx, sc, _seed, x, eid = item
    return {
        "episode_id": eid, "generation": int(gen), "index": int(idx), "model": model,
        "robustness": float(res.get("robustness", math.nan)),
        "margin": _f(res.get("margin")), "value": _f(res.get("value")),
        "bound": _f(res.get("bound")), "worst_time": _f(res.get("worst_time")),
        "undecided": bool(res.get("undecided", False)),
        "hypotheses_hold": hypotheses_hold(sc), "status": status,
        "capture_time": _f(ct), "min_range": _f(rmin), "max_range": _f(rmax),
        "x": json.dumps([float(v) for v in x]), "message": msg[:300], "wall_time_s": float(wall),
    }  # fmt: skip


def _f(v) -> float:
    return math.nan if v is None else float(v)


def _batch_key(sc) -> str:
    d = sc.to_dict()
    for k in ("pursuer", "evader", "name", "description", "mujoco"):
        d.pop(k)
    d["opponent"] = {k: v for k, v in d["opponent"].items() if k != "knots"}
    return json.dumps(d, sort_keys=True, default=list)


class _Recorder:
    """simulate_batch observer: every accepted step's (t, rho, delta, gamma) per episode."""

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


def _kinematic(prop, items) -> list[dict]:
    from controllers.strategies import KnotTurnRate
    from pe_mujoco.engines.kinematic import simulate_batch

    groups: dict[str, list] = {}
    for it in items:
        groups.setdefault(_batch_key(it[2]), []).append(it)
    rows = []
    for group in groups.values():
        t0 = time.perf_counter()
        scs = [it[2] for it in group]
        sc0 = scs[0]
        opps = [s.make_opponent() for s in scs]
        opp = KnotTurnRate.stack(opps) if isinstance(opps[0], KnotTurnRate) else None
        P = np.array([s.pursuer.as_tuple() for s in scs])
        E = np.array([s.evader.as_tuple() for s in scs])
        rec = _Recorder(sc0.role)
        with np.errstate(all="ignore"):
            b = simulate_batch(sc0, P, E, opponent=opp, observer=rec, rk_limit=SEARCH_RK_LIMIT,
                               max_dt=SEARCH_MAX_DT)  # fmt: skip
        series = rec.series(len(group))
        wall = (time.perf_counter() - t0) / len(group)
        for i, it in enumerate(group):
            t, rho, delta, gamma, v, w, vo, wo = series[i]
            ct = float(b.capture_time[i]) if b.captured[i] else None
            status = "captured" if b.captured[i] else (
                "safety_breach" if b.breached[i] else "time_limit")  # fmt: skip
            if not np.isfinite(b.final_errors[i]).all():
                rows.append(_row(it, "kinematic", {}, "diverged", ct, math.nan, math.nan, wall,
                                 "non-finite state"))  # fmt: skip
                continue
            cmds = {"v": v, "omega": w, "v_opp": vo, "omega_opp": wo}
            sig = Signals(t, rho, delta, gamma, ct, float(t[-1]), cmds)
            res = prop.evaluate(it[2], sig)
            rows.append(_row(it, "kinematic", res, status, ct, b.min_range[i], b.max_range[i],
                             wall))  # fmt: skip
    return rows


#: Properties a batched MuJoCo run can evaluate from its end metrics alone.
BATCHABLE = ("capture-time", "max-range")


def _mujoco_batch(prop, items) -> list[dict]:
    from pe_mujoco.engines.mujoco.batch import BatchEpisode, model_key, run_batch
    from pe_mujoco.spec.config import mujoco_config

    groups: dict[Any, list] = {}
    for it in items:
        groups.setdefault(model_key(mujoco_config(it.scenario)), []).append(it)
    rows = []
    for group in groups.values():
        eps = [BatchEpisode(it.scenario, mujoco_config(it.scenario), it.seed) for it in group]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = run_batch(eps)
        for it, m in zip(group, res, strict=True):
            if m["status"] in ("error", "diverged"):
                rows.append(_row(it, "mujoco", {}, m["status"], None, None, None,
                                 m.get("wall_time_s", 0.0), m.get("message", "")))  # fmt: skip
                continue
            ct = float(m["event_time"]) if m["captured"] else None
            nan = np.array([math.nan])
            sig = Signals(nan, np.array([m["max_range"]]), nan, nan, ct, float(m["end_time"]))
            r = prop.evaluate(it.scenario, sig)
            rows.append(_row(it, "mujoco", r, m["status"], ct, m["min_range"], m["max_range"],
                             m.get("wall_time_s", 0.0)))  # fmt: skip
    return rows


def _mujoco(prop, items) -> list[dict]:
    from pe_mujoco.studies.runs import run_model

    rows = []
    for it in items:
        t0 = time.perf_counter()
        sc, seed = it[2], it[3]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                traj, summary = run_model(sc, "mujoco", seed=seed)
            res = prop.evaluate(sc, Signals.from_trajectory(traj))
            rows.append(_row(it, "mujoco", res, traj.status, traj.capture_time,
                             summary["min_range"], summary["max_range"],
                             time.perf_counter() - t0))  # fmt: skip
        except Exception as e:  # noqa: BLE001 - recorded in the table, the search goes on
            rows.append(_row(it, "mujoco", {}, "error", None, None, None,
                             time.perf_counter() - t0, f"{type(e).__name__}: {e}"))  # fmt: skip
    return rows


def evaluate_job(job) -> list[dict]:
    """Rows for one job (model, property name, items); see module docstring."""
    model, prop_name, items = job
    prop = property_from_key(prop_name)
    if model == Engine.KINEMATIC:
        run = _kinematic
    else:
        run = _mujoco_batch if prop_name in BATCHABLE else _mujoco
    try:
        return run(prop, items)
    except Exception as e:  # noqa: BLE001 - a failing batch: retry one by one
        if len(items) == 1:
            return [_row(items[0], model, {}, "error", None, None, None, 0.0,
                         f"{type(e).__name__}: {e}")]  # fmt: skip
        return [r for it in items for r in evaluate_job((model, prop_name, [it]))]


def run_jobs(jobs, workers: int, backend: str = "local", address: str | None = None,
             fn=evaluate_job):  # fmt: skip
    """Yield each job's rows (``fn(job)``) as it finishes, through the sweep's backends.

    A job whose worker process kept dying comes back from the local backend as
    (episode_id, error) pairs: they become error rows here, and the search goes on."""
    from pe_mujoco.studies.sweep.backends import _local_results, _ray_results

    by_id = {c.episode_id: (job[0], c) for job in jobs for c in job[2]}
    results = (_ray_results(jobs, address, workers, fn=fn) if backend == "ray"
               else _local_results(jobs, workers, fn=fn))  # fmt: skip
    for rows in results:
        yield [_lost_row(r, by_id) if isinstance(r, tuple) else r for r in rows]


def _lost_row(pair, by_id) -> dict:
    eid, err = pair
    model, c = by_id[eid]
    return _row(c, model, {}, "error", None, None, None, 0.0, err.get("message", ""))
