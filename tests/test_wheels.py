"""Wheel kinematics, saturation policies and ROS 2-style rate limits (controllers/wheels.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.wheels import (
    SATURATION_POLICIES,
    AxisLimits,
    SpeedLimiter,
    WheelCommandMapper,
    WheelGeometry,
    saturate_wheels,
    unicycle_to_wheels,
    wheels_to_unicycle,
)

GEOM = WheelGeometry(radius=0.05, track=0.3)
W_MAX = 20.0  # rad/s
DT = 0.01  # s, the 100 Hz control period

speeds = st.floats(-5.0, 5.0, allow_nan=False)
wheel = st.floats(-100.0, 100.0, allow_nan=False)
geoms = st.builds(
    WheelGeometry,
    radius=st.floats(0.01, 0.5),
    track=st.floats(0.05, 2.0),
)


# --- kinematics -------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(v=speeds, omega=speeds, geom=geoms)
def test_ik_round_trip(v: float, omega: float, geom: WheelGeometry) -> None:
    wl, wr = unicycle_to_wheels(v, omega, geom)
    v2, om2 = wheels_to_unicycle(wl, wr, geom)
    assert v2 == pytest.approx(v, abs=1e-9)
    assert om2 == pytest.approx(omega, abs=1e-9)


def test_pure_rotation_closed_form() -> None:
    wl, wr = unicycle_to_wheels(0.0, 2.0, GEOM)
    # Each wheel travels on a circle of radius b/2 at omega: |w| = omega b / (2 r).
    assert wr == pytest.approx(2.0 * 0.15 / 0.05)
    assert wl == pytest.approx(-wr)


def test_straight_line_closed_form() -> None:
    wl, wr = unicycle_to_wheels(0.5, 0.0, GEOM)
    assert wl == wr == pytest.approx(0.5 / 0.05)


def test_kinematics_on_arrays() -> None:
    v = np.array([0.0, 0.5, -0.2])
    om = np.array([1.0, 0.0, 0.3])
    wl, wr = unicycle_to_wheels(v, om, GEOM)
    assert wl.shape == wr.shape == (3,)
    v2, om2 = wheels_to_unicycle(wl, wr, GEOM)
    np.testing.assert_allclose(v2, v, atol=1e-12)
    np.testing.assert_allclose(om2, om, atol=1e-12)


# --- saturation -------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(wl=wheel, wr=wheel)
def test_clip_bounds_each_wheel(wl: float, wr: float) -> None:
    l2, r2, sat = saturate_wheels(wl, wr, W_MAX, "clip")
    assert abs(l2) <= W_MAX and abs(r2) <= W_MAX
    assert sat == (abs(wl) > W_MAX or abs(wr) > W_MAX)


@settings(max_examples=200, deadline=None)
@given(wl=wheel, wr=wheel)
def test_scale_keeps_curvature_and_hits_limit(wl: float, wr: float) -> None:
    l2, r2, sat = saturate_wheels(wl, wr, W_MAX, "scale")
    assert max(abs(l2), abs(r2)) <= W_MAX
    if sat:
        assert max(abs(l2), abs(r2)) == W_MAX
        # Same direction in the (w_left, w_right) plane: the cross product vanishes,
        # so omega / v (the curvature) is kept, and the factor is positive.
        assert l2 * wr - r2 * wl == pytest.approx(0.0, abs=1e-9 * W_MAX * 100.0)
        assert l2 * wl + r2 * wr > 0.0


@settings(max_examples=200, deadline=None)
@given(wl=wheel, wr=wheel)
def test_steer_first_keeps_omega_when_feasible(wl: float, wr: float) -> None:
    l2, r2, sat = saturate_wheels(wl, wr, W_MAX, "steer-first")
    assert max(abs(l2), abs(r2)) <= W_MAX
    if abs(wr - wl) <= 2.0 * W_MAX:
        assert r2 - l2 == pytest.approx(wr - wl, abs=1e-9)
        # Gives up speed only: |v| does not grow and keeps its sign.
        assert abs(l2 + r2) <= abs(wl + wr) + 1e-9
        assert (l2 + r2) * (wl + wr) >= 0.0
    else:  # falls back to scaling
        assert (l2, r2, sat) == saturate_wheels(wl, wr, W_MAX, "scale")


def test_steer_first_closed_form() -> None:
    # v = r * 15, omega = r * 10 / b: wheels 10 and 20 at w_max 12 -> shifted to 2 and 12.
    l2, r2, sat = saturate_wheels(10.0, 20.0, 12.0, "steer-first")
    assert (l2, r2, sat) == pytest.approx((2.0, 12.0, True))


@pytest.mark.parametrize("policy", SATURATION_POLICIES)
def test_unchanged_under_limit(policy: str) -> None:
    assert saturate_wheels(3.0, -19.5, W_MAX, policy) == (3.0, -19.5, False)
    assert saturate_wheels(W_MAX, -W_MAX, W_MAX, policy) == (W_MAX, -W_MAX, False)


def test_unknown_policy_lists_allowed() -> None:
    with pytest.raises(ValueError, match="steer-first"):
        saturate_wheels(1.0, 1.0, W_MAX, "squash")
    with pytest.raises(ValueError, match="policy"):
        WheelCommandMapper(GEOM, W_MAX, policy="squash")


# --- rate limiter -----------------------------------------------------------------------


def _step_response(limits: AxisLimits, target: float, steps: int) -> np.ndarray:
    lim = SpeedLimiter(limits)
    return np.array([lim.limit(target, DT) for _ in range(steps)])


def test_limiter_velocity_bound() -> None:
    out = _step_response(AxisLimits(max_velocity=1.0), 3.0, 5)
    np.testing.assert_array_equal(out, 1.0)
    out = _step_response(AxisLimits(max_velocity=1.0, min_velocity=-0.5), -3.0, 5)
    np.testing.assert_array_equal(out, -0.5)


def test_limiter_acceleration_bound_and_convergence() -> None:
    out = _step_response(AxisLimits(max_acceleration=2.0), 1.0, 100)
    acc = np.diff(np.concatenate([[0.0], out])) / DT
    assert np.all(acc <= 2.0 + 1e-9)
    # Ramp at the limit, then hold the target: 1.0 m/s at 2 m/s^2 takes 0.5 s = 50 steps.
    assert out[0] == pytest.approx(2.0 * DT)
    assert out[49] == pytest.approx(1.0)
    np.testing.assert_array_equal(out[50:], 1.0)


def test_limiter_jerk_bound_and_convergence() -> None:
    limits = AxisLimits(max_velocity=1.0, max_acceleration=2.0, max_jerk=10.0)
    out = _step_response(limits, 5.0, 300)
    v = np.concatenate([[0.0, 0.0], out])
    acc = np.diff(v) / DT
    jerk = np.diff(acc) / DT
    assert np.all(np.abs(out) <= 1.0)
    assert np.all(np.abs(acc) <= 2.0 + 1e-9)
    # ROS 2 limits jerk while speeding up (jerk and acceleration of one sign).
    speeding_up = jerk * acc[1:] > 0.0
    assert np.all(jerk[speeding_up] <= 10.0 + 1e-6)
    # The acceleration builds at the jerk limit: 0.2 s to reach 2 m/s^2.
    assert acc[1] == pytest.approx(10.0 * DT)
    assert acc[20] == pytest.approx(2.0)
    np.testing.assert_array_equal(out[-50:], 1.0)


def test_limiter_unlimited_is_identity() -> None:
    lim = SpeedLimiter(AxisLimits())
    assert [lim.limit(x, DT) for x in (0.3, -7.0, 1e6)] == [0.3, -7.0, 1e6]


def test_limiter_reset_starts_at_speed() -> None:
    lim = SpeedLimiter(AxisLimits(max_acceleration=1.0, max_jerk=1.0))
    lim.reset(2.0)
    assert lim.limit(2.0, DT) == 2.0
    lim.reset(2.0, previous=1.99)  # accelerating at 1 m/s^2: may keep doing so
    assert lim.limit(3.0, DT) == pytest.approx(2.01)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"max_velocity": 1.0, "min_velocity": 2.0}, "min_velocity"),
        ({"max_acceleration": -1.0}, "acceleration"),
        ({"max_acceleration": 1.0, "min_acceleration": 0.5}, "min_acceleration"),
        ({"max_jerk": float("nan")}, "max_jerk"),
        ({"min_jerk": "fast"}, "min_jerk"),
    ],
)
def test_bad_axis_limits(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        AxisLimits(**kwargs)


def test_bad_dt() -> None:
    with pytest.raises(ValueError, match="dt"):
        SpeedLimiter().limit(1.0, 0.0)


# --- geometry and mapper ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("radius", "track", "field"),
    [(0.0, 0.3, "radius"), (-0.05, 0.3, "radius"), (0.05, 0.0, "track"), (0.05, math.inf, "track")],
)
def test_bad_geometry(radius: float, track: float, field: str) -> None:
    with pytest.raises(ValueError, match=rf"{field}.*\(0, inf\)"):
        WheelGeometry(radius, track)


def test_bad_w_max() -> None:
    with pytest.raises(ValueError, match="w_max"):
        saturate_wheels(1.0, 1.0, 0.0, "clip")
    with pytest.raises(ValueError, match="w_max"):
        WheelCommandMapper(GEOM, w_max=-1.0)


def test_mapper_plain_is_ik() -> None:
    cmd = WheelCommandMapper(GEOM)(0.5, 1.0, DT)
    assert (cmd.w_left, cmd.w_right) == pytest.approx(unicycle_to_wheels(0.5, 1.0, GEOM))
    assert (cmd.v_applied, cmd.omega_applied) == (0.5, 1.0)
    assert not cmd.saturated and not cmd.rate_limited


def test_mapper_saturates_and_reports_applied() -> None:
    mapper = WheelCommandMapper(GEOM, w_max=W_MAX, policy="steer-first")
    cmd = mapper(1.0, 4.0, DT)  # wheels 8 and 32 rad/s
    assert cmd.saturated and not cmd.rate_limited
    assert max(abs(cmd.w_left), abs(cmd.w_right)) == pytest.approx(W_MAX)
    assert cmd.omega_applied == pytest.approx(4.0)
    v, om = wheels_to_unicycle(cmd.w_left, cmd.w_right, GEOM)
    assert (cmd.v_applied, cmd.omega_applied) == pytest.approx((v, om))
    assert cmd.v_applied < 1.0


def test_mapper_rate_limits_then_reset_at_speed() -> None:
    lin = AxisLimits(max_velocity=1.0, max_acceleration=1.0)
    ang = AxisLimits(max_velocity=2.0, max_acceleration=4.0)
    mapper = WheelCommandMapper(GEOM, linear=lin, angular=ang)
    cmd = mapper(1.0, 3.0, DT)
    assert cmd.rate_limited
    assert (cmd.v_applied, cmd.omega_applied) == pytest.approx((0.01, 0.04))
    mapper.reset(v0=1.0, omega0=0.5)
    cmd = mapper(1.0, 0.5, DT)
    assert not cmd.rate_limited and cmd.v_applied == 1.0


def test_mapper_anti_windup() -> None:
    """After saturation the limiter restarts from the applied speed, not the asked one."""
    lin = AxisLimits(max_acceleration=1.0)
    mapper = WheelCommandMapper(GEOM, w_max=W_MAX, policy="scale", linear=lin)
    mapper.reset(v0=2.0)  # 40 rad/s on both wheels: saturates to 1 m/s
    cmd = mapper(2.0, 0.0, DT)
    assert cmd.saturated and cmd.v_applied == pytest.approx(1.0)
    assert mapper.linear.last == pytest.approx(1.0)


def test_mapper_rejects_nan() -> None:
    with pytest.raises(ValueError, match="omega"):
        WheelCommandMapper(GEOM)(1.0, math.nan, DT)
