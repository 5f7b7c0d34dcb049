"""Unicycle commands to differential-drive wheel speeds, with saturation and rate limits.

The paper's laws command a unicycle (v, omega); a differential-drive robot realizes it
with two wheel speeds. This module is the map between the two and the actuator limits.

State (:class:`SpeedLimiter`, :class:`WheelCommandMapper`): the previous two outputs of
each rate limiter, v in m/s and omega in rad/s.

Inputs: forward speed v (m/s) and turn rate omega (rad/s, counter-clockwise positive), the
control period dt (s).

Outputs: left and right wheel angular speeds w_left, w_right (rad/s, positive rolls the
robot forward) and the unicycle command they realize.

Parameters: wheel radius r (m) and track b (m, distance between the wheel contact points)
in :class:`WheelGeometry`; wheel-speed limit w_max (rad/s); per-axis velocity,
acceleration and jerk limits in :class:`AxisLimits`.

Kinematics (rolling without slip)::

    w_left  = (v - omega b / 2) / r        v     = r (w_right + w_left) / 2
    w_right = (v + omega b / 2) / r        omega = r (w_right - w_left) / b

Pipeline of :class:`WheelCommandMapper`: rate-limit v and omega (like ROS 2
``diff_drive_controller``), inverse kinematics, then wheel-speed saturation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

#: Wheel saturation policies accepted by :func:`saturate_wheels`.
SATURATION_POLICIES: tuple[str, ...] = ("clip", "scale", "steer-first")


def _as_float(value) -> float:
    """float(value), or NaN when it is not a real number (so range checks fail)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _check_positive(owner: str, name: str, value: float, unit: str) -> None:
    x = _as_float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{owner}.{name} must be in (0, inf) {unit}, got {value!r}")


@dataclass(frozen=True)
class WheelGeometry:
    """Differential-drive geometry.

    Attributes:
        radius: wheel radius r (m), > 0.
        track: distance b between the two wheels' contact points (m), > 0.
    """

    radius: float
    track: float

    def __post_init__(self) -> None:
        _check_positive("WheelGeometry", "radius", self.radius, "m")
        _check_positive("WheelGeometry", "track", self.track, "m")


def unicycle_to_wheels(v, omega, geom: WheelGeometry):
    """Wheel speeds (w_left, w_right) in rad/s for v (m/s) and omega (rad/s).

    Works elementwise on floats or numpy arrays.
    """
    half = 0.5 * geom.track * omega
    return (v - half) / geom.radius, (v + half) / geom.radius


def wheels_to_unicycle(w_left, w_right, geom: WheelGeometry):
    """Unicycle command (v m/s, omega rad/s) of wheel speeds w_left, w_right (rad/s).

    Works elementwise on floats or numpy arrays.
    """
    r = geom.radius
    return 0.5 * r * (w_right + w_left), r * (w_right - w_left) / geom.track


def _check_policy(policy: str) -> None:
    if policy not in SATURATION_POLICIES:
        raise ValueError(f"policy must be one of {SATURATION_POLICIES}, got {policy!r}")


def _check_w_max(w_max: float) -> None:
    if not _as_float(w_max) > 0.0:  # inf is allowed: no saturation
        raise ValueError(f"w_max must be in (0, inf] rad/s, got {w_max!r}")


def _saturate(wl: float, wr: float, w_max: float, policy: str) -> tuple[float, float, bool]:
    """:func:`saturate_wheels` without argument checks (hot loop)."""
    if abs(wl) <= w_max and abs(wr) <= w_max:
        return wl, wr, False
    if policy == "clip":
        return max(-w_max, min(w_max, wl)), max(-w_max, min(w_max, wr)), True
    if policy == "steer-first":
        half_diff = 0.5 * (wr - wl)
        room = w_max - abs(half_diff)
        if room >= 0.0:
            mean = max(-room, min(room, 0.5 * (wr + wl)))
            # The outer clamps only absorb rounding (one ulp past the limit).
            wl = max(-w_max, min(w_max, mean - half_diff))
            wr = max(-w_max, min(w_max, mean + half_diff))
            return wl, wr, True
        # |w_right - w_left| > 2 w_max: no forward speed can keep omega; scale instead.
    # "scale": the larger wheel lands on the limit exactly, the other keeps the ratio.
    if abs(wl) >= abs(wr):
        return math.copysign(w_max, wl), max(-w_max, min(w_max, wr * (w_max / abs(wl)))), True
    return max(-w_max, min(w_max, wl * (w_max / abs(wr)))), math.copysign(w_max, wr), True


