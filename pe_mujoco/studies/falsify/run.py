"""``pe-mujoco falsify``: search, per model, for the admissible input closest to breaking a
guarantee, then write and replay the worst case.

Writes under DIR::

    summary.json                 per model: the worst robustness (as replayed), its margin,
                                 value and bound, whether the theorem's hypotheses hold and
                                 whether it is a counterexample, the search's and the random
                                 baseline's best at the same budget
    convergence.png              best robustness vs evaluations, search and random, all models
    <model>/<optimizer>.csv      every evaluation (the resumable table); random.csv likewise
    <model>/worst.toml           the worst input as a scenario: ``pe-mujoco run`` replays it
    <model>/worst/               its run: summary.json, trajectory.npz, figure.png, run.rrd,
                                 video.mp4 (unless --no-video)

The kinematic search evaluates with the batched RK4 integrator, and a MuJoCo search of
capture-time or max-range with the batched MuJoCo kernel; their three best candidates are
re-evaluated with the run service (the DOP853 reference, the serial MuJoCo loop) that
``pe-mujoco run`` uses and the lowest of those is the reported worst case, so the reported
number is the replayed number (1e-9 kinematic, exactly in MuJoCo with the same seed). A
MuJoCo search of a property over time already evaluates with the run service.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from pe_mujoco.spec.files import atomic_write
from pe_mujoco.spec.registry import Engine
from pe_mujoco.studies.falsify.evaluate import BATCHABLE, hypotheses_hold
from pe_mujoco.studies.falsify.outputs import convergence_plot, scenario_toml
from pe_mujoco.studies.falsify.properties import Signals
from pe_mujoco.studies.falsify.search import SearchResult, run_search
from pe_mujoco.studies.falsify.spec import FalsifySpec, Problem

RE_EVALUATE = 3  # kinematic: the best candidates re-evaluated with the reference integrator


def exact_value(problem: Problem, scenario, model: str) -> dict[str, Any]:
    """The property on one run of the run service (what ``pe-mujoco run`` computes)."""
    from pe_mujoco.studies.runs import run_model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj, _ = run_model(scenario, model, seed=scenario.seed)
    return problem.property.evaluate(scenario, Signals.from_trajectory(traj)) | {
        "status": traj.status
    }


def _worst(problem: Problem, res: SearchResult, model: str):
    """(scenario, exact result, search row) of the worst candidate after re-evaluation."""
    serial = model == Engine.MUJOCO and problem.property.name not in BATCHABLE
    k = 1 if serial else RE_EVALUATE  # batched searches are re-evaluated by the run service
    best = None
    for row in res.ranked()[:k]:
        sc = problem.task(np.array(json.loads(row["x"])), model).scenario
        ex = exact_value(problem, sc, model)
        if best is None or ex["robustness"] < best[1]["robustness"]:
            best = (sc, ex, row)
    return best


def falsify(
    spec: FalsifySpec,
    out: str | Path,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    video: bool = True,
    quiet: bool = False,
    stop_after: int | None = None,
    accept_provenance: bool = False,
) -> dict[str, Any]:
    """Run the searches of ``spec`` into ``out`` (see module docstring); returns the summary.

    ``out`` is guarded as a sweep's folder is (:mod:`pe_mujoco.studies.guard`): locked for the
    run, bound to the spec (:func:`spec_record`) and the provenance, refused with what differs
    (``accept_provenance`` continues with another provenance). ``stop_after`` stops each
    search after that many new evaluations (for tests of resume).
    """
    from pe_mujoco.studies.guard import ResultsFolder

    problem = Problem(spec)
    for model in spec.models:  # every [search] key resolves before a folder is touched
        problem.task(np.zeros(spec.dim), model)
    with ResultsFolder(
        out,
        spec_record(spec),
        tables=lambda d: sorted(d.glob("*/*.csv")),
        accept_provenance=accept_provenance,
        what="falsify run",
    ) as folder:
        folder.commit()
        return _falsify(spec, problem, folder, workers, backend, address, video, quiet,
                        stop_after)  # fmt: skip


#: FalsifySpec fields that do not change the evaluations already in a folder's tables: a
#: larger budget, another model or the baseline continue the same searches.
_NOT_IN_HASH = ("description", "source", "budget", "models", "baseline")


def spec_record(spec: FalsifySpec) -> dict[str, Any]:
    """What a falsification's ``spec.json`` holds: the spec's fields that decide its
    evaluations, the base scenario they resolve, and their hash (``spec_hash``)."""
    from pe_mujoco.spec.scenarios import load_scenario_dict
    from pe_mujoco.studies.guard import short_hash

    rec = {k: v for k, v in dataclasses.asdict(spec).items() if k not in _NOT_IN_HASH}
    rec["base_scenario"] = load_scenario_dict(spec.base)
    rec = json.loads(json.dumps(rec, default=str))
    return {**rec, "spec_hash": short_hash(rec)}


def _falsify(spec, problem, folder, workers, backend, address, video, quiet, stop_after):
    from pe_mujoco.spec.scenarios import get_scenario
    from pe_mujoco.studies.runs import run_to_dir

    out = folder.path
    prop = problem.property
    summary: dict[str, Any] = {
        "name": spec.name, "property": prop.name, "label": prop.label,
        "verdict": prop.verdict, "robustness_unit": prop.robustness_unit,
        "margin_unit": prop.margin_unit, "base": spec.base, "spec": spec.source,
        "optimizer": spec.optimizer, "budget": spec.budget, "population": spec.population,
        "seed": spec.seed, "dimension": spec.dim,
        "base_hypotheses_hold": hypotheses_hold(problem.base), "models": {},
    }  # fmt: skip
    curves: dict[str, np.ndarray] = {}
    for model in spec.models:
        d = out / model
        t0 = time.perf_counter()
        bar = _bar(quiet, spec.budget * (2 if spec.baseline else 1), f"{spec.name} [{model}]")
        searches = [spec.optimizer] + (["random"] if spec.baseline and spec.optimizer != "random"
                                       else [])  # fmt: skip
        results, walls = {}, {}
        for opt in searches:
            t_opt = time.perf_counter()
            results[opt] = run_search(problem, model, opt, spec.budget, d / f"{opt}.csv",
                                      workers, backend, address, stop_after,
                                      bar.update if bar else None,
                                      stamp=folder.stamp)  # fmt: skip
            walls[opt] = time.perf_counter() - t_opt
        if bar:
            bar.close()
        if stop_after is not None and any(len(r.rows) < spec.budget for r in results.values()):
            return summary  # interrupted on purpose: the tables hold what was done
        wall = time.perf_counter() - t0
        for opt, r in results.items():
            curves[f"{model}: {opt}"] = r.best_so_far()
        res = results[spec.optimizer]
        worst = _worst(problem, res, model)
        start = _f(res.rows[0]["robustness"]) if res.rows else None
        best = _f(res.ranked()[0]["robustness"]) if res.ranked() else None
        entry: dict[str, Any] = {
            "evaluations": len(res.rows),
            "search_best": best,
            # the first candidate (cma, nevergrad: the box's centre, evaluated first) and how
            # far the search got beyond it (robustness lowered by; 0: the start was the best)
            "start_robustness": start,
            "gain_over_start": (start - best) if start is not None and best is not None else None,
            "best_at_evaluation": _first_best(res),
            "wall_s": wall,
            "search_wall_s": walls[spec.optimizer],
        }
        if "random" in results and spec.optimizer != "random":
            rb = results["random"].ranked()
            entry["random_best"] = _f(rb[0]["robustness"]) if rb else None
            entry["random_wall_s"] = walls["random"]
            entry["search_beats_random"] = bool(
                entry["search_best"] is not None and entry["random_best"] is not None
                and entry["search_best"] < entry["random_best"]
            )  # fmt: skip
        if worst is not None:
            sc, ex, _row = worst
            hyp = hypotheses_hold(sc)
            toml = d / "worst.toml"
            header = (
                f"pe-mujoco falsify {spec.name}: worst {prop.name} found, model {model}\n"
                f"robustness {ex['robustness']!r} ({prop.robustness_unit}); replay with:\n"
                f"pe-mujoco run {toml} --model {model}"
            )
            desc = (
                f"worst {prop.name} found by pe-mujoco falsify {spec.name} ({model}, "
                f"{spec.optimizer}, seed {spec.seed}, {len(res.rows)} evaluations)"
            )
            toml.write_text(scenario_toml(dataclasses.replace(sc, description=desc), header))
            replay_sc = get_scenario(toml)
            rep = exact_value(problem, replay_sc, model)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                run_to_dir(replay_sc, model, d / "worst", plot=True, rrd=d / "worst" / "run.rrd",
                           video=(d / "worst" / "video.mp4") if video else None,
                           quiet=True)  # fmt: skip
            entry["worst"] = {
                **{k: _f(ex[k]) for k in ("robustness", "margin", "value", "bound",
                                          "worst_time")},
                "undecided": bool(ex["undecided"]), "status": ex["status"],
                "hypotheses_hold": hyp,
                "counterexample": bool(hyp and ex["robustness"] < 0 and not ex["undecided"]),
                "replayed_robustness": _f(rep["robustness"]),
                "scenario": str(toml.relative_to(out)),
            }  # fmt: skip
            if model == Engine.KINEMATIC or prop.name in BATCHABLE:
                entry["worst"]["search_value"] = _f(worst[2]["robustness"])
        summary["models"][model] = entry
        if not quiet:
            _print_model(spec, model, entry)
    atomic_write(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    if curves:
        convergence_plot(curves, out / "convergence.png",
                         f"{spec.name}: {prop.label}", prop.robustness_unit)  # fmt: skip
    return summary


def _first_best(res: SearchResult) -> int | None:
    """The evaluation (1-based) at which the search first reached its best robustness."""
    b = res.best_so_far()
    if not b.size or not np.isfinite(b[-1]):
        return None
    return int(np.flatnonzero(b == b[-1])[0]) + 1


def _f(v) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _bar(quiet: bool, total: int, desc: str):
    if quiet:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="ev", desc=desc, smoothing=0.1)


def _print_model(spec: FalsifySpec, model: str, e: dict[str, Any]) -> None:
    w = e.get("worst")
    if w is None:
        print(f"{spec.name} [{model}]: no finite evaluation")
        return
    line = (f"{spec.name} [{model}]: worst {spec.property} robustness {w['robustness']:.6g} "
            f"(value {w['value']}, bound {w['bound']}), hypotheses "
            f"{'hold' if w['hypotheses_hold'] else 'do not hold'}")  # fmt: skip
    if e.get("gain_over_start") is not None:
        line += (f"; {e['gain_over_start']:.3g} below its start point ({e['start_robustness']:.6g})"
                 f", best at evaluation {e['best_at_evaluation']}")  # fmt: skip
    if "random_best" in e:
        line += f"; random sampling at the same budget: {e['random_best']:.6g}"
    print(line)
    if w["counterexample"]:
        print(f"{spec.name} [{model}]: COUNTEREXAMPLE: the guarantee breaks while the "
              f"hypotheses hold -> {w['scenario']}")  # fmt: skip
