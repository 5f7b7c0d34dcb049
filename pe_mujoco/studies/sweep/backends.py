"""Backends: where the tasks run (a local process pool, or Ray tasks); each yields the
tasks' results as they finish."""

from __future__ import annotations

import itertools
import os
import signal
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from pe_mujoco.spec.scenarios import ScenarioError
from pe_mujoco.studies import execute, guard
from pe_mujoco.studies.sweep.execute import run_task

#: Seconds to wait for a Ray cluster's address to answer before giving up.
RAY_CONNECT_TIMEOUT_S = 5.0


def start_ray(address: str | None, workers: int) -> None:
    """Ray is installed and, if ``address`` names a host and port (``HOST:PORT`` or
    ``ray://HOST:PORT``), something answers there within :data:`RAY_CONNECT_TIMEOUT_S`
    (``ray.init`` itself waits minutes on a wrong address), then joins that cluster or
    starts a local one with ``workers`` CPUs; a failure is one line."""
    try:
        import ray
    except ImportError:
        raise ScenarioError(
            "--backend ray needs Ray: pip install 'pe-mujoco[ray]' (or ray[default])"
        ) from None
    if address and address != "auto":
        _check_address(address)
    if not ray.is_initialized():
        if address:
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError) as e:
                raise ScenarioError(
                    f"--address {address!r}: cannot join a Ray cluster there "
                    f"({str(e).splitlines()[0][:120]}): allowed the address of a running "
                    "cluster ('ray start --head' prints it), or no --address for a local one"
                ) from None
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            _start_reaper()


def _start_reaper() -> None:
    """The local Ray instance dies with this process, even by SIGKILL
    (:mod:`pe_mujoco.studies.sweep.reaper`, a separate interpreter in its own session)."""
    import subprocess
    import sys

    from pe_mujoco.studies.sweep import reaper

    try:
        subprocess.Popen(
            [sys.executable, reaper.__file__, str(os.getpid())],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True, close_fds=True,
        )  # fmt: skip
    except OSError:
        pass  # no reaper: Ray's own fate-sharing still stops the GCS and the raylet


def _check_address(address: str) -> None:
    """One line (a ScenarioError) unless a Ray cluster answers at ``address`` within
    :data:`RAY_CONNECT_TIMEOUT_S`: the host resolves and the port accepts a connection, then
    (``HOST:PORT``, a cluster's GCS) a gRPC call of the GCS's first service
    (:data:`GCS_PROBE`, the call ``ray.init`` starts with) gets a Ray answer: a reply, or a
    refusal for want of the cluster's auth token (a GCS with token authentication). Anything
    else that listens there (an HTTP server, a proxy: "unimplemented", 404) is refused in
    well under a second, where ``ray.init`` retries for 20 s and prints 20 lines. A Ray
    Client address (``ray://``) gets the connection check only."""
    import socket
    import time

    hostport = address.split("://", 1)[-1].rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536 or not host:
        raise ScenarioError(
            f"--address {address!r}: allowed HOST:PORT (port 1-65535), ray://HOST:PORT or auto"
        )
    t0 = time.monotonic()
    try:
        socket.create_connection((host.strip("[]"), int(port)), RAY_CONNECT_TIMEOUT_S).close()
    except OSError as e:
        reason = "timed out" if isinstance(e, TimeoutError) else (e.strerror or str(e))
        raise ScenarioError(
            f"--address {address!r}: no Ray cluster answers there ({reason} within "
            f"{RAY_CONNECT_TIMEOUT_S:g} s): allowed the address of a running cluster "
            "('ray start --head' prints it), or no --address for a local one"
        ) from None
    if "://" in address:
        return
    left = max(0.5, RAY_CONNECT_TIMEOUT_S - (time.monotonic() - t0))
    answer = _probe_gcs(hostport, left)
    if answer is not None:
        raise ScenarioError(
            f"--address {address!r}: something listens there but it is not a Ray cluster's "
            f"GCS ({answer}): allowed the address of a running cluster ('ray start --head' "
            "prints it), or no --address for a local one"
        )


#: The gRPC method :func:`_check_address` calls: the GCS's cluster id, ``ray.init``'s first
#: call (an empty request).
GCS_PROBE = "/ray.rpc.NodeInfoGcsService/GetClusterId"


