"""Running a sweep: spec -> resolved episodes -> tasks on a backend -> rows in the table,
skipping the episodes already done."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pe_mujoco.scenarios import ScenarioError
from pe_mujoco.sweep.backends import _local_results, _ray_results
from pe_mujoco.sweep.execute import make_tasks
from pe_mujoco.sweep.resolution import resolve
from pe_mujoco.sweep.rows import METRIC_COLUMNS, PARAM_COLUMNS, metric_row, param_row
from pe_mujoco.sweep.spec import SweepSpec, _json_default
from pe_mujoco.sweep.table import ResultsTable, read_results, write_parquet


@dataclass
class SweepReport:
    """What :func:`run_sweep` did."""

    n_total: int
    n_skipped: int
    n_run: int
    wall_s: float
    write_s: float
    out: Path


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    limit: int | None = None,
    retry_failed: bool = False,
    on_rows: Callable[[int], None] | None = None,
) -> SweepReport:
    """Expand, resolve and run ``spec`` into ``out``/results.csv, skipping finished episodes.

    ``limit`` runs at most that many new episodes (then stops, as an interruption would);
    ``retry_failed`` runs again the episodes recorded with status "error".
    """
    if backend not in ("local", "ray"):
        raise ScenarioError(f"--backend {backend!r}: allowed local, ray")
    t_start = time.perf_counter()
    workers = int(workers or os.cpu_count() or 1)
    if workers < 1:
        raise ScenarioError(f"--workers {workers}: allowed >= 1")
    out = Path(out)
    resolved = resolve(spec)
    rows_params = {t.episode_id: param_row(spec, p, t) for p, t in resolved}
    columns = list(PARAM_COLUMNS) + [f"p:{k}" for k in spec.axes] + list(METRIC_COLUMNS)
    table = ResultsTable(out / "results.csv", columns)
    done = set(table.done)
    if retry_failed:
        cols = read_results(out)
        failed = {
            e for e, s in zip(cols["episode_id"], cols["status"], strict=True) if s == "error"
        }
        done -= failed
    todo = [t for _, t in resolved if t.episode_id not in done]
    if limit is not None:
        todo = todo[: max(0, int(limit))]
    (out / "spec.json").write_text(
        json.dumps(dataclasses.asdict(spec), indent=2, default=_json_default) + "\n"
    )
    by_id = {t.episode_id: t for t in todo}
    tasks = make_tasks(todo, workers)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="ep", desc=spec.name, smoothing=0.1)
    n_run = 0
    results = (
        _ray_results(tasks, address, workers)
        if backend == "ray"
        else _local_results(tasks, workers)
    )
    try:
        for res in results:
            rows = [{**rows_params[eid], **metric_row(by_id[eid], m)} for eid, m in res]
            table.append(rows)
            n_run += len(rows)
            if bar is not None:
                bar.update(len(rows))
            if on_rows is not None:
                on_rows(n_run)
    finally:
        if bar is not None:
            bar.close()
    write_parquet(out)
    return SweepReport(
        n_total=len(resolved),
        n_skipped=len(resolved) - len(todo),
        n_run=n_run,
        wall_s=time.perf_counter() - t_start,
        write_s=table.write_seconds,
        out=out,
    )
