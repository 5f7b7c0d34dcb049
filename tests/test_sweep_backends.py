"""The local backend survives dead workers (pe_mujoco.studies.sweep.backends)."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import textwrap

import numpy as np
import pytest

from pe_mujoco.studies.sweep import load_spec, read_results, run_sweep

# 6 kinematic groups (one per gain) x 4 starts: several tasks for 2 workers
SPEC = """
name = "w"
base = "pursuit-case2"
[set]
capture_radius = 0.1
t_final = 4.0
[grid]
"law.k" = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
[random]
n = 4
seed = 1
"ic.rho0" = { uniform = [1.0, 3.0] }
"ic.gamma0" = { uniform = ["-pi", "pi"] }
"""


def _spec(tmp_path):
    p = tmp_path / "w.toml"
    p.write_text(textwrap.dedent(SPEC))
    return load_spec(p)


def _table(path):
    cols = read_results(path)
    order = np.argsort(cols["episode_id"])
    return {k: v[order] for k, v in cols.items() if k != "wall_time_s"}


def test_sigkill_of_a_worker_mid_sweep_completes_every_episode_once(tmp_path):
    spec = _spec(tmp_path)
    run_sweep(spec, tmp_path / "ref", workers=1, progress=False)
    killed = []

    def kill_one(n_done):
        if not killed:
            victim = mp.active_children()[0]
            os.kill(victim.pid, signal.SIGKILL)
            killed.append(victim.pid)

    rep = run_sweep(spec, tmp_path / "o", workers=2, progress=False, on_rows=kill_one)
    assert killed and rep.n_run == rep.n_total == 24
    ref, got = _table(tmp_path / "ref"), _table(tmp_path / "o")
    assert len(set(got["episode_id"])) == len(got["episode_id"]) == 24
    assert (got["status"] == "captured").all() == (ref["status"] == "captured").all()
    for k in ref:
        if ref[k].dtype.kind == "f":
            np.testing.assert_array_equal(ref[k], got[k], err_msg=k)
        else:
            assert list(ref[k]) == list(got[k]), k
    assert not mp.active_children()  # no worker left behind


def test_an_episode_that_always_kills_its_worker_is_recorded_with_the_reason(tmp_path, monkeypatch):
    from pe_mujoco.studies.sweep import execute

    def crashing(real):
        def run(tasks):  # like a segfault inside the simulator, for some starts only
            if any(t.scenario.law.k == 0.3 and t.scenario.initial_errors[0] > 2.0 for t in tasks):
                os.kill(os.getpid(), signal.SIGKILL)
            return real(tasks)

        return run

    for name in ("_run_kinematic", "_run_kinematic_serial"):
        monkeypatch.setattr(execute, name, crashing(getattr(execute, name)))
    spec = _spec(tmp_path)
    rep = run_sweep(spec, tmp_path / "o", workers=2, progress=False)
    cols = read_results(tmp_path / "o")
    assert rep.n_run == 24 and len(set(cols["episode_id"])) == 24
    bad = cols["status"] == "error"
    k3 = (cols["k"] == 0.3) & (cols["rho0"] > 2.0)
    assert bad.any() and list(bad) == list(k3)  # the crashing episodes, not their batch-mates
    assert all("killed by SIGKILL" in m for m in cols["message"][bad])
    assert (cols["status"][~bad] != "error").all()
    assert not mp.active_children()


def test_workers_orphaned_by_a_killed_parent_stop_silently(tmp_path):
    """kill -9 of the sweep: its workers stop at once (no task finished into a broken pipe,
    no traceback), and the same command then completes the sweep."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    spec = tmp_path / "w.toml"
    spec.write_text(textwrap.dedent(SPEC).replace("t_final = 4.0", "t_final = 30.0"))
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "pe_mujoco.cli.main", "sweep", str(spec), "--out", str(out),
           "--workers", "2", "--no-progress"]  # fmt: skip
    err = open(tmp_path / "err.txt", "w")
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
    children: list[int] = []
    deadline = time.time() + 60
    while time.time() < deadline and len(children) < 2:
        kids = Path(f"/proc/{p.pid}/task/{p.pid}/children")
        children = [int(c) for c in kids.read_text().split()] if kids.exists() else []
        time.sleep(0.05)
    assert len(children) == 2
    p.kill()
    p.wait()
    time.sleep(1.0)
    alive = [c for c in children if Path(f"/proc/{c}").exists() and
             Path(f"/proc/{c}/stat").read_text().split()[2] != "Z"]  # fmt: skip
    assert not alive
    err.close()
    assert "Traceback" not in (tmp_path / "err.txt").read_text()
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    ids = read_results(out)["episode_id"]
    assert len(ids) == len(set(ids)) == 24