def saturate_wheels(
    w_left: float, w_right: float, w_max: float, policy: str = "scale"
) -> tuple[float, float, bool]:
    """Bring both wheel speeds (rad/s) within [-w_max, w_max] (rad/s).

    Returns ``(w_left, w_right, saturated)``; inputs already within the limit come back
    unchanged with ``saturated=False``. Scalars only (this runs in the control loop).

    Policies, each a different trade-off between speed v and turn rate omega:

    - ``"clip"``: clip each wheel on its own. Keeps as much of each wheel as allowed, but
      changes the curvature omega / v, so the robot turns more or less than asked (a
      fast turn can lose most of its turn rate).
    - ``"scale"``: multiply both wheels by the same factor so the larger one is at the
      limit. Keeps the curvature (the path's shape and the heading law's turn direction),
      loses speed in v and omega alike.
    - ``"steer-first"``: keep omega (the wheel-speed difference) and give up v by shifting
      both wheels by the same amount toward zero mean. The heading loop, which the
      paper's laws rely on, sees its command exactly; the range dynamics see less speed.
      If the difference alone exceeds 2 w_max no v can keep omega and it falls back to
      ``"scale"``; the result is discontinuous there (at |w_right - w_left| = 2 w_max
      it gives v = 0 and full omega, just beyond it the scaled v and less omega).
    """
    _check_policy(policy)
    _check_w_max(w_max)
    wl, wr = float(w_left), float(w_right)
    if not (math.isfinite(wl) and math.isfinite(wr)):
        raise ValueError(f"w_left and w_right must be finite, got {w_left!r}, {w_right!r}")
    return _saturate(wl, wr, float(w_max), policy)


def saturate_unicycle(
    v: float, omega: float, geom: WheelGeometry, w_max: float, policy: str = "scale"
) -> tuple[float, float, bool]:
    """The unicycle command (v m/s, omega rad/s) a differential drive with wheel-speed limit
    ``w_max`` (rad/s) realises in steady state for the command (v, omega): inverse
    kinematics with ``geom``, :func:`saturate_wheels` with ``policy``, forward kinematics.
    Returns ``(v, omega, saturated)``; a command both wheels reach comes back unchanged.

    The one rule for "what the saturated robot does": the MuJoCo wheel layer's start state
    and the kinematic engine's wheel-limited unicycle both call it."""
    v, omega = float(v), float(omega)
    wl, wr = unicycle_to_wheels(v, omega, geom)
    wl, wr, saturated = _saturate(wl, wr, float(w_max), policy)
    if not saturated:
        return v, omega, False
    v_s, w_s = wheels_to_unicycle(wl, wr, geom)
    return float(v_s), float(w_s), True


def _resolve(owner: str, name: str, lo: float | None, hi: float | None, unit: str):
    """(min, max) with None -> unlimited and min defaulting to -max; validated."""
    for label, val in ((f"min_{name}", lo), (f"max_{name}", hi)):
        if val is not None and math.isnan(_as_float(val)):
            raise ValueError(f"{owner}.{label} must be a number in {unit} or None, got {val!r}")
    hi_f = math.inf if hi is None else float(hi)
    lo_f = (-hi_f) if lo is None else float(lo)
    if lo_f > hi_f:
        raise ValueError(
            f"{owner}.min_{name} ({lo_f}) must be <= {owner}.max_{name} ({hi_f}) {unit}"
        )
    return lo_f, hi_f


