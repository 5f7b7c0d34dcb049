"""Long single runs: a plan sized to nothing, logs streamed to disk with the same numbers,
Ctrl-C keeping what was computed, runs above 1e7 samples refused without --long, and the
memory of a streamed run flat in t_final."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.cli.main import main
from pe_mujoco.engines.mujoco import serial as mujoco_sim
from pe_mujoco.engines.mujoco.episode import build_plan, rules
from pe_mujoco.engines.mujoco.episode import controller as controller_mod
from pe_mujoco.engines.mujoco.episode import plan as plan_mod
from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.spec.trajectory import _SERIES, Trajectory

NOISE = {"mujoco.pose_noise_m": 0.004, "mujoco.heading_noise_rad": 0.002}


def _old_noise(plan):
    """The plan's noise as it was drawn before blocks: one draw over the whole grid."""
    cfg = plan.config
    std = np.tile([cfg.pose_noise_m, cfg.pose_noise_m, cfg.heading_noise_rad], 2)
    return np.random.default_rng(plan.seed).normal(size=(plan.n_samples, 6)) * std


def _old_table(plan):
    """The opponent table as it was built before blocks: the strategy over the whole grid."""
    n = plan.n_samples
    t = np.arange(n) * plan.control_dt
    v, w = plan.opponent.command(t, np.ones(n), np.zeros(n), np.zeros(n))
    return np.stack(np.broadcast_arrays(v, w, t)[:2], axis=1).astype(float)


@pytest.mark.parametrize("seed", [0, 3, 12345])
@pytest.mark.parametrize(
    "overrides",
    [
        {"mujoco.pose_noise_m": 0.01},
        {"mujoco.heading_noise_rad": 0.003, "mujoco.latency_steps": 3},
        NOISE,
    ],
)
def test_noise_blocks_equal_one_draw_over_the_grid(seed, overrides):
    plan = build_plan(get_scenario("evasion-case1", {"t_final": 70.0, **overrides}), seed=seed)
    ref = _old_noise(plan)
    edges = [0, 1, 2, 999, 3001, 3002, 5555, plan.n_samples + 50]
    got = np.concatenate([plan.noise_block(a, b) for a, b in zip(edges, edges[1:], strict=False)])
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(plan.noise_block(4000, 4100), ref[4000:4100])  # backwards
    np.testing.assert_array_equal(plan.noise, ref)
    for k in (6999, 0, 1234, 7000):  # any order, from the cached blocks
        np.testing.assert_array_equal(plan.noise_row(k), ref[k])


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("pursuit-case1", {}),  # sinusoids
        ("pursuit-case2", {}),
        ("evasion-case1", {"opponent.kind": "random", "opponent.omega_bound": 0.8}),
        (
            "evasion-case1",
            {"opponent.kind": "bang-bang", "opponent.amplitude": 0.5, "opponent.period": 3.3},
        ),  # fmt: skip
        ("pursuit-case1", {"opponent.kind": "constant", "opponent.omega0": 0.2}),
    ],
)
def test_opponent_blocks_equal_the_table_over_the_grid(name, overrides):
    plan = build_plan(get_scenario(name, {"t_final": 90.0, **overrides}), seed=1)
    assert plan.has_open_loop
    ref = _old_table(plan)
    edges = [0, 7, 10_000 - 1, 10_001, 4321 + 3000, plan.n_samples]
    edges = sorted(set(edges))
    got = np.concatenate(
        [plan.opponent_block(a, b) for a, b in zip(edges, edges[1:], strict=False)]
    )
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(plan.open_loop, ref)
    for k in (8999, 3, 8999):
        assert plan.opponent_at(k, 1.0, 0.0, 0.0) == tuple(ref[k])


def test_a_plan_of_1e7_seconds_allocates_nothing_sized_to_t_final():
    sc = get_scenario("evasion-case1", {"t_final": 1e7, **NOISE})
    tracemalloc.start()
    t0 = time.perf_counter()
    plan = build_plan(sc, seed=2)
    plan.noise_row(0), plan.opponent_at(0, 1.0, 0.0, 0.0)
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert plan.n_samples == 1_000_000_001
    assert peak < 5e6 and wall < 2.0  # one block of 10,000 rows, not 1e9