@pytest.mark.slow
def test_high_gain_kinematic_rows_capture_like_the_serial_integrator(tmp_path):
    """k = 3000 1/s: the batch integrator's 1 ms floor used to take RK4 past its stability
    limit (NaN, then an IndexError row); now it steps with the stiffness and captures."""
    from pe_mujoco.engines.kinematic import simulate
    from pe_mujoco.studies.sweep import resolve

    p = tmp_path / "k.toml"
    p.write_text(HIGH_GAIN)
    spec = load_spec(p)
    run_sweep(spec, tmp_path / "o", workers=1, progress=False)
    cols = read_results(tmp_path / "o")
    assert list(cols["status"]) == ["captured"]
    ((_, t),) = resolve(spec)
    ref = simulate(t.scenario)
    assert ref.captured
    assert cols["capture_time"][0] == pytest.approx(ref.capture_time, rel=1e-3)


HIGH_GAIN = """
base = "pursuit-case2"
[set]
capture_radius = 0.1
t_final = 5.0
"law.k" = 3000.0
"ic.rho0" = 0.5
"ic.gamma0" = 0.5
"""


def test_a_non_finite_integrator_state_is_a_diverged_row_not_an_error(monkeypatch):
    """Whatever still goes wrong in the batch integrator is recorded as `diverged` with the
    reason (here: a NaN injected into the pursuit law's turn rate after t = 1 s)."""
    from controllers.pursuit import PursuitLaw
    from pe_mujoco.studies.sweep import Resolver, parse_spec
    from pe_mujoco.studies.sweep.execute import _run_kinematic

    spec = parse_spec({"base": "pursuit-case2", "set": {"t_final": 2.0}})
    t = Resolver(spec)({"model": "kinematic", "seed": 0})
    real = PursuitLaw.command

    def nan_after_1s(self, tt, rho, delta, gamma, opponent_speed=None):
        v, w = real(self, tt, rho, delta, gamma, opponent_speed)
        return v, np.where(np.asarray(tt) > 1.0, np.nan, w)

    monkeypatch.setattr(PursuitLaw, "command", nan_after_1s)
    (row,) = _run_kinematic([t])
    assert row["status"] == "diverged" and "non-finite state after t = 0.9" in row["message"]


@pytest.mark.parametrize("workers", [1, 2])
def test_progress_moves_as_episodes_of_a_mujoco_batch_finish(workers):
    """One MuJoCo task of three episodes that end at different times: the worker reports
    1, then 2 finished episodes inside the running task before its result arrives."""
    from pe_mujoco.studies.sweep import parse_spec, resolve
    from pe_mujoco.studies.sweep.backends import _local_results

    spec = parse_spec(
        {
            "name": "p",
            "base": "pursuit-case2",
            "models": ["mujoco"],
            "set": {"capture_radius": 0.1},
            "grid": {"t_final": [0.2, 0.4, 0.8]},  # one batch, three end times
        }
    )
    tasks = [("mujoco", [t for _, t in resolve(spec)], 1)]  # (model, episodes, threads)
    heard, results = [], []
    for res in _local_results(iter(tasks), workers, on_progress=heard.append):
        results.append((list(heard), res))
    ((before, res),) = results
    assert sorted(m["end_time"] for _, m in res) == pytest.approx([0.2, 0.4, 0.8])
    assert [n for n in before if n] == [1, 2]  # inside the task, as each finished
    assert heard[-1] == 0  # nothing in flight once the result is out


def test_the_sweep_bar_moves_per_episode_and_never_steps_back(tmp_path, capsys):
    """Three MuJoCo tasks of two episodes each on two workers: the bar shows counts
    from 0 to 6 in order (per episode, not per task), never a smaller one after a larger."""
    import re

    from pe_mujoco.studies.sweep import parse_spec

    spec = parse_spec(
        {
            "name": "bar",
            "base": "pursuit-case2",
            "models": ["mujoco"],
            "set": {"capture_radius": 0.1},
            "grid": {"t_final": [0.2, 0.3, 0.4, 0.5, 0.6, 0.7]},
        }
    )
    run_sweep(spec, tmp_path / "o", workers=2, progress=True)
    shown = [int(n) for n in re.findall(r"\| *(\d+)/6 ", capsys.readouterr().err)]
    assert shown == sorted(shown) and shown[-1] == 6, shown
    assert len(set(shown)) >= 5, shown  # more than the two per-task steps