def _probe_gcs(hostport: str, timeout: float) -> str | None:
    """None if a Ray GCS answers :data:`GCS_PROBE` at ``hostport`` within ``timeout`` s (a
    reply, or UNAUTHENTICATED: a GCS that wants the cluster's token), else what came back
    (gRPC's status and details, shortened). Without grpc (a dependency of Ray): None."""
    try:
        import grpc
    except ImportError:
        return None
    channel = grpc.insecure_channel(hostport)
    try:
        call = channel.unary_unary(
            GCS_PROBE, request_serializer=lambda b: b, response_deserializer=lambda b: b
        )
        call(b"", timeout=timeout)
        return None
    except grpc.RpcError as e:
        code = e.code()
        if code == grpc.StatusCode.UNAUTHENTICATED:
            return None
        details = " ".join((e.details() or "").split())[:80]
        return f"{code.name.lower()}: {details}" if details else code.name.lower()
    finally:
        channel.close()


def _ray_results(tasks: Iterable, address: str | None, workers: int, fn: Callable = run_task):
    """Run ``tasks`` as Ray tasks, at most ``2 * workers`` in flight, yielding each result as
    it finishes (:func:`start_ray` first). ``fn`` runs one task (default :func:`run_task`; the
    falsifier passes its own). Ray reruns a task whose worker dies up to
    :data:`TASK_RETRIES` times; a task that still fails (``WorkerCrashedError``, or any other
    Ray error) comes back as (episode_id, error) pairs, one per item, as a lost task does from
    the local pool: its episodes become error rows and the sweep goes on."""
    import ray

    if not ray.is_initialized():
        start_ray(address, workers)

    remote = ray.remote(fn).options(max_retries=TASK_RETRIES)
    pending: dict = {}  # object ref -> its task

    def result(ref):
        task = pending.pop(ref)
        try:
            return ray.get(ref)
        except ray.exceptions.RayError as e:
            reason = str(e).strip().splitlines()[0][:300] if str(e).strip() else ""
            msg = f"Ray task failed after {TASK_RETRIES} retries: {type(e).__name__}: {reason}"
            items = next((x for x in task if isinstance(x, list)), [])
            return [(t.episode_id, {"status": "error", "message": msg, "captured": False})
                    for t in items]  # fmt: skip

    for t in tasks:
        pending[remote.remote(t)] = t
        while len(pending) >= 2 * workers:
            ready, _ = ray.wait(list(pending), num_returns=1)
            yield result(ready[0])
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        yield result(ready[0])


# --- the local process pool -------------------------------------------------------------------
#: How many times a task whose worker process died is run again (whole) before its episodes
#: are run one by one, each with as many retries; an episode whose worker still dies is
#: recorded as an error with the reason.
TASK_RETRIES = 2

#: File descriptors a worker closes after the fork (the output folder's lock,
#: pe_mujoco.studies.guard), so that a worker orphaned by a killed parent never holds what the
#: parent held.
INHERITED_FDS = guard.INHERITED_FDS


def _die_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); a worker orphaned
    by ``kill -9`` of the sweep then stops at once instead of finishing its task into a broken
    pipe. Elsewhere the worker notices at its next send and exits silently."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(0)


