"""dm_control environment contract, determinism, wheel-layer round trip, episode loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.angles import PolarTracker
from controllers.wheels import wheels_to_unicycle
from pe_mujoco.compare import compare
from pe_mujoco.mujoco_sim import physical_summary, simulate_mujoco
from pe_mujoco.scenarios import get_scenario
from pe_mujoco.tasks import EvasionTask, PursuitTask, law_policy, load
from pe_mujoco.wheel_layer import WheelLayer, WheelLayerConfig

SHORT = {"t_final": 1.0, "capture_radius": 0.1, "mujoco.pass_through": True}


@pytest.mark.parametrize("name", ["pursuit-case1", "evasion-case1"])
def test_environment_contract(name):
    env = load(name, overrides=SHORT)
    assert isinstance(env.task, PursuitTask if name.startswith("pursuit") else EvasionTask)
    spec = env.action_spec()
    assert spec.shape == (2,)
    assert np.all(spec.minimum < spec.maximum)
    obs_spec = env.observation_spec()
    ts = env.reset()
    assert ts.first()
    assert set(ts.observation) == set(obs_spec)
    for key, value in ts.observation.items():
        assert value.shape == obs_spec[key].shape, key
    policy = law_policy(env)
    prev = None
    n = 0
    while not ts.last():
        action = policy(ts)
        assert np.all(action >= spec.minimum) and np.all(action <= spec.maximum)
        ts = env.step(action)
        n += 1
        for key, value in ts.observation.items():
            assert np.all(np.isfinite(value)), key
        assert np.isfinite(ts.reward)
        if prev is not None:  # observations are fresh arrays, not views of one buffer
            for key in ts.observation:
                assert ts.observation[key] is not prev[key]
        prev = ts.observation
    assert n == pytest.approx(100, abs=1)  # 1 s at 100 Hz
    # random actions within bounds are accepted
    ts = env.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):
        ts = env.step(rng.uniform(spec.minimum, spec.maximum))
        assert np.all(np.isfinite(ts.observation["polar_errors"]))


def test_environment_same_seed_same_run():
    runs = []
    for _ in range(2):
        env = load("pursuit-case2", overrides=SHORT, seed=3)
        policy = law_policy(env)
        ts = env.reset()
        poses = []
        while not ts.last():
            ts = env.step(policy(ts))
            poses.append(ts.observation["pursuer_pose"].copy())
        runs.append(np.array(poses))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_simulate_mujoco_is_deterministic_and_fills_extra():
    sc = get_scenario("evasion-case2", SHORT)
    a, b = simulate_mujoco(sc, seed=0), simulate_mujoco(sc, seed=0)
    np.testing.assert_array_equal(a.pursuer_pose, b.pursuer_pose)
    np.testing.assert_array_equal(a.evader_pose, b.evader_pose)
    for key in (
        "pursuer_wheel_speed_rad_s",
        "evader_wheel_torque_nm",
        "pursuer_saturated",
        "evader_lateral_slip_m_s",
    ):
        assert a.extra[key].shape[0] == len(a.t)
    summary = physical_summary(a)
    assert set(summary) >= {"peak_lateral_slip_m_s", "saturated_fraction", "peak_wheel_torque_nm"}
    assert summary["saturated_fraction"] == 0.0
    c = compare(a, b)
    assert c["pursuer_path_max_m"] == 0.0 and c["min_range_diff_m"] == 0.0


def test_wheel_layer_ik_round_trip():
    layer = WheelLayer(WheelLayerConfig(control_dt=0.01))
    for v, w in [(1.0, 0.0), (1.7, 2.0), (0.5, -1.5), (1.2, 0.3)]:
        cmd = layer(v, w)
        assert not cmd.saturated
        v2, w2 = wheels_to_unicycle(cmd.w_left, cmd.w_right, layer.geometry)
        assert v2 == pytest.approx(v, abs=1e-12) and w2 == pytest.approx(w, abs=1e-12)


def test_wheel_layer_saturates_and_compensates_hold():
    layer = WheelLayer(WheelLayerConfig(control_dt=0.01, w_max=10.0, policy="scale"))
    cmd = layer(2.0, 0.0)
    assert cmd.saturated and max(abs(cmd.w_left), abs(cmd.w_right)) == pytest.approx(10.0)
    comp = WheelLayer(WheelLayerConfig(control_dt=0.01, hold_compensation=True))
    comp.reset(1.0, 0.0)
    out = comp(1.0, 0.2)  # holds u + (u - u_prev)/2
    assert out.omega_applied == pytest.approx(0.3)


def test_polar_tracker_update_matches_wrap_and_unwrap():
    """The hot-loop form (plain floats) equals eq. (2) wrapped, then numpy-unwrapped."""
    from controllers.angles import polar_errors_wrapped

    rng = np.random.default_rng(1)
    tracker = PolarTracker()
    p = np.array([0.0, 0.0, math.pi / 2])
    e = np.array([15.0, 0.0, 0.0])
    got, P, E = [], [], []
    for _ in range(500):
        p += rng.normal(0, 0.05, 3)
        e += rng.normal(0, 0.05, 3)
        P.append(p.copy())
        E.append(e.copy())
        got.append(tracker.update(*p, *e))
    rho, d, g = polar_errors_wrapped(np.array(P), np.array(E))
    got = np.array(got)
    assert got[:, 0] == pytest.approx(rho, abs=1e-12)
    assert got[:, 1] == pytest.approx(np.unwrap(d), abs=1e-9)
    assert got[:, 2] == pytest.approx(np.unwrap(g), abs=1e-9)


def test_bench_smoke(capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "experiments" / "bench.py"
    spec = importlib.util.spec_from_file_location("pe_bench", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.main(["--smoke"])
    assert out["ratio"] > 0.0
    assert "ratio" in capsys.readouterr().out
