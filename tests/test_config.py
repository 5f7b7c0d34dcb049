"""MujocoConfig: parsed and validated once, into Scenario.mujoco; the capture-radius floor."""

from __future__ import annotations

import pytest

from pe_mujoco.spec.config import MujocoConfig, capture_radius, effective_scenario
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.scenarios import ScenarioError, get_scenario


def test_mujoco_config_from_dict():
    cfg = MujocoConfig.from_dict(
        {"control_rate_hz": 50, "low_friction_patches": [[0, 0, 1, 1, 0.1]]}
    )
    assert cfg.substeps() == 10
    assert cfg.low_friction_patches[0].friction == 0.1
    with pytest.raises(UserError, match="unknown mujoco keys"):
        MujocoConfig.from_dict({"bogus": 1})
    with pytest.raises(UserError, match="saturation_policy"):
        MujocoConfig(saturation_policy="nope")
    with pytest.raises(UserError, match="whole multiple"):
        MujocoConfig(control_rate_hz=300.0)
    with pytest.raises(UserError, match="low_friction_patches"):
        MujocoConfig.from_dict({"low_friction_patches": [[0, 0, 1]]})


def test_scenario_mujoco_is_a_typed_config():
    s = get_scenario("pursuit-case2", {"mujoco.floor_friction": 0.3, "mujoco.latency_steps": 2})
    assert isinstance(s.mujoco, MujocoConfig)
    assert s.mujoco.floor_friction == 0.3 and s.mujoco.latency_steps == 2
    assert s.to_dict()["mujoco"] == {"floor_friction": 0.3, "pass_through": True,
                                     "latency_steps": 2}  # fmt: skip
    assert hash(s) == hash(get_scenario("pursuit-case2", {"mujoco.floor_friction": 0.3,
                                                          "mujoco.latency_steps": 2}))  # fmt: skip
    with pytest.raises(ScenarioError, match="mujoco.floor_friction"):
        get_scenario("pursuit-case2", {"mujoco.floor_friction": -1})


def test_capture_radius_floor_in_one_place():
    s = get_scenario("pursuit-case1")
    assert s.capture_radius == 0.01
    assert capture_radius(s) == pytest.approx(0.1)
    assert effective_scenario(s).capture_radius == pytest.approx(0.1)
    low = get_scenario("pursuit-case1", {"mujoco.min_capture_radius": 0.05})
    assert effective_scenario(low).capture_radius == pytest.approx(0.05)
    big = get_scenario("pursuit-case1", {"capture_radius": 0.3})
    assert effective_scenario(big) is big