def _worker_main(conn, close: list, parent: int, fn: Callable = run_task) -> None:
    """A worker: receive (key, task), send (key, fn(task)); exit on None or EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's "SIGTERM as Ctrl-C"
    _die_with_parent(parent)
    for c in close:  # the other workers' pipe ends, inherited through fork
        c.close()
    for fd in INHERITED_FDS:
        try:
            os.close(fd)
        except OSError:
            pass
    try:
        while True:
            msg = conn.recv()
            if msg is None:
                break
            key, task = msg
            execute.progress_sink = lambda n, key=key: conn.send(("progress", key, n))
            try:
                res = fn(task)
            finally:
                execute.progress_sink = None
            conn.send((key, res))
    except (EOFError, OSError):  # parent gone (BrokenPipe, reset): nothing to report to
        pass


def _describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


@dataclass
class _Job:
    key: int
    task: tuple  # (model, [EpisodeTask, ...], nthread)
    attempt: int = 0  # how many times it was started before
    alone: bool = False  # split out of a task that kept killing its worker


class _Worker:
    def __init__(self, ctx, others: list, fn: Callable = run_task) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(
            target=_worker_main,
            args=(child, [w.conn for w in others], os.getpid(), fn),
            daemon=True,
        )
        self.proc.start()
        child.close()
        self.job: _Job | None = None

    def stop(self, kill: bool) -> None:
        if kill:
            self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except OSError:
                self.proc.kill()
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


def _lost(job: _Job, reason: str, retries: int) -> list[tuple[str, dict]]:
    """Rows for the episodes of a job whose worker kept dying."""
    eps = job.task[1]
    tries = job.attempt + 1
    msg = (
        f"worker process {reason} running this episode alone on each of {tries} attempts, "
        f"after the worker of its batch died {retries + 1} times"
        if job.alone
        else f"worker process {reason} on each of {tries} attempts"
    )
    return [(t.episode_id, {"status": "error", "message": msg, "captured": False}) for t in eps]


def _local_results(
    tasks: Iterable,
    workers: int,
    retries: int = TASK_RETRIES,
    fn: Callable = run_task,
    on_progress: Callable[[int], None] | None = None,
):
    """Run ``tasks`` on ``workers`` local processes, yielding each result as it finishes.

    Each worker holds one task at a time, so the parent knows which task a dead worker held
    (SIGKILL, out-of-memory kill, a crash inside MuJoCo): that task is started again on a fresh
    worker up to ``retries`` times; then its episodes are run one by one, each retried as
    often, and an episode whose worker still dies is recorded as an error naming the signal.
    Tasks are pulled from the iterable as workers free up (bounded memory). Workers ignore
    SIGINT: on Ctrl-C (or any error) the parent kills them at once, so an interrupted sweep
    stops promptly; every finished row is already in the table.

    ``on_progress(n)``, if given, hears how many episodes have finished inside the tasks
    still running (not yet yielded), as workers report them (a MuJoCo batch, a serial
    kinematic task), so a bar can move inside a long task.

    ``fn`` runs one task (default :func:`run_task`); a task is (kind, [item, ...], extra) with
    items that have an ``episode_id`` (the falsifier passes its own evaluation function and
    candidates, and turns the (episode_id, error) pairs of a lost task into its rows).
    """
    if isinstance(tasks, list) and len(tasks) <= 1:
        workers = 1  # one task: run it here, no process to start
    it = iter(tasks)
    if workers <= 1:
        for t in it:
            execute.progress_sink = on_progress
            try:
                res = fn(t)
            finally:
                execute.progress_sink = None
            if on_progress is not None:
                on_progress(0)
            yield res
        return
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("fork")
    queue: deque[_Job] = deque()  # jobs to (re)start before pulling new tasks
    keys = itertools.count()
    pool: list[_Worker] = []
    more = True

    ahead: list = []  # the next task, drawn while the workers run
    partial: dict[int, int] = {}  # job key -> episodes its worker reported finished

    def draw() -> None:
        nonlocal more
        if more and not ahead:
            t = next(it, None)
            if t is None:
                more = False
            else:
                ahead.append(t)

    def next_job() -> _Job | None:
        if queue:
            return queue.popleft()
        draw()
        return _Job(next(keys), ahead.pop()) if ahead else None

    def feed(w: _Worker) -> None:
        w.job = next_job()
        if w.job is not None:
            w.conn.send((w.job.key, w.job.task))

    failed = False
    try:
        for _ in range(workers):
            w = _Worker(ctx, pool, fn)
            pool.append(w)
            feed(w)
            if w.job is None:
                break
        while True:
            busy = [w for w in pool if w.job is not None]
            if not busy:
                break
            # resolve and group the next task now, while every worker is busy, rather than
            # when one frees up and waits for it (a streamed sweep forms tasks lazily)
            if len(busy) == len(pool):
                draw()
            ready = set(wait([w.conn for w in busy] + [w.proc.sentinel for w in busy]))
            for i, w in enumerate(pool):
                if w.job is None or not (w.conn in ready or w.proc.sentinel in ready):
                    continue
                res = None
                if w.conn.poll():
                    try:
                        msg = w.conn.recv()
                    except (EOFError, OSError):
                        msg = None
                    if msg is not None and msg[0] == "progress":
                        partial[w.job.key] = msg[2]
                        if on_progress is not None:
                            on_progress(sum(partial.values()))
                        continue
                    if msg is not None:
                        key, res = msg
                partial.pop(w.job.key, None)
                if res is not None:
                    feed(w)  # keep the worker busy while the caller writes the rows
                    if on_progress is not None:
                        on_progress(sum(partial.values()))
                    yield res
                    continue
                # the worker died holding its job
                job = w.job
                w.job = None
                w.proc.join()
                reason = _describe_exit(w.proc.exitcode)
                w.conn.close()
                pool[i] = _Worker(ctx, [x for x in pool if x is not w], fn)
                if job.attempt < retries:  # a transient death (an OOM kill) is retried,
                    # a batch whole and an episode split out of one alike
                    queue.appendleft(_Job(job.key, job.task, job.attempt + 1, job.alone))
                elif len(job.task[1]) > 1:
                    model, eps, nthread = job.task
                    for t in reversed(eps):
                        queue.appendleft(_Job(next(keys), (model, [t], nthread), 0, True))
                else:
                    lost = _lost(job, reason, retries)
                    feed(pool[i])
                    yield lost
                    continue
                feed(pool[i])
    except BaseException:
        failed = True
        raise
    finally:
        for w in pool:
            w.stop(kill=failed or w.job is not None)
