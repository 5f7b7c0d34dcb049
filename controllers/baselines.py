"""Baseline pursuit laws on the same interface as :class:`controllers.pursuit.PursuitLaw`.

HalfGlobalPursuit: the half-global law of Krstić 2026 as the paper's first remark writes it,
    v_p = (1 + eps) v_e / cos(gamma),  omega_p = c sec^2(gamma) gamma_tilde / rho,
    gamma_tilde = tan(gamma) + c0 delta,
defined only where cos(gamma) > 0 (the favourable half). What this implementation does:
    * inside the domain, v_p is capped at ``v_max`` (m/s) and omega_p at +/-``omega_cap``
      (rad/s), since both grow without bound as cos(gamma) -> 0;
    * outside (cos(gamma) <= 0) the speed law would ask for v_p <= 0, which a forward-only
      vehicle cannot do: the pursuer drives at v_max and keeps applying the steering formula
      (still capped at omega_cap), whose tan(gamma) has changed sign there; ``in_domain`` is
      False for that step so runners can flag it. This continuation is our choice: it is the
      law's own formula run where it is no longer valid, with no recovery logic added.
PurePursuit: constant speed, omega_p = gain * gamma (turn the heading onto the LOS).

State, units: rho (m), delta and gamma (rad, continuous representatives); outputs (m/s, rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.validation import require


@dataclass(frozen=True)
class HalfGlobalPursuit:
    """Half-global pursuit law (Krstić 2026), see module docstring.

    Attributes:
        evader_speed: v_e (m/s), > 0.
        epsilon: kinematic advantage (-), > 0.
        c0: gain on delta in gamma_tilde (1/rad), > 0.
        c: steering gain (m/s), > 0.
        v_max: speed cap (m/s), > (1 + eps) v_e.
        omega_cap: turn-rate cap (rad/s), > 0.
    """

    evader_speed: float = 1.0
    epsilon: float = 0.2
    c0: float = 1.0
    c: float = 5.0
    v_max: float = 3.0
    omega_cap: float = 10.0

    def __post_init__(self) -> None:
        require("evader_speed", self.evader_speed, self.evader_speed > 0, "> 0 (m/s)")
        require("epsilon", self.epsilon, self.epsilon > 0, "epsilon > 0")
        require("c0", self.c0, self.c0 > 0, "c0 > 0")
        require("c", self.c, self.c > 0, "c > 0 (m/s)")
        vmin = (1 + self.epsilon) * self.evader_speed
        require("v_max", self.v_max, self.v_max > vmin, f"v_max > (1+eps) v_e = {vmin:g} (m/s)")
        require("omega_cap", self.omega_cap, self.omega_cap > 0, "omega_cap > 0 (rad/s)")

    def in_domain(self, rho, delta, gamma):
        """True where cos(gamma) > 0, the law's domain of definition."""
        return np.cos(gamma) > 0.0

    def command(self, t, rho, delta, gamma, opponent_speed: float | None = None):
        v_e = self.evader_speed if opponent_speed is None else opponent_speed
        rho = np.asarray(rho, dtype=float)
        gamma = np.asarray(gamma, dtype=float)
        cg = np.cos(gamma)
        inside = cg > 0.0
        safe_c = np.where(inside, cg, 1.0)
        v = np.where(inside, np.minimum((1 + self.epsilon) * v_e / safe_c, self.v_max), self.v_max)
        gt = np.tan(gamma) + self.c0 * np.asarray(delta, dtype=float)
        w_in = self.c * gt / (safe_c * safe_c) / rho
        w_out = self.c * gt / (cg * cg + 1e-12) / rho  # sec^2 stays finite at cos = 0
        w = np.clip(np.where(inside, w_in, w_out), -self.omega_cap, self.omega_cap)
        return (v if v.ndim else float(v)), (w if w.ndim else float(w))

    def command_scalar(self, t, rho, delta, gamma, opponent_speed=None) -> tuple[float, float]:
        """:meth:`command` for Python floats (the simulation hot loop):
        :func:`half_global_scalar_core`, the math module's (libm's) cos and tan, which the
        engines' compiled control step compiles too. It equals :meth:`command` to an ulp or
        so, not to the bit: numpy's ``tan`` is SVML's on a CPU with AVX-512 (an ulp off libm
        on ~0.5 % of inputs) and libm's on one without, so only libm's gives a MuJoCo run
        the same numbers on every machine."""
        v_e = self.evader_speed if opponent_speed is None else opponent_speed
        return half_global_scalar_core(rho, delta, gamma, v_e, self.epsilon, self.c0, self.c,
                                       self.v_max, self.omega_cap)  # fmt: skip

    def reorientation_error(self, rho, delta, gamma):
        """tan(gamma) + c0 delta (-), NaN outside the domain."""
        gamma = np.asarray(gamma, dtype=float)
        return np.where(np.cos(gamma) > 0, np.tan(gamma) + self.c0 * np.asarray(delta), np.nan)


