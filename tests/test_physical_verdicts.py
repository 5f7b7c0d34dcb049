"""Honest verdicts on the physical robot (issue 17): a broken guarantee is either explained
by a failed model hypothesis (saturation, torque, tracking, grip, slip) or a counterexample;
verdicts are taken on the kinematic reference's dense output between the samples."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.theory.guarantees import guarantees_block, theorem_bounds

EXAMPLE = "experiments/examples/pursuit-theorem2-random.toml"
#: The example at small omega_M (k = 1 admissible) and a slower evader: the law's demand
#: stays inside the robot's envelope (no wheel saturates, no skid).
IN_ENVELOPE = {"omega_max": 0.05, "law.k": 1.0, "opponent.speed": 0.5}


def _block(sc, traj):
    return guarantees_block(sc, traj, theorem_bounds(sc))


def test_wheel_limited_unicycle_reproduces_the_saturation_break():
    """An ideal unicycle with the robot's 25 rad/s wheel limit breaks the gamma_tilde
    majorant of the example as MuJoCo does (-1.47 rad near 0.09 s), classed "assumption
    failed" with saturation from t = 0; without the limit every guarantee holds."""
    sc = get_scenario(EXAMPLE, {"t_final": 1.0, "kinematic.wheel_limit": True})
    g = _block(sc, simulate(sc))
    assert g["applies"] is True and g["assumptions_met"] is False
    v = g["verdicts"]["gamma_tilde_majorant"]
    assert v["holds"] is False and v["outcome"] == "assumption_failed"
    assert -1.6 < v["margin"] < -1.3 and 0.05 < v["worst_time"] < 0.15
    names = {a["name"]: a for a in v["failed_assumptions"]}
    assert names["pursuer_wheel_saturation"]["first_failed_time"] == 0.0
    assert names["pursuer_wheel_saturation"]["before_break"] is True
    assert g["counterexamples"] == []
    # the same scenario without the limit
    ideal = dataclasses.replace(sc, kinematic=dataclasses.replace(sc.kinematic, wheel_limit=False))
    gi = _block(ideal, simulate(ideal))
    assert gi["verdicts"]["gamma_tilde_majorant"]["outcome"] == "held"
    assert gi["assumptions_met"] is True


def test_in_envelope_case_every_guarantee_held_in_the_wheel_limited_model():
    sc = get_scenario(EXAMPLE, {**IN_ENVELOPE, "kinematic.wheel_limit": True, "t_final": 3.0})
    g = _block(sc, simulate(sc))
    assert g["assumptions_met"] is True, g["model_hypotheses"]
    assert set(g["outcomes"].values()) == {"held"}


@pytest.mark.slow
def test_mujoco_saturation_break_and_in_envelope_case(tmp_path):
    """MuJoCo: the example's gamma_tilde break is "assumption failed" (saturation before the
    break), matching the wheel-limited unicycle's margin; at small omega_M every guarantee
    holds, every model hypothesis holds, and the speed verdict is on the realised speed."""
    from pe_mujoco.engines.mujoco.serial import simulate_mujoco

    sc = get_scenario(EXAMPLE, {"t_final": 1.0})
    g = _block(sc, simulate_mujoco(sc))
    v = g["verdicts"]["gamma_tilde_majorant"]
    assert v["outcome"] == "assumption_failed"
    assert any(a["name"] == "pursuer_wheel_saturation" and a["before_break"]
               for a in v["failed_assumptions"])  # fmt: skip
    k = _block(*(lambda s: (s, simulate(s)))(get_scenario(
        EXAMPLE, {"t_final": 1.0, "kinematic.wheel_limit": True})))  # fmt: skip
    assert v["margin"] == pytest.approx(k["verdicts"]["gamma_tilde_majorant"]["margin"], abs=0.05)
    assert v["resolution_s"] == pytest.approx(0.01)
    # causes are what the robot did: no "lateral demand" of the unexecuted command
    effects = [e["effect"] for e in g["causes"]["gamma_tilde_majorant"]["effects"]]
    assert "pursuer saturated" in effects
    assert not any("lateral demand" in e for e in effects)

    sc = get_scenario(EXAMPLE, IN_ENVELOPE)
    traj = simulate_mujoco(sc)
    g = _block(sc, traj)
    assert traj.captured
    assert g["applies"] is True and g["assumptions_met"] is True, g["model_hypotheses"]
    assert set(g["outcomes"].values()) == {"held"} and len(g["outcomes"]) == 6
    assert "realised speed" in g["verdicts"]["speed_bounds"]["note"]


def test_dense_verdicts_locate_extremes_between_samples():
    """The example's max rho falls between two 0.01 s samples: the dense verdict's margin
    equals that of a 1e-5 s grid to 1e-6 m, the sampled one does not."""
    sc = get_scenario(EXAMPLE, {"t_final": 0.2})
    traj = simulate(sc)
    b = theorem_bounds(sc)
    g = _block(sc, traj)
    fine = simulate(dataclasses.replace(sc, sample_dt=1e-5))
    m_fine = b.max_range - float(np.max(fine.rho))
    v = g["verdicts"]["max_range"]
    assert v["resolution_s"] == 0.0
    assert v["margin"] == pytest.approx(m_fine, abs=1e-6)
    sampled = _block(sc, dataclasses.replace(traj, dense=None))["verdicts"]["max_range"]
    assert abs(sampled["margin"] - m_fine) > 1e-5  # the samples miss the extreme
    # the majorant rho_bar(t) and gamma_tilde majorant are ties at t = 0 by construction
    for name in ("range_majorant", "gamma_tilde_majorant"):
        assert g["verdicts"][name]["tight_at_start"] is True
    assert g["verdicts"]["max_range"]["tight_at_start"] is False
