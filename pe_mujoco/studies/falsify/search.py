"""The search loop: generations of candidates, evaluated in parallel, kept in a table.

Every evaluation is a row of ``DIR/<model>/<optimizer>.csv`` (columns
:data:`pe_mujoco.studies.falsify.evaluate.COLUMNS`, written by the sweep's
:class:`pe_mujoco.studies.sweep.ResultsTable`: appended and fsynced as each job finishes). The
optimiser is deterministic given its seed, so an interrupted search resumes by asking its
generations again and telling it the recorded values (a row is matched on generation, index
and point x); only the missing candidates are evaluated. The final state therefore equals
an uninterrupted run's, value for value (tests/test_falsify.py).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pe_mujoco.spec.registry import Engine
from pe_mujoco.spec.scenarios import ScenarioError
from pe_mujoco.studies.falsify.evaluate import COLUMNS, Candidate, evaluate_job, run_jobs
from pe_mujoco.studies.falsify.optimizers import make_optimizer

#: The kinds of the search table's own columns (the others are the sweep's): a row with a cell
#: that does not parse as its kind is not done (pe_mujoco.studies.sweep.table.column_kind).
COLUMN_KINDS = {"x": "str", "generation": "int", "index": "int", "undecided": "bool",
                "hypotheses_hold": "bool"}  # fmt: skip


@dataclass
class SearchResult:
    """One search: its rows in evaluation order and the best (lowest robustness) one."""

    optimizer: str
    model: str
    rows: list[dict] = field(default_factory=list)
    n_evaluated_now: int = 0

    @property
    def robustness(self) -> np.ndarray:
        return np.array([r["robustness"] for r in self.rows], dtype=float)

    def best_so_far(self) -> np.ndarray:
        r = np.where(np.isfinite(self.robustness), self.robustness, np.inf)
        return np.minimum.accumulate(r) if r.size else r

    def ranked(self) -> list[dict]:
        """Rows with a finite robustness, lowest first."""
        ok = [r for r in self.rows if math.isfinite(r["robustness"])]
        return sorted(ok, key=lambda r: r["robustness"])


def _read_prior(path: Path) -> dict[tuple[int, int], dict]:
    from pe_mujoco.studies.sweep import read_results

    if not path.exists():
        return {}
    cols = read_results(path)
    n = len(cols.get("episode_id", []))
    out = {}
    for i in range(n):
        row = {c: cols[c][i] for c in COLUMNS}
        for c in ("generation", "index"):
            row[c] = int(row[c])
        for c in ("undecided", "hypotheses_hold"):
            row[c] = str(row[c]).lower() == "true" if not isinstance(row[c], bool | np.bool_) \
                else bool(row[c])  # fmt: skip
        out[(row["generation"], row["index"])] = row
    return out


def _fitness(values: list[float]) -> list[float]:
    """Robustness for the optimiser: a failed evaluation (NaN) ranks below every finite one."""
    finite = [v for v in values if math.isfinite(v)]
    worst = (max(finite) + 1.0) if finite else 1.0
    return [v if math.isfinite(v) else worst for v in values]


def run_search(
    problem,
    model: str,
    optimizer: str,
    budget: int,
    table_path: Path,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    stop_after: int | None = None,
    progress=None,
    job_fn=evaluate_job,
    stamp: dict[str, str] | None = None,
) -> SearchResult:
    """Minimise the property's robustness over ``budget`` evaluations (see module docstring).

    ``problem`` gives ``dim``, ``spec`` (population, seed, property) and ``task(x, model)``
    (an object with scenario, seed, episode_id); ``job_fn((model, property, items))``
    returns one row per item (default :func:`pe_mujoco.studies.falsify.evaluate.evaluate_job`; a
    test passes a synthetic objective with the same interface). ``stop_after`` stops (as an
    interruption would) once that many new evaluations are in the table; ``progress(n)`` is
    called after each job with its number of rows. ``stamp``: columns of the same value in
    every row (the results folder's spec hash and provenance, pe_mujoco.studies.guard).
    """
    from pe_mujoco.studies.sweep import ResultsTable

    spec = problem.spec
    table = ResultsTable(Path(table_path), list(COLUMNS), stamp=stamp, kinds=COLUMN_KINDS)
    prior = _read_prior(Path(table_path))
    starts = problem.start_points() if hasattr(problem, "start_points") else None
    opt = make_optimizer(optimizer, problem.dim, spec.population, spec.seed, budget, starts)
    res = SearchResult(optimizer, model)
    n, gen = 0, 0
    while n < budget:
        xs = opt.ask()
        take = min(len(xs), budget - n)
        rows: dict[int, dict] = {}
        todo = []
        for i in range(take):
            old = prior.get((gen, i))
            if old is not None:
                x_old = np.array(json.loads(old["x"]))
                if x_old.shape != xs[i].shape or not np.array_equal(x_old, xs[i]):
                    raise ScenarioError(
                        f"{table_path}: row (generation {gen}, index {i}) was written by "
                        "another search (spec, seed or optimiser differ): allowed the same "
                        "spec and seed to resume, or another --out directory"
                    )
                rows[i] = old
            else:
                t = problem.task(xs[i], model)
                todo.append(Candidate(gen, i, t.scenario, t.seed, xs[i], t.episode_id))
        if todo:
            if stop_after is not None and res.n_evaluated_now + len(todo) > stop_after:
                todo = todo[: max(0, stop_after - res.n_evaluated_now)]
            key = problem.property.key if hasattr(problem, "property") else spec.property
            jobs = _jobs(model, key, todo, workers)
            for batch_rows in run_jobs(jobs, workers, backend, address, job_fn):
                table.append(batch_rows)
                for r in batch_rows:
                    rows[r["index"]] = r
                res.n_evaluated_now += len(batch_rows)
                if progress is not None:
                    progress(len(batch_rows))
        res.rows.extend(rows[i] for i in sorted(rows))
        if len(rows) < take:  # stopped early
            return res
        if take == len(xs):
            opt.tell(xs, _fitness([float(rows[i]["robustness"]) for i in range(take)]))
        n += take
        gen += 1
    return res


def _jobs(model: str, prop: str, items: list, workers: int) -> list:
    """Kinematic and batchable MuJoCo properties: the generation cut into ``workers``
    batches; other MuJoCo properties: one episode a job (serial runs)."""
    from pe_mujoco.studies.falsify.evaluate import BATCHABLE

    if model == Engine.MUJOCO and prop not in BATCHABLE:
        return [(model, prop, [it]) for it in items]
    per = max(1, math.ceil(len(items) / max(1, workers)))
    return [(model, prop, items[i : i + per]) for i in range(0, len(items), per)]
