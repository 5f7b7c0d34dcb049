"""MuJoCo runner edge cases: divergence, contact, the capture-radius floor."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pe_mujoco.cli.main import main
from pe_mujoco.engines.mujoco.serial import (
    Episode,
    build_physics,
    effective_scenario,
    mujoco_config,
    physical_summary,
    simulate_mujoco,
)
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.theory.compare import compare


def test_divergence_is_reported_not_a_capture():
    """An absurd servo makes MuJoCo reset the state (both robots at the origin, rho = 0):
    the run must end 'diverged', not 'captured'. MujocoConfig refuses such motors (upper
    bounds), so the compiled model is edited behind its back."""
    s = get_scenario("pursuit-case1", {"t_final": 3.0})
    cfg = mujoco_config(s)
    physics = build_physics(cfg)
    m = physics[1].model
    m.actuator_gainprm[:, 0] = 1e12
    m.actuator_biasprm[:, 2] = -1e12
    m.actuator_forcerange[:] = (-1e12, 1e12)
    tr = Episode(s, cfg, physics=physics).run()
    assert tr.status == "diverged"
    assert not tr.captured and tr.capture_time is None
    assert "mjWARN_BADQACC" in tr.meta["warnings"]


def test_contact_ends_pursuit_as_capture():
    s = get_scenario("pursuit-case1", {"mujoco.pass_through": False})
    tr = simulate_mujoco(s)
    assert tr.status == "contact" and tr.captured
    assert 0.25 < tr.rho[-1] < 0.6  # chassis boxes touch at 0.31-0.52 m


def test_capture_radius_floor_and_both_use_it(tmp_path):
    s = get_scenario("pursuit-case2")
    assert s.capture_radius == 0.01
    assert effective_scenario(s).capture_radius == pytest.approx(0.1)
    ov = get_scenario("pursuit-case2", {"mujoco.min_capture_radius": 0.05})
    assert effective_scenario(ov).capture_radius == pytest.approx(0.05)
    assert main(["run", "pursuit-case2", "--model", "both", "--out", str(tmp_path)]) == 0
    kin = json.loads((tmp_path / "kinematic" / "summary.json").read_text())
    phy = json.loads((tmp_path / "mujoco" / "summary.json").read_text())
    comp = json.loads((tmp_path / "comparison.json").read_text())
    assert kin["capture_radius"] == phy["capture_radius"] == pytest.approx(0.1)
    for key in ("peak_lateral_slip_m_s", "saturated_fraction", "peak_wheel_torque_nm"):
        assert key in phy
    assert abs(comp["capture_time_ratio"] - 1) < 0.01


def test_simulate_mujoco_is_deterministic_and_fills_extra(short):
    sc = short("evasion-case2")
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