@dataclass(frozen=True)
class AxisLimits:
    """Rate limits of one command axis (v or omega), as in ROS 2 ``diff_drive_controller``.

    None means unlimited on that side; each ``min_*`` defaults to ``-max_*``. Units for the
    linear axis: m/s, m/s^2, m/s^3; for the angular axis: rad/s, rad/s^2, rad/s^3.
    Acceleration and jerk bounds must satisfy min <= 0 <= max (a limiter must be able to
    hold a constant value); velocity bounds need min <= max.

    Attributes:
        max_velocity: upper bound on the value.
        min_velocity: lower bound on the value (default ``-max_velocity``).
        max_acceleration: upper bound on the first derivative.
        min_acceleration: lower bound on the first derivative (default ``-max_acceleration``).
        max_jerk: upper bound on the second derivative.
        min_jerk: lower bound on the second derivative (default ``-max_jerk``).
    """

    max_velocity: float | None = None
    min_velocity: float | None = None
    max_acceleration: float | None = None
    min_acceleration: float | None = None
    max_jerk: float | None = None
    min_jerk: float | None = None

    def __post_init__(self) -> None:
        self.bounds()

    def bounds(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """((v_min, v_max), (a_min, a_max), (j_min, j_max)) with +-inf where unlimited."""
        owner = "AxisLimits"
        vel = _resolve(owner, "velocity", self.min_velocity, self.max_velocity, "(m or rad)/s")
        acc = _resolve(
            owner, "acceleration", self.min_acceleration, self.max_acceleration, "(m or rad)/s^2"
        )
        jerk = _resolve(owner, "jerk", self.min_jerk, self.max_jerk, "(m or rad)/s^3")
        for name, (lo, hi) in (("acceleration", acc), ("jerk", jerk)):
            if lo > 0.0:
                raise ValueError(f"{owner}.min_{name} must be <= 0, got {lo}")
            if hi < 0.0:
                raise ValueError(f"{owner}.max_{name} must be >= 0, got {hi}")
        return vel, acc, jerk


class SpeedLimiter:
    """Velocity, acceleration and jerk limiter of one axis, after ROS 2's.

    Mirrors ``control_toolbox::RateLimiter::limit`` (which ``diff_drive_controller``'s
    ``SpeedLimiter`` forwards to since ROS 2 Jazzy), applied to the new target ``x`` with
    the previous two outputs ``x0`` (last) and ``x1`` (the one before), in this order:

    1. jerk: the change of the per-step increment, (x - x0) - (x0 - x1), is clamped to
       [min_jerk, max_jerk] dt^2, but only when it has the sign of the increment x - x0
       (speeding up or reverse speeding up; control_toolbox issue #240: limiting the
       slow-down too makes closed loops oscillate);
    2. acceleration: x - x0 is clamped to [min_acceleration, max_acceleration] dt;
    3. velocity: x is clamped to [min_velocity, max_velocity].

    The last step wins, so the velocity bound always holds, the acceleration bound holds
    unless the velocity clamp moved the value, and the jerk bound holds while speeding up.
    (The pre-Jazzy ``speed_limiter.cpp`` used 2 dt^2 and limited jerk in both directions.)
    The output becomes the new x0. dt is taken as constant between calls.
    """

    def __init__(self, limits: AxisLimits | None = None) -> None:
        self.limits = AxisLimits() if limits is None else limits
        (self._v_lo, self._v_hi), (self._a_lo, self._a_hi), (self._j_lo, self._j_hi) = (
            self.limits.bounds()
        )
        self._has_jerk = math.isfinite(self._j_lo) or math.isfinite(self._j_hi)
        self._x0 = 0.0
        self._x1 = 0.0

    @property
    def last(self) -> float:
        """The last output (unit of the axis)."""
        return self._x0

    @property
    def unlimited(self) -> bool:
        """True when no bound is finite: :meth:`limit` is then the identity."""
        bounds = (self._v_lo, self._v_hi, self._a_lo, self._a_hi, self._j_lo, self._j_hi)
        return not any(math.isfinite(b) for b in bounds)

    def reset(self, value: float = 0.0, previous: float | None = None) -> None:
        """Set the last output to ``value`` and the one before to ``previous``.

        ``previous=None`` means ``value`` (steady state: zero acceleration).
        """
        self._x0 = float(value)
        self._x1 = self._x0 if previous is None else float(previous)

    def replace_last(self, value: float) -> None:
        """Overwrite the last output, e.g. by what a downstream saturation applied."""
        self._x0 = float(value)

    def limit(self, value: float, dt: float) -> float:
        """The limited value of target ``value`` after a step of ``dt`` (s); updates state."""
        if not dt > 0.0:
            raise ValueError(f"dt must be in (0, inf) s, got {dt!r}")
        x0 = self._x0
        x = rate_limit(float(value), x0, self._x1, self._has_jerk, self._v_lo, self._v_hi,
                       self._a_lo, self._a_hi, self._j_lo, self._j_hi, dt)  # fmt: skip
        self._x1 = x0
        self._x0 = x
        return x


def rate_limit(
    x: float, x0: float, x1: float, has_jerk: bool, v_lo: float, v_hi: float, a_lo: float,
    a_hi: float, j_lo: float, j_hi: float, dt: float,
) -> float:  # fmt: skip
    """:meth:`SpeedLimiter.limit` on plain floats: target ``x``, the previous two outputs
    ``x0`` (last) and ``x1``, the bounds (v: value, a: first, j: second derivative; +-inf
    where unlimited; jerk applied only when ``has_jerk``) and the step ``dt`` (s); returns
    the limited value (the caller shifts it into x0). The engines' compiled control step
    compiles this very function."""
    if has_jerk:
        dx0 = x0 - x1
        dda = (x - x0) - dx0
        if dda * (x - x0) > 0.0:
            dt2 = dt * dt
            lo, hi = j_lo * dt2, j_hi * dt2
            if dda > hi:
                x = x0 + dx0 + hi
            elif dda < lo:
                x = x0 + dx0 + lo
    dx = x - x0
    lo, hi = a_lo * dt, a_hi * dt
    if dx > hi:
        x = x0 + hi
    elif dx < lo:
        x = x0 + lo
    if x > v_hi:
        x = v_hi
    elif x < v_lo:
        x = v_lo
    return x


class WheelCommand(NamedTuple):
    """One control step's output.

    Attributes:
        w_left: left wheel speed command (rad/s).
        w_right: right wheel speed command (rad/s).
        v_applied: forward speed the wheel commands realize (m/s).
        omega_applied: turn rate the wheel commands realize (rad/s).
        saturated: True when the wheel-speed limit changed the wheel commands.
        rate_limited: True when a rate limiter changed v or omega.
    """

    w_left: float
    w_right: float
    v_applied: float
    omega_applied: float
    saturated: bool
    rate_limited: bool


class WheelCommandMapper:
    """Unicycle command (v m/s, omega rad/s) to wheel speed commands (rad/s).

    Each call: rate-limit v and omega (:class:`SpeedLimiter`, limits ``linear`` in m/s...
    and ``angular`` in rad/s...), inverse kinematics, then saturate the wheels to
    ``w_max`` (rad/s, None = no limit) with ``policy`` (see :func:`saturate_wheels`).

    When saturation changes the command, the limiters' last outputs are replaced by the
    applied (v, omega) (anti-windup), so the rate limits hold for what the robot is
    actually told and no unapplied command accumulates in the limiters' state.

    Starts at rest (v = omega = 0) unless :meth:`reset` says otherwise.
    """

    def __init__(
        self,
        geom: WheelGeometry,
        w_max: float | None = None,
        policy: str = "scale",
        linear: AxisLimits | None = None,
        angular: AxisLimits | None = None,
    ) -> None:
        _check_policy(policy)
        if w_max is not None:
            _check_w_max(w_max)
        self.geom = geom
        self.w_max = w_max
        self.policy = policy
        self.linear = SpeedLimiter(AxisLimits() if linear is None else linear)
        self.angular = SpeedLimiter(AxisLimits() if angular is None else angular)
        self._r = float(geom.radius)
        self._inv_r = 1.0 / geom.radius
        self._half_track = 0.5 * geom.track
        self._w_max = math.inf if w_max is None else float(w_max)
        # Without any rate limit the limiters are the identity: skip them in the hot loop.
        self._unlimited = self.linear.unlimited and self.angular.unlimited

    def reset(self, v0: float = 0.0, omega0: float = 0.0) -> None:
        """Start from a steady command v0 (m/s), omega0 (rad/s), e.g. a robot at speed."""
        self.linear.reset(v0)
        self.angular.reset(omega0)

    def __call__(self, v: float, omega: float, dt: float) -> WheelCommand:
        """Wheel commands for target v (m/s), omega (rad/s) after a step of dt (s)."""
        if not (math.isfinite(v) and math.isfinite(omega)):
            raise ValueError(f"v and omega must be finite, got v={v!r}, omega={omega!r}")
        if self._unlimited:
            if not dt > 0.0:
                raise ValueError(f"dt must be in (0, inf) s, got {dt!r}")
            v_lim, om_lim, rate_limited = v, omega, False
        else:
            v_lim = self.linear.limit(v, dt)
            om_lim = self.angular.limit(omega, dt)
            rate_limited = v_lim != v or om_lim != omega
        half = self._half_track * om_lim
        wl = (v_lim - half) * self._inv_r
        wr = (v_lim + half) * self._inv_r
        wl, wr, saturated = _saturate(wl, wr, self._w_max, self.policy)
        if saturated:
            v_lim = 0.5 * self._r * (wr + wl)
            om_lim = self._r * (wr - wl) / (2.0 * self._half_track)
            self.linear.replace_last(v_lim)
            self.angular.replace_last(om_lim)
        return WheelCommand(wl, wr, v_lim, om_lim, saturated, rate_limited)
