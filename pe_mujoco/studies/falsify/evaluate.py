"""Evaluating candidates: robustness of a property on each resolved episode, in parallel.

A *job* is (model, property name, [Candidate, ...]). Workers run it through the sweep
backends (pe_mujoco.studies.sweep: a local process pool or Ray tasks), and the episodes
through the execution layer sweeps use (:mod:`pe_mujoco.studies.execute`):

* kinematic: the job's episodes run together in one batch RK4 run
  (:func:`pe_mujoco.studies.execute._run_kinematic`, every accepted step recorded), their
  knot inputs stacked into one :class:`controllers.strategies.KnotTurnRateBatch`; episodes
  that differ in more than the initial poses and the knots (a searched gain) form separate
  batches. The search runs the batch integrator at a coarser step than sweeps
  (:data:`SEARCH_RK_LIMIT`, :data:`SEARCH_MAX_DT`): 2.5 times faster, capture times within
  3.2e-4 relative and ranges within 2.6 mm of the default step on 64 random inputs of study
  (a); the worst cases are re-evaluated with the DOP853 reference of ``pe-mujoco run``
  before they are reported (pe_mujoco.studies.falsify.run), so the coarse step only ranks
  candidates.
* mujoco, properties that need only the run's end and extremes (capture-time, max-range):
  the job's episodes that share a compiled model run together in the batched MuJoCo kernel
  (:func:`pe_mujoco.studies.execute._run_mujoco`, the sweep's); the best candidates are
  re-evaluated with the serial run service before they are reported.
* mujoco, properties over time (range-majorant, safety-lower, rho-min): each episode through
  the run service (:func:`pe_mujoco.studies.execute._run_mujoco_serial`, the serial episode
  loop ``pe-mujoco run`` uses), which records the whole trajectory; the value is what a
  replay gives, bit for bit.

An episode that raises is a row with status "error" and robustness NaN; the search goes on.
"""

from __future__ import annotations

import json
import math
import warnings
from typing import Any, NamedTuple

import numpy as np

from pe_mujoco.spec.registry import Engine
from pe_mujoco.studies.execute import (
    KinematicOptions,
    _run_kinematic,
    _run_mujoco,
    _run_mujoco_serial,
)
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
    """One point to evaluate: where it sits in the search, its resolved episode (scenario,
    seed, MuJoCo config: what the execution layer, pe_mujoco.studies.execute, runs)."""

    generation: int
    index: int
    scenario: Any
    seed: int
    x: np.ndarray
    episode_id: str

    @property
    def config(self):
        """The MuJoCo config of the episode (pe_mujoco.spec.config.mujoco_config)."""
        return self.scenario.mujoco


def hypotheses_hold(scenario) -> bool:
    """The theorem's sufficient conditions hold and the opponent's turn rate is bounded by
    omega_max (the knot input is, by construction: checked, not assumed)."""
    rep = scenario.conditions()
    opp = scenario.make_opponent()
    return bool(rep is not None and rep.all_hold and opp.omega_bound <= scenario.omega_max)


def _row(item, model: str, res: dict[str, Any], status: str, ct, rmin, rmax, wall, msg=""):
    gen, idx, sc, x, eid = item.generation, item.index, item.scenario, item.x, item.episode_id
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


#: The search's kinematic batches: the coarse step (module docstring), knot inputs stacked,
#: every accepted step recorded for the property, no streamed verdicts.
SEARCH_KINEMATIC = KinematicOptions(rk_limit=SEARCH_RK_LIMIT, max_dt=SEARCH_MAX_DT,
                                    stack_opponents=True, series=True, verdicts=False)  # fmt: skip


def _kinematic(prop, items) -> list[dict]:
    groups: dict[str, list] = {}
    for it in items:
        groups.setdefault(_batch_key(it.scenario), []).append(it)
    rows = []
    for group in groups.values():
        for it, m in zip(group, _run_kinematic(group, SEARCH_KINEMATIC), strict=True):
            ct = m["event_time"] if m["captured"] else None
            if m["status"] == "diverged":
                rows.append(_row(it, "kinematic", {}, "diverged", ct, math.nan, math.nan,
                                 m["wall_time_s"], m["message"]))  # fmt: skip
                continue
            if "series" in m:
                t, rho, delta, gamma, v, w, vo, wo = m["series"]
                cmds = {"v": v, "omega": w, "v_opp": vo, "omega_opp": wo}
                sig = Signals(t, rho, delta, gamma, ct, float(t[-1]), cmds)
            else:  # a team's batch keeps no series: its property needs only T and the end
                nan = np.array([math.nan])
                sig = Signals(nan, np.array([m["max_range"]]), nan, nan, ct, float(m["end_time"]))
            res = prop.evaluate(it.scenario, sig)
            rows.append(_row(it, "kinematic", res, m["status"], ct, m["min_range"],
                             m["max_range"], m["wall_time_s"]))  # fmt: skip
    return rows


#: Properties a batched MuJoCo run can evaluate from its end metrics alone.
BATCHABLE = ("capture-time", "max-range", "team-capture")


def _mujoco_batch(prop, items) -> list[dict]:
    from pe_mujoco.engines.mujoco.batch import model_key

    groups: dict[Any, list] = {}
    for it in items:
        groups.setdefault(model_key(it.config, it.scenario.n_pursuers), []).append(it)
    rows = []
    for group in groups.values():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = _run_mujoco(group, 1, verdicts=False)  # the property needs only the end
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
    rows = []
    for it in items:
        (m,) = _run_mujoco_serial([it])
        if m["status"] == "error":
            rows.append(_row(it, "mujoco", {}, "error", None, None, None, m["wall_time_s"],
                             m["message"]))  # fmt: skip
            continue
        traj = m["trajectory"]
        try:
            res = prop.evaluate(it.scenario, Signals.from_trajectory(traj))
        except Exception as e:  # noqa: BLE001 - recorded in the table, the search goes on
            rows.append(_row(it, "mujoco", {}, "error", None, None, None, m["wall_time_s"],
                             f"{type(e).__name__}: {e}"))  # fmt: skip
            continue
        rows.append(_row(it, "mujoco", res, traj.status, traj.capture_time, m["min_range"],
                         m["max_range"], m["wall_time_s"]))  # fmt: skip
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
