"""Executing a sweep's episodes: grouping those that batch together into tasks, and running
one task in a worker through the execution layer (:mod:`pe_mujoco.studies.execute`: the
kinematic batch integrator, the serial integrator, batched MuJoCo)."""

from __future__ import annotations

import math
from typing import Any

from pe_mujoco.spec.registry import Engine
from pe_mujoco.spec.scenarios import non_default
from pe_mujoco.studies.execute import (  # noqa: F401 - the runners, as a sweep task names them
    _error_result,
    _run_kinematic,
    _run_kinematic_serial,
    _run_mujoco,
    _run_mujoco_serial,
)
from pe_mujoco.studies.sweep.resolution import EpisodeTask, batch_key

#: A task's runner by its kind (pe_mujoco.studies.execute); looked up by name at call time.
RUNNERS = {
    "kinematic": lambda group, nthread: _run_kinematic(group),
    "kinematic-serial": lambda group, nthread: _run_kinematic_serial(group),
    "mujoco": lambda group, nthread: _run_mujoco(group, nthread),
    "mujoco-serial": lambda group, nthread: _run_mujoco_serial(group, keep_trajectory=False),
}


def run_task(task: tuple[str, list[EpisodeTask], int]) -> list[tuple[str, dict]]:
    """Run one task (model, episodes that batch together, threads); [(episode_id, raw)].

    A batch that raises is retried one episode at a time so that only the episode at fault
    is recorded as an error."""
    model, eps, nthread = task

    def run(group):
        return RUNNERS[model](group, nthread)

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
        elif t.scenario.stl:
            # STL properties need the run's whole series, which the batched kernel does not
            # keep (it rebuilds only the verdicts' series): these episodes run through the
            # run service, one a task
            key = ("mujoco-serial",)
        else:  # one compiled scene per batch: the model's options and the team's size
            key = ("mujoco", model_key(t.config, t.scenario.n_pursuers))
        groups.setdefault(key, []).append(t)
    tasks = []
    serial: list[EpisodeTask] = []
    n_total = len(episodes)
    for key, group in groups.items():
        if key[0] == "mujoco-serial":
            tasks.extend((key[0], [t], 1) for t in group)
            continue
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