def test_unwrap_in_chunks_is_np_unwrap_bit_for_bit():
    rng = np.random.default_rng(0)
    p = np.cumsum(rng.normal(scale=1.5, size=5000))
    p = (p + np.pi) % (2 * np.pi) - np.pi  # wrapped, with many jumps
    p[100] = np.pi  # boundary values
    p[101] = -np.pi
    ref = np.unwrap(p)
    u = mujoco_sim._Unwrap()
    parts = [
        u(p[a:b]) for a, b in zip([0, 1, 1, 2, 777, 3000], [1, 1, 2, 777, 3000, 5000], strict=True)
    ]
    np.testing.assert_array_equal(np.concatenate(parts), ref)
    # several series at once (every robot's yaw: one row each), in the same chunks
    q = np.stack([p, p[::-1], -p])
    u = mujoco_sim._Unwrap()
    cuts = zip([0, 1, 1, 2, 777, 3000], [1, 1, 2, 777, 3000, 5000], strict=True)
    parts = [u(q[:, a:b]) for a, b in cuts]
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), np.unwrap(q, axis=-1))
    np.testing.assert_array_equal(np.concatenate(parts, axis=1)[1], np.unwrap(p[::-1]))
    # a first chunk with no step of pi (the short path), then chunks with jumps; -0.0
    # entries: np.unwrap keeps the first one's sign and turns the others into +0.0
    s = np.concatenate([np.linspace(-3.0, 3.0, 400), p[:600]])
    s[[0, 5, 9]] = -0.0
    s = np.stack([s, -s])
    ref = np.unwrap(s, axis=-1)
    u = mujoco_sim._Unwrap()
    got = np.concatenate([u(s[:, a:b]) for a, b in ((0, 300), (300, 700), (700, 1000))], axis=1)
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(ref))


class _CtrlC(EpisodeHook):
    """Raises KeyboardInterrupt at control sample ``at`` (as Ctrl-C would)."""

    def __init__(self, at: int) -> None:
        self.at = at

    def control_step(self, k, sp):
        if k == self.at:
            raise KeyboardInterrupt


def _same(a: Trajectory, b: Trajectory, n: int | None = None) -> None:
    n = len(b.t) if n is None else n
    for k in _SERIES:
        np.testing.assert_array_equal(np.asarray(getattr(a, k)), getattr(b, k)[:n], err_msg=k)
    assert a.extra.keys() == b.extra.keys()
    for k in b.extra:
        np.testing.assert_array_equal(np.asarray(a.extra[k]), b.extra[k][:n], err_msg=k)


@pytest.fixture
def small_chunks(monkeypatch):
    """Spill above 100 samples, in chunks of 333, plan blocks of 250: many of each."""
    monkeypatch.setattr(mujoco_sim, "LOG_CHUNK", 333)
    monkeypatch.setattr(mujoco_sim, "SPILL_SAMPLES", 100)
    monkeypatch.setattr(controller_mod, "PLAN_BLOCK", 250)  # the kernels' controller step
    monkeypatch.setattr(plan_mod, "PLAN_BLOCK", 250)


def test_streamed_logs_equal_the_run_in_memory(tmp_path, small_chunks):
    sc = get_scenario("pursuit-case1", {"mujoco.latency_steps": 2, **NOISE})
    ref = mujoco_sim.simulate_mujoco(sc, seed=5)  # no log folder: in memory
    assert not isinstance(ref.rho, np.memmap) and ref.status == "captured"
    tr = mujoco_sim.simulate_mujoco(sc, seed=5, log_dir=tmp_path / "log")
    assert isinstance(tr.rho, np.memmap) and tr.meta["log_dir"] == str(tmp_path / "log")
    assert (tr.status, tr.capture_time) == (ref.status, ref.capture_time)
    _same(tr, ref)
    # trajectory.npz written from the files, read back as one written from memory
    tr.save(tmp_path / "a.npz")
    ref.save(tmp_path / "b.npz")
    a, b = Trajectory.load(tmp_path / "a.npz"), Trajectory.load(tmp_path / "b.npz")
    _same(a, b)
    assert {k: v for k, v in a.meta.items() if k != "log_dir"} == b.meta


@pytest.mark.parametrize("streamed", [False, True])
def test_ctrl_c_keeps_the_samples_computed(tmp_path, small_chunks, streamed):
    sc = get_scenario("evasion-case1", {"t_final": 20.0, **NOISE})
    ref = mujoco_sim.simulate_mujoco(sc, seed=1)
    log = tmp_path / "log" if streamed else None
    with pytest.raises(KeyboardInterrupt):  # not interruptible: it propagates
        mujoco_sim.simulate_mujoco(sc, seed=1, hooks=[_CtrlC(700)], log_dir=log)
    tr = mujoco_sim.simulate_mujoco(sc, seed=1, hooks=[_CtrlC(1000)], log_dir=log,
                                    interruptible=True)  # fmt: skip
    assert tr.status == rules.INTERRUPTED and len(tr.t) == 1000
    assert not tr.captured and not tr.safety_violated
    _same(tr, ref, 1000)


