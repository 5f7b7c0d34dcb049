"""Starting at speed stays inside the robot's envelope: the start command is what the wheel
layer realises (pe_mujoco.engines.mujoco.wheel_layer.WheelLayer.steady_command)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.wheels import SATURATION_POLICIES, unicycle_to_wheels
from pe_mujoco.engines.mujoco.serial import Episode
from pe_mujoco.engines.mujoco.wheel_layer import WheelLayer, WheelLayerConfig
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.robots import robot
from pe_mujoco.spec.scenarios import get_scenario

R = robot()  # the default robot (pe_mujoco.spec.robots)


@pytest.mark.parametrize("policy", SATURATION_POLICIES)
def test_steady_command_is_within_the_wheel_limit_and_keeps_what_the_policy_keeps(policy):
    layer = WheelLayer(WheelLayerConfig(w_max=25.0, policy=policy))
    assert layer.steady_command(1.2, 0.7) == (1.2, 0.7)  # reachable: unchanged, exactly
    rng = np.random.default_rng(3)
    for v, w in zip(rng.uniform(-6, 6, 200), rng.uniform(-60, 60, 200), strict=True):
        vs, ws = layer.steady_command(v, w)
        wl, wr = unicycle_to_wheels(vs, ws, layer.geometry)
        assert max(abs(wl), abs(wr)) <= 25.0 * (1 + 1e-12)
        raw = unicycle_to_wheels(v, w, layer.geometry)
        if max(abs(raw[0]), abs(raw[1])) <= 25.0:
            assert (vs, ws) == (v, w)
        elif policy == "scale":  # the curvature is kept
            assert vs * w == pytest.approx(ws * v, rel=1e-9, abs=1e-12)
        elif policy == "steer-first" and abs(raw[1] - raw[0]) <= 2 * 25.0:
            assert ws == pytest.approx(w, rel=1e-12)  # the turn rate is kept


def _start_wheel_speeds(sc):
    ep = Episode(sc)
    ep.reset()
    d = ep.sp.data
    return np.abs(d.ctrl).max(), ep


def test_high_gain_start_at_speed_starts_inside_the_envelope_and_captures():
    """pursuit-case2 with k = 100: the law's t = 0 turn rate needs ~250 rad/s wheels; starting
    there diverged. From the saturated command it captures, like the start from rest."""
    sc = get_scenario("pursuit-case2", {"law.k": 100.0})
    w_max = R.wheel_speed_limit_rad_s
    peak, ep = _start_wheel_speeds(sc)
    assert peak <= w_max * (1 + 1e-9)
    tr = ep.run()
    at_rest = {"law.k": 100.0, "mujoco.start_at_speed": False}
    rest = Episode(get_scenario("pursuit-case2", at_rest)).run()
    assert tr.captured and rest.captured
    assert math.isclose(tr.capture_time, rest.capture_time, rel_tol=0.01)


def test_unsaturated_start_is_unchanged():
    """Where the law's start command is reachable (the paper's cases) nothing changes."""
    sc = get_scenario("pursuit-case1")
    ep = Episode(sc)
    ep.reset()
    rho, delta, gamma = sc.initial_errors
    v, w = sc.make_agent().command(0.0, rho, delta, gamma)
    assert ep.layers[C.PURSUER].steady_command(float(v), float(w)) == (float(v), float(w))
