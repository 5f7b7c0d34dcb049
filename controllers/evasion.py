"""Global directional evasion law of Theorem 3 (Wang & Krstić), eqs. (ve)-(we).

State (relative polar errors, eq. (2), continuous representatives):
    rho   range pursuer-evader (m), rho > rho_min
    delta relative polar angle (rad)
    phi   = gamma - pi, the evasion LOS error (rad), eq. above (95)
Inputs (outputs of the law): evader forward speed v_e (m/s) and steering rate omega_e (rad/s).
Known quantities: the pursuer's constant speed v_p (m/s); its turn-rate bound omega_M (rad/s)
enters only the gain conditions (see :mod:`controllers.conditions`).
Parameters (:class:`EvasionGains`): epsilon (-), c0 (1/rad), c (m/s), k (1/s), and the safety
margin rho_min (m).

Equations::

    v_e     = (1 + eps) v_p sqrt(1 + tanh^2(c0 phi))                                (ve)
    omega_e = (a(phi) - 1) (v_p sin phi + v_e sin delta)/rho
              + (k + c/(rho - rho_min)) delta_tilde                                 (98a)
    delta_tilde = delta - delta*(phi)                                               (98b)
    delta*(phi) = arctan(tanh(c0 phi))                                              (98c)
    a(phi) = c0 sech^2(c0 phi)/(1 + tanh^2(c0 phi))                                 (a_func)

Closed loop: delta_tilde_dot = -(k + c/(rho - rho_min)) delta_tilde + a(phi) omega_p, and
rho_dot = Psi_rho(phi) + Delta_rho(phi, delta_tilde) (eq. (rho_evader)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.pursuit import a_gain
from controllers.validation import require as _require


@dataclass(frozen=True)
class EvasionGains:
    """Gains of the evasion law (Theorem 3). Defaults: the paper's section 5 values.

    Attributes:
        epsilon: kinematic advantage, v_e >= (1 + epsilon) v_p (dimensionless), > 0.
        c0: saturation gain of tanh(c0 phi) (1/rad), > 0.
        c: safety gain of the c/(rho - rho_min) term (m/s), > 0.
        k: exponential gain (1/s), >= 0.
        rho_min: prescribed safety margin (m), > 0.
    """

    epsilon: float = 0.2
    c0: float = 1.0
    c: float = 1.0
    k: float = 0.1
    rho_min: float = 5.0

    def __post_init__(self) -> None:
        _require("epsilon", self.epsilon, self.epsilon > 0, "epsilon > 0")
        _require("c0", self.c0, self.c0 > 0, "c0 > 0 (1/rad)")
        _require("c", self.c, self.c > 0, "c > 0 (m/s)")
        _require("k", self.k, self.k >= 0, "k >= 0 (1/s)")
        _require("rho_min", self.rho_min, self.rho_min > 0, "rho_min > 0 (m)")


def delta_star(phi, c0: float):
    """Desired polar angle delta*(phi) = arctan(tanh(c0 phi)) (rad), eq. (98c)."""
    return np.arctan(np.tanh(c0 * np.asarray(phi, dtype=float)))


def delta_tilde(delta, phi, c0: float):
    """Evasion reorientation error delta - delta*(phi) (rad), eq. (98b)."""
    return np.asarray(delta, dtype=float) - delta_star(phi, c0)


def evader_speed(phi, v_p: float, gains: EvasionGains):
    """Evader speed (m/s), eq. (ve): in [(1+eps) v_p, sqrt(2)(1+eps) v_p)."""
    th = np.tanh(gains.c0 * np.asarray(phi, dtype=float))
    return (1.0 + gains.epsilon) * v_p * np.sqrt(1.0 + th * th)


def evasion_law(rho, delta, phi, v_p: float, gains: EvasionGains):
    """(v_e m/s, omega_e rad/s) of Theorem 3, eqs. (ve), (98a)-(98c). Requires rho > rho_min."""
    rho = np.asarray(rho, dtype=float)
    delta = np.asarray(delta, dtype=float)
    phi = np.asarray(phi, dtype=float)
    th = np.tanh(gains.c0 * phi)
    th2 = th * th
    v_e = (1.0 + gains.epsilon) * v_p * np.sqrt(1.0 + th2)
    a = gains.c0 * (1.0 - th2) / (1.0 + th2)
    dt_ = delta - np.arctan(th)
    omega_e = (a - 1.0) * (v_p * np.sin(phi) + v_e * np.sin(delta)) / rho + (
        gains.k + gains.c / (rho - gains.rho_min)
    ) * dt_
    return v_e, omega_e


def evasion_law_scalar(
    rho: float, delta: float, phi: float, v_p: float, gains: EvasionGains
) -> tuple[float, float]:
    """:func:`evasion_law` for Python floats (the simulation hot loop)."""
    return evasion_law_scalar_core(rho, delta, phi, v_p, gains.epsilon, gains.c0, gains.c,
                                   gains.k, gains.rho_min)  # fmt: skip


def evasion_law_scalar_core(
    rho: float, delta: float, phi: float, v_p: float, epsilon: float, c0: float, c: float,
    k: float, rho_min: float,
) -> tuple[float, float]:  # fmt: skip
    """:func:`evasion_law_scalar` with the gains as floats (epsilon -, c0 1/rad, c m/s, k 1/s,
    rho_min m), eqs. (ve), (98a)-(98c): plain floats and the math module only, so the
    engines' compiled control step compiles this very function."""
    th = math.tanh(c0 * phi)
    th2 = th * th
    v_e = (1.0 + epsilon) * v_p * math.sqrt(1.0 + th2)
    a = c0 * (1.0 - th2) / (1.0 + th2)
    dt_ = delta - math.atan(th)
    omega_e = (a - 1.0) * (v_p * math.sin(phi) + v_e * math.sin(delta)) / rho + (
        k + c / (rho - rho_min)
    ) * dt_
    return v_e, omega_e


