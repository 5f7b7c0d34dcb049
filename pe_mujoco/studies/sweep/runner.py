"""Running a sweep: spec -> resolved episodes -> tasks on a backend -> rows in the table,
skipping the episodes already done."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pe_mujoco.spec.scenarios import ScenarioError
from pe_mujoco.studies.sweep.backends import _local_results, _ray_results, start_ray
from pe_mujoco.studies.sweep.execute import kinematic_task_size, make_tasks
from pe_mujoco.studies.sweep.folder import SweepFolder
from pe_mujoco.studies.sweep.resolution import Resolver, check_values, iter_resolved
from pe_mujoco.studies.sweep.rows import (
    METRIC_COLUMNS,
    PARAM_COLUMNS,
    TEAM_COLUMNS,
    metric_row,
    param_row,
)
from pe_mujoco.studies.sweep.spec import SweepSpec, count_episodes, iter_params
from pe_mujoco.studies.sweep.table import ResultsTable, read_results, write_parquet
from pe_mujoco.theory.guarantees import theorem_bounds

#: Above this many episodes a sweep needs an explicit ``max_episodes`` (``--max-episodes``).
DEFAULT_MAX_EPISODES = 100_000
#: Episodes resolved and grouped at a time: the tasks of one chunk are formed together.
CHUNK = 20_000


@dataclass
class SweepReport:
    """What :func:`run_sweep` did: ``n_total`` distinct episodes in the spec, ``n_skipped``
    already in the table, ``n_run`` run now, ``n_deferred`` left for later by ``limit``."""

    n_total: int
    n_skipped: int
    n_run: int
    wall_s: float
    write_s: float
    out: Path
    n_deferred: int = 0
    n_errors: int = 0  # rows of the table with status "error" when the sweep ended
    first_error: str = ""  # the first of their messages
    n_dropped: int = 0  # torn, corrupt or repeated rows dropped when the table was opened
    n_replaced: int = 0  # failed rows removed to run again (retry_failed)


class _Eta:
    """Time left, estimated per model: each model's measured wall seconds per simulated
    second (``t_final``, an upper bound of an episode's length) times its remaining simulated
    seconds, over the workers. Cheap kinematic episodes finishing first no longer make a
    MuJoCo sweep look nearly done; a model with nothing finished yet shows as unknown."""

    def __init__(self) -> None:
        self.left: dict[str, float] = {}  # model -> simulated s still to run
        self.sim: dict[str, float] = {}  # model -> simulated s finished
        self.wall: dict[str, float] = {}  # model -> wall s they took

    def add(self, model: str, t_final: float) -> None:
        self.left[model] = self.left.get(model, 0.0) + float(t_final)

    def done(self, model: str, t_final: float, wall_s: float) -> None:
        self.left[model] = max(0.0, self.left.get(model, 0.0) - float(t_final))
        if wall_s == wall_s:  # NaN for rows without a timing (a lost worker)
            self.sim[model] = self.sim.get(model, 0.0) + float(t_final)
            self.wall[model] = self.wall.get(model, 0.0) + float(wall_s)

    def seconds(self, workers: int) -> float | None:
        total = 0.0
        for model, left in self.left.items():
            if left <= 0:
                continue
            if not self.sim.get(model):
                return None
            total += left * self.wall[model] / self.sim[model]
        return total / max(1, workers)

    def text(self, workers: int) -> str:
        s = self.seconds(workers)
        if s is None:
            return "ETA ?"
        m, sec = divmod(int(round(s)), 60)
        return f"ETA {m // 60}:{m % 60:02d}:{sec:02d}" if m >= 60 else f"ETA {m}:{sec:02d}"


def is_team_spec(spec: SweepSpec, resolver: Resolver) -> bool:
    """Whether a sweep runs teams (issue 21): its base has several pursuers, or it sweeps a
    ``team.*`` key; its table then has the team columns."""
    keys = [*spec.grid, *spec.random, *spec.fixed]
    if any(k.startswith("team.") for k in keys):
        return True
    first = next(iter_params(spec), None)
    return first is not None and resolver(first).scenario.n_pursuers > 1


def check_workers(workers: int | None) -> int:
    """``workers`` processes: None or 0 for all cores, else an integer >= 1."""
    if workers is None or workers == 0:
        return int(os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ScenarioError(f"--workers {workers}: allowed N >= 1, or 0 for all cores")
    return workers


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
    extend: bool = False,
    max_episodes: int | None = DEFAULT_MAX_EPISODES,
    accept_provenance: bool = False,
) -> SweepReport:
    """Expand, resolve and run ``spec`` into ``out``/results.csv, skipping finished episodes.

    Everything that can be checked is checked before anything is computed: the backend and
    its options, the episode count against ``max_episodes`` (None: no limit), the output
    folder (writable, not in use by another sweep, not holding another spec's results unless
    ``extend``; see :mod:`pe_mujoco.studies.sweep.folder`) and each swept value. Episodes are then
    resolved, grouped and run a chunk at a time, so memory does not grow with the spec.
    ``limit`` runs at most that many new episodes (then stops, as an interruption would);
    ``retry_failed`` runs again the episodes recorded with status "error", replacing their
    rows; ``accept_provenance`` continues a folder whose rows another pe-mujoco, MuJoCo,
    numpy or robot model made (each row records its own; :mod:`pe_mujoco.studies.guard`).
    The report counts the table's error rows at the end (``n_errors``, ``first_error``).
    """
    if backend not in ("local", "ray"):
        raise ScenarioError(f"--backend {backend!r}: allowed local, ray")
    if address and backend != "ray":
        raise ScenarioError(
            f"--address {address!r} is for --backend ray: add --backend ray, or drop --address"
        )
    t_start = time.perf_counter()
    workers = check_workers(workers)
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 0):
        raise ScenarioError(f"--limit {limit}: allowed N >= 0 (new episodes to run)")
    n_expanded = count_episodes(spec)
    if max_episodes is not None and n_expanded > max_episodes:
        raise ScenarioError(
            f"sweep {spec.name!r} has {n_expanded:,} episodes, more than --max-episodes "
            f"{max_episodes:,}: pass --max-episodes {n_expanded} to run it"
        )
    if backend == "ray":
        start_ray(address, workers)
    resolver = Resolver(spec)
    check_values(spec, resolver)
    columns = list(PARAM_COLUMNS) + [f"p:{k}" for k in spec.axes] + list(METRIC_COLUMNS)
    team = is_team_spec(spec, resolver)
    if team:  # a team: the team's columns too (rows.TEAM_COLUMNS)
        columns += list(TEAM_COLUMNS)
    with SweepFolder(out, spec, extend=extend, accept_provenance=accept_provenance) as folder:
        out = folder.path
        table = ResultsTable(out / "results.csv", columns, stamp=folder.stamp)
        folder.commit()  # every check passed: spec.json records this spec
        n_replaced = 0
        if retry_failed and table.done:
            cols = read_results(out)
            failed = {
                e for e, s in zip(cols["episode_id"], cols["status"], strict=True) if s == "error"
            }
            n_replaced = table.remove(failed)
        done = set(table.done)
        count = {"total": 0, "skipped": 0, "queued": 0, "deferred": 0}
        pending: dict[str, tuple[dict, object]] = {}  # episode id -> (param row, task)

        def chunk_tasks(chunk):
            for p, t in chunk:
                pending[t.episode_id] = (param_row(spec, p, t), t)
                # once, before the task ships: the worker's streamed verdicts and this row's
                # T2 / max-range bound then share one computation (Scenario.derived)
                theorem_bounds(t.scenario)
            # the first chunks are one task each (see task_stream); later ones are cut for
            # all the workers, in tasks of the sweep's kinematic task size
            first = n_chunks < workers and len(chunk) <= per_task
            yield from make_tasks(
                [t for _, t in chunk], 1 if first else workers, kinematic_chunk=per_task
            )

        # Pipelined start: the first `workers` chunks hold one kinematic task each (the size
        # that splits the whole sweep evenly over the workers, kinematic_task_size), so the
        # first worker starts after one task's worth of resolution and the parent resolves
        # the next while it runs; then chunks of about CHUNK episodes
        # this spec's episodes not yet done (an --extend's table also holds earlier specs')
        todo = max(0, n_expanded - table.count_done(folder.stamp["spec_hash"]))
        todo = todo if limit is None else min(todo, limit)
        per_task = kinematic_task_size(todo, workers)
        n_chunks = 0

        def task_stream():
            nonlocal n_chunks
            chunk = []
            for p, t in iter_resolved(spec, resolver):
                count["total"] += 1
                if t.episode_id in done:
                    count["skipped"] += 1
                elif limit is not None and count["queued"] >= limit:
                    count["deferred"] += 1
                else:
                    count["queued"] += 1
                    eta.add(t.model, t.scenario.t_final)
                    chunk.append((p, t))
                    size = per_task if n_chunks < workers else max(1, CHUNK // per_task) * per_task
                    if len(chunk) >= size:
                        yield from chunk_tasks(chunk)
                        n_chunks += 1
                        chunk = []
            yield from chunk_tasks(chunk)

        eta = _Eta()
        bar = None
        if progress:
            from tqdm import tqdm

            if todo:
                bar = tqdm(
                    total=todo,
                    unit="ep",
                    desc=spec.name,
                    bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]",
                )
        n_run = 0
        in_flight = [0]  # episodes finished inside the tasks still running

        def in_task(n: int) -> None:
            # heard just before a finished task's rows arrive (without that task's share):
            # the bar never steps back; the rows then make it exact
            in_flight[0] = n
            if n_run + n > bar.n:
                bar.n = n_run + n
                bar.refresh()

        results = (
            _ray_results(task_stream(), address, workers)
            if backend == "ray"
            else _local_results(
                task_stream(), workers, on_progress=in_task if bar is not None else None
            )
        )
        try:
            for res in results:
                rows = []
                for eid, m in res:
                    prow, t = pending.pop(eid)
                    rows.append({**prow, **metric_row(t, m, team)})
                table.append(rows)
                n_run += len(rows)
                for r in rows:
                    eta.done(r["model"], r["t_final"], r["wall_time_s"])
                if bar is not None:
                    bar.set_postfix_str(eta.text(workers), refresh=False)
                    bar.n = n_run + in_flight[0]  # in_flight: none of these rows
                    bar.refresh()
                if on_rows is not None:
                    on_rows(n_run)
        finally:
            if bar is not None:
                if bar.n == n_run and n_run == count["queued"]:
                    bar.total = n_run  # duplicates removed: the bar ends full
                    bar.refresh()
                bar.close()
        cols = read_results(out)
        write_parquet(out, cols)
    errors = [i for i, st in enumerate(cols.get("status", [])) if st == "error"]
    return SweepReport(
        n_total=count["total"],
        n_skipped=count["skipped"],
        n_run=n_run,
        wall_s=time.perf_counter() - t_start,
        write_s=table.write_seconds,
        out=out,
        n_deferred=count["deferred"],
        n_errors=len(errors),
        first_error=str(cols["message"][errors[0]]) if errors else "",
        n_dropped=table.n_dropped,
        n_replaced=n_replaced,
    )
