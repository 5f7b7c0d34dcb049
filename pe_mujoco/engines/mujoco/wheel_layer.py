"""The robot-side layer between a unicycle law and the MuJoCo wheel servos.

At the control rate (default 100 Hz) a :class:`WheelLayer` takes the law's command
(v m/s, omega rad/s), applies the ROS 2 style velocity/acceleration/jerk limits, the inverse
kinematics with the *controller's nominal* wheel radius and track (which may differ from the
model's: calibration error), and the wheel-speed saturation policy, and returns wheel speed
set points (rad/s). The set points are written to the velocity actuators' ``ctrl`` and held
(zero-order hold) over the physics sub-steps until the next control step.

All of the mathematics is :class:`controllers.wheels.WheelCommandMapper`; this module only
fixes the control period and the nominal geometry. Units: m, s, rad, m/s, rad/s.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from controllers.wheels import (
    AxisLimits,
    WheelCommand,
    WheelCommandMapper,
    WheelGeometry,
    saturate_unicycle,
)
from pe_mujoco.spec.config import MujocoConfig
from pe_mujoco.spec.robots import robot


@dataclass(frozen=True)
class WheelLayerConfig:
    """Controller-side wheel parameters.

    Attributes:
        control_dt: control period (s), > 0.
        radius: nominal wheel radius the IK uses (m); the default robot's calibrated rolling
            radius by default (:func:`wheel_layer_config` gives a scenario's robot's).
        track: nominal track the IK uses (m).
        w_max: wheel speed limit (rad/s); None = no limit in the controller (the actuator's
            ctrlrange still clamps).
        policy: saturation policy, "clip", "scale" or "steer-first".
        linear: rate limits of v (m/s, m/s^2, m/s^3); None = unlimited.
        angular: rate limits of omega (rad/s, rad/s^2, rad/s^3); None = unlimited.
        hold_compensation: True: hold u_k + (u_k - u_{k-1}) / 2 instead of u_k, the linear
            extrapolation of the command to the middle of the hold interval. The held value
            is then the interval's mean of the continuous-time command up to O(dt^2), which
            removes the half-period delay of a plain zero-order hold (see models/README.md).
            It doubles the sampled law's instability radius near capture (c dt instead of
            c dt / 2 for the c/rho gain).
    """

    control_dt: float = 0.01
    radius: float = robot().rolling_radius_m
    track: float = robot().track_m
    w_max: float | None = robot().wheel_speed_limit_rad_s
    policy: str = "scale"
    linear: AxisLimits | None = None
    angular: AxisLimits | None = None
    hold_compensation: bool = False
    servo_lag_s: float = 0.0

    @property
    def geometry(self) -> WheelGeometry:
        return WheelGeometry(self.radius, self.track)


class WheelLayer:
    """Unicycle command -> wheel set points (rad/s), one robot, fixed control period."""

    def __init__(self, config: WheelLayerConfig | None = None) -> None:
        self.config = WheelLayerConfig() if config is None else config
        if not self.config.control_dt > 0:
            raise ValueError(f"control_dt must be > 0 s, got {self.config.control_dt!r}")
        self.geometry = self.config.geometry
        self._mapper = WheelCommandMapper(
            self.geometry,
            w_max=self.config.w_max,
            policy=self.config.policy,
            linear=self.config.linear,
            angular=self.config.angular,
        )
        self._dt = float(self.config.control_dt)
        self._compensate = bool(self.config.hold_compensation)
        # extrapolation gain: lead time (half the hold period + servo lag) over the period
        self._lead = (0.5 * self._dt + float(self.config.servo_lag_s)) / self._dt
        self._v_prev = 0.0
        self._w_prev = 0.0

    def steady_command(self, v: float, omega: float) -> tuple[float, float]:
        """:func:`steady_command` of this layer's configuration."""
        return steady_command(self.config, v, omega)

    def reset(self, v0: float = 0.0, omega0: float = 0.0) -> None:
        """Start from a steady command (v0 m/s, omega0 rad/s): limiters and extrapolation."""
        self._mapper.reset(v0, omega0)
        self._v_prev = float(v0)
        self._w_prev = float(omega0)

    def __call__(self, v: float, omega: float) -> WheelCommand:
        """Wheel set points and applied command for the law's (v m/s, omega rad/s)."""
        if self._compensate:
            lead = self._lead
            v_hold = v + lead * (v - self._v_prev)
            w_hold = omega + lead * (omega - self._w_prev)
            self._v_prev = v
            self._w_prev = omega
            return self._mapper(v_hold, w_hold, self._dt)
        return self._mapper(v, omega, self._dt)


def steady_command(config: WheelLayerConfig, v: float, omega: float) -> tuple[float, float]:
    """The steady (v m/s, omega rad/s) a wheel layer of ``config`` would realise for the
    law's command (v, omega): the command itself where both wheels reach it, else what the
    saturation policy makes of it at the wheel speed limit (inverse kinematics with the
    layer's nominal geometry, saturation, forward kinematics). A robot started at speed
    starts here, inside its envelope, not at a raw command its wheels cannot hold. Needs no
    layer (no limiter state): the episode plan calls it for every robot's start."""
    v, omega = float(v), float(omega)
    if config.w_max is None or not (math.isfinite(v) and math.isfinite(omega)):
        return v, omega  # a non-finite command is the kernels' divergence to record
    v_s, w_s, _ = saturate_unicycle(v, omega, config.geometry, config.w_max, config.policy)
    return v_s, w_s


@functools.lru_cache(maxsize=256)
def wheel_layer_config(cfg: MujocoConfig) -> WheelLayerConfig:
    """The wheel layer of a robot configured by ``[mujoco]`` (IK radius and track with their
    calibration scales, wheel-speed limit in rad/s, rate limits, saturation policy); both
    configs are frozen, so it is derived once per config (every episode's plan and compiled
    step ask for it)."""
    radius, track = cfg.ik_geometry
    lin = None
    if cfg.max_linear_acceleration is not None or cfg.max_linear_jerk is not None:
        lin = AxisLimits(max_acceleration=cfg.max_linear_acceleration, max_jerk=cfg.max_linear_jerk)
    ang = None
    if cfg.max_angular_acceleration is not None or cfg.max_angular_jerk is not None:
        ang = AxisLimits(
            max_acceleration=cfg.max_angular_acceleration, max_jerk=cfg.max_angular_jerk
        )
    return WheelLayerConfig(
        control_dt=cfg.control_dt,
        radius=radius,
        track=track,
        w_max=cfg.wheel_speed_limit_rad_s,
        policy=cfg.saturation_policy,
        linear=lin,
        angular=ang,
        hold_compensation=cfg.hold_compensation,
        servo_lag_s=cfg.servo_lag_s,
    )
