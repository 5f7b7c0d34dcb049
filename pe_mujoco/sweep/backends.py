"""Backends: where the tasks run (a local process pool, or Ray tasks); each yields the
tasks' results as they finish."""

from __future__ import annotations

import os

from pe_mujoco.scenarios import ScenarioError
from pe_mujoco.sweep.execute import run_task


def _ray_results(tasks, address: str | None, workers: int):
    try:
        import ray
    except ImportError:
        raise ScenarioError(
            "--backend ray needs Ray: pip install 'pe-mujoco[ray]' (or ray[default])"
        ) from None
    if not ray.is_initialized():
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(run_task)
    pending = [remote.remote(t) for t in tasks]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for ref in ready:
            yield ray.get(ref)


def _ignore_sigint() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local_results(tasks, workers: int):
    """Run ``tasks`` on a local process pool, yielding each result as it finishes.

    Workers ignore SIGINT: on Ctrl-C (or any error) the parent terminates them at once, so an
    interrupted sweep stops promptly; every finished row is already in the table.
    """
    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            yield run_task(t)
        return
    import multiprocessing as mp

    ctx = mp.get_context("fork") if hasattr(os, "fork") else mp.get_context()
    pool = ctx.Pool(processes=workers, initializer=_ignore_sigint)
    try:
        yield from pool.imap_unordered(run_task, tasks)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
