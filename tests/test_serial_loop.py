"""The serial kernel's loop compiled (pe_mujoco.engines.mujoco.episode.compiled.serial_run:
the control step and MuJoCo's own mj_step called from numba, sample after sample) against
the per-sample loop it replaces (the same compiled step, then ``mj_step(m, d, nsub)`` from
Python), to the bit: every Trajectory series and the plausibility figures, with the tyre
acting on a slip patch and with latency and noise, across the logs' growth and spill, the
monitor's buffer and the opponent/noise windows; a Ctrl-C between two calls keeps the
samples completed, as the per-sample loop does."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from test_compiled import _assert_same_run

from pe_mujoco.engines.mujoco import serial
from pe_mujoco.engines.mujoco.episode import compiled, lane
from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook
from pe_mujoco.engines.mujoco.serial import Episode
from pe_mujoco.spec.scenarios import get_scenario

NOISY = {"mujoco.pose_noise_m": 0.02, "mujoco.heading_noise_rad": 0.01,
         "mujoco.latency_steps": 3}  # fmt: skip
#: robots starting at rest on a mu 0.02 patch around the agent: its wheels spin, the tyre acts
SLIPPY = {"mujoco.start_at_speed": False, "t_final": 3.0, "capture_radius": 0.1}
CASES = {
    "pursuit": get_scenario("pursuit-case2", {
        **SLIPPY, **NOISY, "evader.y": -3.0, "omega_max": 1.0,
        "mujoco.low_friction_patches": [[0.0, 0.0, 2.0, 2.0, 0.02]]}),
    "evasion": get_scenario("evasion-case1", {
        **SLIPPY, **NOISY, "mujoco.low_friction_patches": [[0.0, 8.0, 2.0, 2.0, 0.02]]}),
}  # fmt: skip


@pytest.fixture(autouse=True)
def _compiled_lane(monkeypatch):
    """The compiled lane (episode.lane would choose by the work this process had)."""
    monkeypatch.setenv(lane.ENV, "1")


class _Nop(EpisodeHook):
    """A caller's hook that observes nothing (it sends the run down the per-sample loop)."""

    def finish(self, n: int) -> dict:
        return {}


def _counted(monkeypatch) -> list:
    """Count serial_run's calls (Episode.run looks it up in compiled at each run)."""
    calls, f = [], compiled.serial_run

    def g(*a):
        calls.append(a[7])  # k
        return f(*a)

    monkeypatch.setattr(compiled, "serial_run", g)
    return calls


def _per_sample(monkeypatch) -> None:
    monkeypatch.setattr(compiled, "mj_step_address", lambda: (None, "test: no mj_step"))


@pytest.mark.parametrize("role", sorted(CASES))
def test_the_compiled_loop_is_the_per_sample_loop_to_the_bit(role, monkeypatch, capsys):
    sc = CASES[role]
    # windows of 100 samples and calls of at most 64 (the monitor's series handed over at
    # each return): the runs cross both kinds of boundary (a run of up to 10,000 samples
    # otherwise loads its tables once and returns every 1,000)
    monkeypatch.setattr(compiled, "serial_window", lambda n: 100)
    monkeypatch.setattr(compiled, "RUN_LIMIT", 64)
    calls = _counted(monkeypatch)
    a = Episode(sc, seed=5).run()
    assert len(calls) >= 5  # the compiled loop ran, across window and monitor boundaries
    assert a.meta["hooks"]["plausibility"]["peak_contact_slip_m_s"] > 0.1  # the tyre acted
    n = len(calls)
    b = Episode(sc, seed=5, hooks=[_Nop()]).run()  # a caller's hook: per sample
    compiled._NOTED.clear()
    _per_sample(monkeypatch)
    c = Episode(sc, seed=5).run()
    Episode(sc, seed=5).run()
    assert len(calls) == n
    assert capsys.readouterr().err.count("the serial loop calls mj_step from Python") == 1
    _assert_same_run(a, b, role)
    _assert_same_run(a, c, role)


