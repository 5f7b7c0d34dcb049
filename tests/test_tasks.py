"""The dm_control composer environment: its contract and determinism (equivalence: test_episode)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHORT

from pe_mujoco.engines.mujoco.tasks import EvasionTask, PursuitTask, law_policy, load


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