def test_a_full_disk_is_one_line_naming_the_folder(tmp_path, small_chunks):
    log = tmp_path / "log"
    log.mkdir()
    (log / "rho.f64").symlink_to("/dev/full")  # every write: ENOSPC
    with pytest.raises(UserError, match=r"cannot write the run's streamed logs to .*log.* "
                       r"after [\d,]+ control samples: .+; free disk space"):  # fmt: skip
        mujoco_sim.simulate_mujoco(get_scenario("evasion-case1", {"t_final": 5.0}), log_dir=log)


@pytest.fixture
def disk_fills(monkeypatch):
    """The streamed logs' writes fail with ENOSPC once ``fills.after`` bytes are written (a
    disk that fills during the run); ``fills.written`` counts what got through."""
    import errno

    real = mujoco_sim._write_all

    class Fills:
        after = 10**12
        written = 0

    def write_all(f, values):
        if Fills.written + values.nbytes > Fills.after:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        Fills.written += values.nbytes
        real(f, values)

    monkeypatch.setattr(mujoco_sim, "_write_all", write_all)
    return Fills


def test_a_disk_filling_mid_run_keeps_the_samples_written(tmp_path, small_chunks, disk_fills):
    """ENOSPC after some chunks: the run ends with status disk_full and the samples already
    on disk, equal to the same run's in memory; the plausibility figures are kept."""
    sc = get_scenario("evasion-case1", {"t_final": 20.0, **NOISE})
    ref = mujoco_sim.simulate_mujoco(sc, seed=1)
    disk_fills.after = 4 * 60 * 333 * 8  # about four chunks of the kernel's ~60 series
    tr = mujoco_sim.simulate_mujoco(sc, seed=1, log_dir=tmp_path / "log")
    n = len(tr.t)
    assert tr.status == rules.DISK_FULL and n % 333 == 0 and 0 < n < len(ref.t)
    assert tr.meta["disk_full"]["samples"] == n and not tr.captured
    for k in _SERIES:
        np.testing.assert_array_equal(np.asarray(getattr(tr, k)), getattr(ref, k)[:n], err_msg=k)
    for k, x in tr.extra.items():
        np.testing.assert_array_equal(np.asarray(x), ref.extra[k][:n], err_msg=k)
    assert tr.meta["hooks"]["plausibility"]  # the figures, from memory