@dataclass(frozen=True)
class PurePursuit:
    """Constant-speed pure pursuit: v = speed (m/s), omega = gain * gamma (1/s * rad)."""

    speed: float = 1.2
    gain: float = 1.0

    def __post_init__(self) -> None:
        require("speed", self.speed, self.speed > 0, "speed > 0 (m/s)")
        require("gain", self.gain, self.gain > 0, "gain > 0 (1/s)")

    def command_scalar(self, t, rho, delta, gamma, opponent_speed=None) -> tuple[float, float]:
        """:meth:`command` for Python floats (the simulation hot loop), the same product."""
        return pure_pursuit_scalar_core(gamma, self.speed, self.gain)

    def command(self, t, rho, delta, gamma, opponent_speed: float | None = None):
        gamma = np.asarray(gamma, dtype=float)
        v = np.full(gamma.shape, self.speed) if gamma.ndim else self.speed
        w = self.gain * gamma
        return v, (w if w.ndim else float(w))

    def reorientation_error(self, rho, delta, gamma):
        return np.asarray(gamma, dtype=float)


def pure_pursuit_scalar_core(gamma: float, speed: float, gain: float) -> tuple[float, float]:
    """:class:`PurePursuit` on a float gamma (rad): (speed m/s, gain * gamma rad/s). Plain
    floats (the engines' compiled control step compiles this very function)."""
    return speed, gain * gamma


def half_global_scalar_core(
    rho: float, delta: float, gamma: float, v_e: float, epsilon: float, c0: float, c: float,
    v_max: float, omega_cap: float,
) -> tuple[float, float]:  # fmt: skip
    """:class:`HalfGlobalPursuit` on floats: (v_p m/s, omega_p rad/s) from rho (m), delta,
    gamma (rad), the opponent's speed v_e (m/s) and the law's parameters (epsilon -, c0
    1/rad, c m/s, v_max m/s, omega_cap rad/s). :meth:`HalfGlobalPursuit.command`'s
    arithmetic in the same order, min/max for where/minimum/clip; rho = 0 gives what numpy
    gives (c gamma_tilde sec^2 gamma / 0 = +-inf, clipped to +-omega_cap; 0 / 0 NaN) rather
    than an exception. Plain floats and the math module only: the engines' compiled control
    step compiles this very function (pe_mujoco.engines.mujoco.episode.compiled)."""
    cg = math.cos(gamma)
    gt = math.tan(gamma) + c0 * delta
    if cg > 0.0:
        v = min((1 + epsilon) * v_e / cg, v_max)
        num = c * gt / (cg * cg)
    else:  # outside the domain: v_max, and the steering formula run on (module docstring)
        v = v_max
        num = c * gt / (cg * cg + 1e-12)
    if rho == 0.0:
        if num == 0.0:
            return v, math.nan
        return v, (omega_cap if num > 0.0 else -omega_cap)
    return v, max(-omega_cap, min(omega_cap, num / rho))