@pytest.mark.parametrize("spill", [False, True], ids=["grown", "spilled"])
def test_logs_grown_or_spilled_mid_loop_are_the_per_sample_loops(spill, monkeypatch, tmp_path):
    """Logs of 37 rows (grown, or streamed to files past 50 samples): the compiled loop
    stops at every full chunk and goes on; the same Trajectory."""
    monkeypatch.setattr(serial, "LOG_CHUNK", 37)
    monkeypatch.setattr(serial, "SPILL_SAMPLES", 50)
    sc = CASES["pursuit"]
    runs = []
    for fast in (True, False):
        if not fast:
            _per_sample(monkeypatch)
        log_dir = tmp_path / f"logs{fast}" if spill else None
        runs.append(Episode(sc, seed=2, log_dir=log_dir).run())
    a, b = runs
    assert len(a.t) > 200 and (a.meta.get("log_dir") is not None) == spill
    _assert_same_run(a, b, spill)


def test_a_run_near_the_end_of_mujocos_arena_leaves_the_compiled_loop(monkeypatch, capsys):
    """Past ARENA_SHARE of MuJoCo's arena the run goes on in the per-sample loop, where the
    bindings turn a MuJoCo error into mujoco.FatalError (inside the compiled loop it would
    end the process): one note, the same run."""
    sc = CASES["pursuit"]
    a = Episode(sc, seed=1).run()
    calls = _counted(monkeypatch)
    monkeypatch.setattr(serial, "ARENA_SHARE", 0.0)
    compiled._NOTED.clear()
    b = Episode(sc, seed=1).run()
    Episode(sc, seed=1).run()
    assert calls == []
    assert capsys.readouterr().err.count("of MuJoCo's arena") == 1
    _assert_same_run(a, b, "arena")


def test_a_team_runs_the_compiled_loop_between_its_pursuers_meetings(monkeypatch):
    """Three pursuers, two of which converge behind the evader and touch: the compiled loop
    runs while no two pursuers are near and hands each near sample to Python (S_NEAR),
    whose hold reads the teammates' contacts every physics step; the same run, teammate
    contacts included, as the per-sample loop's."""
    from test_team_mujoco import MEET

    from pe_mujoco.spec.scenarios import scenario_from_dict

    meet3 = dict(MEET, pursuers=[*MEET["pursuers"], {"x": -3.0, "y": 0.0, "theta": 0.0}])
    sc = scenario_from_dict({**meet3, "mujoco": {"pose_noise_m": 0.01}})
    codes, f = [], compiled.serial_run

    def g(*a):
        out = f(*a)
        codes.append((out[0], out[1] - a[7]))  # (code, samples run)
        return out

    monkeypatch.setattr(compiled, "serial_run", g)
    a = Episode(sc, seed=4).run()
    near = [n for c, n in codes if c == compiled.S_NEAR]
    assert len(near) >= 3 and max(near) > 100, codes  # the loop ran 100 samples and more
    _per_sample(monkeypatch)
    b = Episode(sc, seed=4).run()
    _assert_same_run(a, b, "team")
    assert a.meta["teammate_contacts"] == b.meta["teammate_contacts"] != []
    np.testing.assert_array_equal(a.extra["team_rho"], b.extra["team_rho"])


def test_ctrl_c_between_calls_keeps_the_completed_samples(monkeypatch):
    """SIGINT mid-run (seen when a serial_run call returns: sent here just before the 4th
    call of 1,000 samples each, so the test does not race the clock): status interrupted,
    and the samples kept are the uninterrupted run's first ones, to the bit."""
    sc = get_scenario("evasion-case1", {"t_final": 150.0})  # 15,001 samples
    full = Episode(sc).run()
    real, calls = compiled.serial_run, []

    def serial_run(*args):
        calls.append(1)
        if len(calls) == 4:
            os.kill(os.getpid(), signal.SIGINT)  # Python raises it at its next bytecode
        return real(*args)

    monkeypatch.setattr(compiled, "serial_run", serial_run)
    # Python's own SIGINT handler for the test (an earlier test in the same process may
    # have left another one installed)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        cut = Episode(sc).run(interruptible=True)
    finally:
        signal.signal(signal.SIGINT, before)
    assert len(calls) == 4
    assert cut.status == "interrupted"
    n = len(cut.t)
    assert 0 < n < len(full.t)
    for key in ("t", "rho", "delta", "gamma", "cmd_evader", "pursuer_pose", "evader_pose"):
        assert np.array_equal(getattr(cut, key), getattr(full, key)[:n]), key
    for key, x in cut.extra.items():
        assert len(x) == n and np.array_equal(x, full.extra[key][:n], equal_nan=True), key
