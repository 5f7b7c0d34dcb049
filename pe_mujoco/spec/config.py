"""Options of the MuJoCo model and the wheel layer: :class:`MujocoConfig`, validated once.

A scenario's ``[mujoco]`` table is parsed into a :class:`MujocoConfig` when the scenario is
built (``Scenario.mujoco``); every runner reads that object. This module imports neither
mujoco nor dm_control, so building a scenario stays cheap for kinematic-only use.

:func:`capture_radius` is the one place where the MuJoCo floor on the capture radius
(``min_capture_radius``) is applied; :func:`effective_scenario` returns the scenario with it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from controllers.wheels import SATURATION_POLICIES
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.errors import ConfigError
from pe_mujoco.spec.robots import DEFAULT_ROBOT, ROBOTS, RobotSpec, robot


@dataclass(frozen=True)
class FrictionPatch:
    """A rectangular floor patch of different (usually low) sliding friction.

    Attributes:
        center_xy: patch centre (m), world frame.
        half_size_xy: half extents along x and y (m), > 0.
        friction: sliding friction coefficient (dimensionless), >= 0.
    """

    center_xy: tuple[float, float]
    half_size_xy: tuple[float, float]
    friction: float = 0.05

    def __post_init__(self) -> None:
        if not (min(self.half_size_xy) > 0.0):
            raise ConfigError(
                f"low_friction_patches: half_size_xy={self.half_size_xy!r}: allowed > 0 (m)"
            )
        if not self.friction >= 0.0:
            raise ConfigError(f"low_friction_patches: friction={self.friction!r}: allowed >= 0")


@dataclass(frozen=True)
class MujocoConfig:
    """Options of the MuJoCo model and of the robots' wheel layers (SI units).

    Attributes:
        control_rate_hz: rate of the laws and wheel layers (Hz); the physics (500 Hz) is
            sub-stepped with zero-order hold. The sampled pursuit law is unstable below
            rho ~ c / (2 rate) (the c/rho gain): 2.5 cm at 100 Hz for c = 5 m/s, so the
            capture radius must stay well above that (0.1 m is used for the fidelity runs).
        floor_friction: sliding friction coefficient of the floor.
        low_friction_patches: floor patches, each a FrictionPatch or a mapping/sequence
            (center_x, center_y, half_x, half_y, friction).
        wheel_speed_limit_rad_s: wheel speed limit (rad/s): actuator ctrlrange and the wheel
            layer's saturation bound; not given (None): the robot's own (its motors'
            ctrlrange; the Jackal class: 25 rad/s = 2.5 m/s).
        torque_limit_nm: motor torque limit (N m), actuator forcerange; None: the robot's.
        motor_kv: velocity servo gain (N m s/rad); None: the robot's.
        saturation_policy: "clip", "scale" or "steer-first" (controllers.wheels).
        max_linear_acceleration, max_linear_jerk: limits on v (m/s^2, m/s^3); None = off.
        max_angular_acceleration, max_angular_jerk: limits on omega (rad/s^2, rad/s^3).
        ik_radius_scale, ik_track_scale: controller's nominal wheel radius / track as a
            multiple of the model's calibrated rolling radius / geometric track
            (calibration error studies; 1.0 = exact).
        calibrated_radius: True: the IK radius is the robot's calibrated rolling radius
            (its robot.toml); False: its geometric wheel radius.
        start_at_speed: True: robots start rolling at their t=0 command (the paper's
            unicycles start at speed); False: at rest.
        pass_through: True: the robots' chassis do not collide with each other (laws can be
            followed below the contact distance, ~0.3-0.52 m).
        stop_on_contact: end the run with status "contact" when the chassis touch.
        measured_opponent_speed: True: the agent's law uses the opponent's measured planar
            speed instead of the nominal constant one.
        latency_steps: actuation latency in control steps (int, 0..1000): the wheel set
            points computed at step k reach the motors at step k + latency_steps (a FIFO
            filled at t = 0 with the initial rolling set points); 1 step = 10 ms at 100 Hz.
        pose_noise_m, heading_noise_rad: standard deviations of independent Gaussian noise
            (m, rad) on both robots' measured x, y and yaw at every control step, drawn from
            ``np.random.default_rng(seed)`` of the run. The laws see the noisy poses;
            termination and every logged series use the true ones.
        min_capture_radius: floor on the capture radius of MuJoCo runs (m): they capture at
            max(scenario capture_radius, min_capture_radius). The sampled c/rho gain goes
            unstable below rho ~ c dt (5 cm at 100 Hz with hold compensation, c = 5 m/s), so
            the 0.01 m default of the kinematic reference is out of reach at 100 Hz; 0.1 m
            keeps a factor 2. ``--model both`` runs its kinematic reference at the same radius.
        hold_compensation: True: each wheel layer holds the command extrapolated to the
            middle of the hold interval, u_k + (u_k - u_{k-1})/2, cancelling the half-period
            delay of the zero-order hold (the largest error source against the continuous
            kinematic reference; models/README.md). False: plain zero-order hold of u_k.
        tyre_saturation_slip_m_s: contact-point slip speed (m/s) above which the wheel-ground
            friction rows' damping demand stops growing (pe_mujoco.engines.mujoco.tyre,
            models/README.md "Tyre"); 0: off, MuJoCo's plain soft friction (the patch-edge
            re-grip spike, 21x static load).
    """

    control_rate_hz: float = 100.0
    floor_friction: float = C.FLOOR_FRICTION
    low_friction_patches: tuple[FrictionPatch, ...] = ()
    wheel_speed_limit_rad_s: float | None = None
    torque_limit_nm: float | None = None
    motor_kv: float | None = None
    saturation_policy: str = "scale"
    max_linear_acceleration: float | None = None
    max_linear_jerk: float | None = None
    max_angular_acceleration: float | None = None
    max_angular_jerk: float | None = None
    ik_radius_scale: float = 1.0
    ik_track_scale: float = 1.0
    calibrated_radius: bool = True
    start_at_speed: bool = True
    pass_through: bool = False
    stop_on_contact: bool = True
    measured_opponent_speed: bool = False
    hold_compensation: bool = True
    servo_lag_s: float = 0.0
    min_capture_radius: float = 0.1
    latency_steps: int = 0
    pose_noise_m: float = 0.0
    heading_noise_rad: float = 0.0
    tyre_saturation_slip_m_s: float = C.TYRE_SATURATION_SLIP_M_S
    #: the robot (a folder of models/, pe_mujoco.spec.robots), both robots of the scene
    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        def check(name, ok, allowed):
            if not ok:
                raise ConfigError(f"mujoco.{name}={getattr(self, name)!r}: allowed {allowed}")

        check("robot", isinstance(self.robot, str) and self.robot in ROBOTS,
              f"one of {', '.join(ROBOTS)} (folders of models/)")  # fmt: skip
        for name, value in self._robot_defaults().items():  # not given: the robot's own
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)

        check("control_rate_hz", self.control_rate_hz > 0, "> 0 (Hz)")
        check("floor_friction", self.floor_friction >= 0, ">= 0")
        # Upper bounds: beyond them the motor is no longer this robot's (models/README.md,
        # "Motor bounds"); 1e5 N m s/rad with 1e4 N m spun wheels at 379 rad/s.
        check(
            "wheel_speed_limit_rad_s",
            0 < self.wheel_speed_limit_rad_s <= C.MAX_WHEEL_SPEED_RAD_S,
            f"0 < value <= {C.MAX_WHEEL_SPEED_RAD_S:g} (rad/s)",
        )
        check(
            "torque_limit_nm",
            0 < self.torque_limit_nm <= C.MAX_TORQUE_NM,
            f"0 < value <= {C.MAX_TORQUE_NM:g} (N m)",
        )
        check(
            "motor_kv",
            0 < self.motor_kv <= C.MAX_MOTOR_KV,
            f"0 < value <= {C.MAX_MOTOR_KV:g} (N m s/rad)",
        )
        check(
            "saturation_policy",
            self.saturation_policy in SATURATION_POLICIES,
            f"one of {SATURATION_POLICIES}",
        )
        check("ik_radius_scale", self.ik_radius_scale > 0, "> 0")
        check("ik_track_scale", self.ik_track_scale > 0, "> 0")
        check("min_capture_radius", self.min_capture_radius >= 0, ">= 0 (m)")
        check(
            "latency_steps",
            isinstance(self.latency_steps, int)
            and not isinstance(self.latency_steps, bool)
            and 0 <= self.latency_steps <= 1000,
            "an integer 0..1000 (control steps)",
        )
        check("pose_noise_m", self.pose_noise_m >= 0, ">= 0 (m)")
        check("heading_noise_rad", self.heading_noise_rad >= 0, ">= 0 (rad)")
        check("tyre_saturation_slip_m_s", self.tyre_saturation_slip_m_s >= 0, ">= 0 (m/s; 0: off)")
        patches = tuple(_as_patch(p) for p in self.low_friction_patches)
        object.__setattr__(self, "low_friction_patches", patches)
        self.substeps()  # the control period is a whole number of physics steps

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> MujocoConfig:
        """From a scenario's ``[mujoco]`` table; unknown keys or wrong types raise ConfigError."""
        data = dict(data or {})
        fields = {f.name: str(f.type) for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ConfigError(f"unknown mujoco keys {unknown}: allowed {sorted(fields)}")
        for key, value in data.items():
            ftype, name = fields[key], f"mujoco.{key}"
            if ftype == "bool":
                if not isinstance(value, bool):
                    raise ConfigError(f"{name}={value!r}: expected true or false")
            elif ftype.startswith("float"):
                if value is None and "None" in ftype:
                    continue
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ConfigError(f"{name}={value!r}: expected a number (SI units)")
                if not math.isfinite(value):
                    raise ConfigError(f"{name}={value!r}: expected a finite number")
                data[key] = float(value)
            elif ftype == "int":
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ConfigError(f"{name}={value!r}: expected an integer")
                if value != int(value):
                    raise ConfigError(f"{name}={value!r}: expected an integer")
                data[key] = int(value)
            elif ftype == "str" and not isinstance(value, str):
                raise ConfigError(f"{name}={value!r}: expected a string")
        return cls(**data)

    @property
    def ik_geometry(self) -> tuple[float, float]:
        """(radius m, track m) of the wheel layer's inverse kinematics: the calibrated
        rolling radius (or the nominal one) and the geometric track, each times its
        calibration scale."""
        rs = self.robot_spec
        radius = rs.rolling_radius_m if self.calibrated_radius else rs.wheel_radius_m
        return radius * self.ik_radius_scale, rs.track_m * self.ik_track_scale

    @property
    def control_dt(self) -> float:
        return 1.0 / self.control_rate_hz

    def substeps(self, timestep: float = C.TIMESTEP_S) -> int:
        """Physics steps per control step."""
        n = round(self.control_dt / timestep)
        if n < 1 or abs(n * timestep - self.control_dt) > 1e-9:
            rate = 1.0 / timestep
            raise ConfigError(
                f"mujoco.control_rate_hz={self.control_rate_hz:g}: the control period must be "
                f"a whole multiple of the {timestep:g} s physics step: allowed {rate:g}/n Hz "
                f"({', '.join(f'{rate / n:g}' for n in range(1, 6))}, ...)"
            )
        return n

    @property
    def robot_spec(self) -> RobotSpec:
        """The robot's numbers (radius, track, mass, limits, calibration)."""
        return robot(self.robot)

    def _robot_defaults(self) -> dict[str, float]:
        r = robot(self.robot)
        return {
            "wheel_speed_limit_rad_s": r.wheel_speed_limit_rad_s,
            "torque_limit_nm": r.torque_limit_nm,
            "motor_kv": r.motor_kv,
        }

    def defaults(self) -> dict[str, Any]:
        """Each field's default for this config's robot (the motor options default to the
        robot's own): what :meth:`overrides` and episode ids leave out."""
        out = {f.name: f.default for f in dataclasses.fields(self)}
        out.update(self._robot_defaults())
        return out

    def overrides(self) -> dict[str, Any]:
        """The fields that differ from the defaults, as a ``[mujoco]`` table would give them
        (patches as dicts): what ``Scenario.to_dict`` shows and sweep ids hash."""
        out = {}
        for name, default in self.defaults().items():
            v = getattr(self, name)
            if v != default:
                out[name] = v
        if self.low_friction_patches:
            out["low_friction_patches"] = [dataclasses.asdict(p) for p in self.low_friction_patches]
        return out

    def as_dict(self) -> dict[str, Any]:
        """Every field (patches as dicts), e.g. for a run's ``meta``: a fresh dict each call.
        The fields are immutable scalars, strings and tuples, so they are not copied
        (``dataclasses.asdict`` deep-copies them: a sixth of a short serial episode's Python)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["low_friction_patches"] = [dataclasses.asdict(p) for p in self.low_friction_patches]
        return out


def _as_patch(p) -> FrictionPatch:
    if isinstance(p, FrictionPatch):
        return p
    try:
        if isinstance(p, dict):
            return FrictionPatch(
                center_xy=tuple(float(v) for v in p["center_xy"]),
                half_size_xy=tuple(float(v) for v in p["half_size_xy"]),
                friction=float(p.get("friction", 0.05)),
            )
        cx, cy, hx, hy, mu = (float(v) for v in p)
    except (KeyError, TypeError, ValueError) as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(
            f"mujoco.low_friction_patches: {p!r}: expected [center_x, center_y, half_x, "
            "half_y, friction] (m, m, m, m, -)"
        ) from None
    return FrictionPatch((cx, cy), (hx, hy), mu)


def mujoco_config(scenario) -> MujocoConfig:
    """The scenario's MujocoConfig (``scenario.mujoco``, typed when the scenario was built)."""
    return scenario.mujoco


def capture_radius(scenario, config: MujocoConfig | None = None) -> float:
    """The capture radius (m) MuJoCo runs use: max(capture_radius, mujoco.min_capture_radius).

    The one place the floor is applied (see MujocoConfig.min_capture_radius for why)."""
    cfg = mujoco_config(scenario) if config is None else config
    return max(float(scenario.capture_radius), cfg.min_capture_radius)


def effective_scenario(scenario, config: MujocoConfig | None = None):
    """``scenario`` with :func:`capture_radius` in effect (the same object when unchanged).
    The kinematic reference of a ``--model both`` comparison runs it too."""
    rc = capture_radius(scenario, config)
    if rc == scenario.capture_radius:
        return scenario
    return dataclasses.replace(scenario, capture_radius=rc)