def Psi_rho(phi, v_p: float, gains: EvasionGains):
    """Psi_rho(phi) = v_p (1 + eps + cos phi) (m/s)."""
    return v_p * (1.0 + gains.epsilon + np.cos(phi))


def Delta_rho(phi, dt_, v_p: float, gains: EvasionGains):
    """Delta_rho(phi, delta_tilde) (m/s)."""
    th = np.tanh(gains.c0 * phi)
    return (1.0 + gains.epsilon) * v_p * ((np.cos(dt_) - 1.0) - th * np.sin(dt_))


@dataclass(frozen=True)
class EvasionLaw:
    """The Theorem 3 evader as a policy on relative polar errors (takes gamma, uses phi).

    Attributes:
        gains: the law's gains (with rho_min).
        pursuer_speed: the pursuer's speed v_p the law assumes (m/s), > 0.
    """

    gains: EvasionGains
    pursuer_speed: float

    def __post_init__(self) -> None:
        _require("pursuer_speed", self.pursuer_speed, self.pursuer_speed > 0, "v_p > 0 (m/s)")

    def command(self, t, rho, delta, gamma, opponent_speed: float | None = None):
        """(v_e m/s, omega_e rad/s). ``opponent_speed`` (m/s) overrides the nominal v_p."""
        v_p = self.pursuer_speed if opponent_speed is None else opponent_speed
        return evasion_law(rho, delta, np.asarray(gamma) - np.pi, v_p, self.gains)

    def command_scalar(self, t, rho, delta, gamma, opponent_speed=None) -> tuple[float, float]:
        """:meth:`command` for Python floats (the simulation hot loop)."""
        v_p = self.pursuer_speed if opponent_speed is None else opponent_speed
        return evasion_law_scalar(rho, delta, gamma - math.pi, v_p, self.gains)

    def reorientation_error(self, rho, delta, gamma):
        """delta_tilde (rad), eq. (98b)."""
        return delta_tilde(delta, np.asarray(gamma) - np.pi, self.gains.c0)


__all__ = [
    "EvasionGains",
    "EvasionLaw",
    "a_gain",
    "delta_star",
    "delta_tilde",
    "evader_speed",
    "evasion_law",
]
