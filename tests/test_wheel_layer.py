"""The wheel layer (pe_mujoco.engines.mujoco.wheel_layer): IK round trip, saturation, hold
compensation."""

from __future__ import annotations

import pytest

from controllers.wheels import wheels_to_unicycle
from pe_mujoco.engines.mujoco.wheel_layer import WheelLayer, WheelLayerConfig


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