def test_pe_mujoco_run_on_a_filling_disk_is_one_line_and_cleans_up(
    tmp_path, capsys, small_chunks, disk_fills
):
    """Issue 19: one line naming the folder and what was kept; the partial logs removed (the
    disk not left full); a valid summary.json of the samples written; no torn file."""
    out = tmp_path / "o"
    disk_fills.after = 3 * 60 * 333 * 8
    rc = main(["run", "evasion-case1", "--model", "mujoco", "--set", "t_final=20",
               "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("pe-mujoco: error:"), err
    s = json.loads((out / "summary.json").read_text())
    n = s["disk_full"]["samples"]
    for words in (str(out / ".trajectory-log"), f"after {n:,} control samples",
                  f"kept {str(out / 'summary.json')!r}", "partial logs are removed",
                  "No space left on device"):  # fmt: skip
        assert words in err[0], (words, err[0])
    assert s["status"] == "disk_full" and 0 < n < 2001
    assert s["duration"] == s["disk_full"]["end_time"] == pytest.approx((n - 1) * 0.01)
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]  # logs and temporaries gone
    # a disk full before the first chunk: nothing to keep, still one line and no logs left
    disk_fills.after = 0
    assert main(["run", "evasion-case1", "--model", "mujoco", "--set", "t_final=20",
                 "--out", str(tmp_path / "p")]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing was kept" in err[0], err
    assert not (tmp_path / "p" / ".trajectory-log").exists()


def test_run_refuses_1e7_seconds_in_one_line_without_long(tmp_path, capsys):
    t0 = time.perf_counter()
    rc = main(["run", "evasion-case1", "--model", "mujoco", "--set", "t_final=1e7",
               "--out", str(tmp_path / "o")])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 2 and time.perf_counter() - t0 < 5.0
    assert len(err.splitlines()) == 1 and "1,000,000,001 MuJoCo control samples" in err
    assert "GB of logs on disk" in err and " h at " in err and "--long" in err
    assert not (tmp_path / "o" / "trajectory.npz").exists()
    # the kinematic model's trajectory is held in memory: refused likewise, with a sample_dt
    assert main(["run", "evasion-case1", "--set", "t_final=1e7", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "1,000,000,001 kinematic samples" in err
    assert "GB (" in err and "--set sample_dt=1" in err


def test_run_streams_a_long_run_and_removes_its_log_folder(tmp_path, monkeypatch):
    from pe_mujoco.outputs.recording import read_recording
    from pe_mujoco.studies import runs

    monkeypatch.setattr(mujoco_sim, "SPILL_SAMPLES", 300)
    monkeypatch.setattr(mujoco_sim, "LOG_CHUNK", 128)
    monkeypatch.setattr(runs, "FIGURE_SAMPLES", 200)  # figure and recording decimated
    out = tmp_path / "o"
    assert main(["run", "evasion-case1", "--model", "both", "--set", "t_final=8", "--out",
                 str(out), "--plot", "--rrd", str(tmp_path / "r.rrd")]) == 0  # fmt: skip
    tr = Trajectory.load(out / "mujoco" / "trajectory.npz")
    assert len(tr.t) == 801 and tr.status == "time_limit"  # every sample kept
    assert not (out / "mujoco" / ".trajectory-log").exists()
    assert (out / "figure.png").stat().st_size > 0
    rho = read_recording(tmp_path / "r.rrd", "/plots/range/mujoco")["/plots/range/mujoco"]
    assert len(rho["sim_time"]) <= 200 and rho["sim_time"][-1] == pytest.approx(8.0)


def test_decimated_keeps_the_ends_and_at_most_the_samples():
    t = np.arange(1001) * 0.01
    z = np.zeros((1001, 2))
    tr = Trajectory(t, np.zeros((1001, 3)), np.zeros((1001, 3)), t, t, t, z, z, t, "pursuit",
                    extra={"x": t})  # fmt: skip
    d = tr.decimated(100)
    assert len(d.t) <= 100 and d.t[0] == 0 and d.t[-1] == t[-1] and d.meta["decimated_stride"]
    np.testing.assert_array_equal(d.extra["x"], d.t)
    assert tr.decimated(2000) is tr


@pytest.mark.slow
def test_streamed_run_memory_is_flat_in_t_final():
    """experiments/bench_longrun.py --bounded (~20 s; its full scale, 2000 s and 6000 s, is
    the bench's default): 150 s and 300 s with the kernel's chunk sizes scaled down, so
    both runs stream through many chunks. The C heap's bytes in use (to the byte) grow by
    the same amount at both lengths and within the bound; peak resident memory within the
    bench's bound of the memory before the run, and not growing either."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
    import bench_longrun

    rows = [bench_longrun.measure(tf, bounded=True) for tf in bench_longrun.BOUNDED_T_FINAL]
    for r in rows:
        assert r["streamed"] and r["status"] == "time_limit"
        assert r["samples"] > 2 * bench_longrun.BOUNDED_SIZES["spill_samples"], r
        assert r["peak_save_mb"] - r["base_mb"] <= bench_longrun.BOUND_MB, r
        assert r["heap_growth_mb"] <= bench_longrun.BOUNDED_HEAP_MB, r
    heap = [r["heap_growth_mb"] for r in rows]
    assert math.isclose(heap[0], heap[1], abs_tol=bench_longrun.BOUNDED_FLAT_MB), heap
    growth = [r["peak_save_mb"] - r["base_mb"] for r in rows]
    assert math.isclose(growth[0], growth[1], abs_tol=10.0), growth


def _default_sigint() -> None:
    """In the child: Ctrl-C as a terminal delivers it. A test runner started in the
    background (``cmd &``) runs with SIGINT ignored, which its children would inherit."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_sigint_to_pe_mujoco_run_keeps_what_was_computed(tmp_path):
    """A real Ctrl-C (SIGINT) to ``pe-mujoco run`` once its logs stream (~15 s): exit 130,
    trajectory.npz and summary.json with status interrupted, the log folder removed."""
    out = tmp_path / "o"
    repo = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": repo, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "pe_mujoco.cli.main", "run", "evasion-case1", "--model", "mujoco",
         "--set", "t_final=5000", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        preexec_fn=_default_sigint,
    )  # fmt: skip
    rho = out / ".trajectory-log" / "rho.f64"
    deadline = time.time() + 180
    while time.time() < deadline and not (rho.exists() and rho.stat().st_size > 0):
        time.sleep(0.2)
    assert rho.exists(), "the run never streamed its first chunk"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    tr = Trajectory.load(out / "trajectory.npz")
    assert tr.status == rules.INTERRUPTED and len(tr.t) >= mujoco_sim.LOG_CHUNK
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert f"the {len(tr.t):,} samples computed are in" in err
    assert not (out / ".trajectory-log").exists()
