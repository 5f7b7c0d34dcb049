"""Global directional pursuit law of Theorem 2 (Wang & Krstić), eqs. (vp)-(wp).

State (relative polar errors, eq. (2), continuous representatives):
    rho   range pursuer-evader (m), rho > 0
    delta relative polar angle (rad)
    gamma line-of-sight angle (rad)
Inputs (outputs of the law): pursuer forward speed v_p (m/s) and steering rate omega_p (rad/s).
Known quantities: the evader's constant speed v_e (m/s); its turn-rate bound omega_M (rad/s)
enters only the gain conditions (see :mod:`controllers.conditions`).
Parameters (:class:`PursuitGains`): kinematic advantage epsilon (-), saturation gain c0 (1/rad),
terminal gain c (m/s), exponential gain k (1/s).

Equations::

    v_p      = (1 + eps) v_e sqrt(1 + tanh^2(c0 delta))                            (vp)
    omega_p  = (1 + a(delta)) (v_p sin gamma - v_e sin delta)/rho
               + (k + c/rho) gamma_tilde                                           (5a)
    gamma_tilde = gamma - gamma*(delta)                                            (5b)
    gamma*(delta) = -arctan(tanh(c0 delta))                                        (5c)
    a(delta) = c0 sech^2(c0 delta) / (1 + tanh^2(c0 delta))  in (0, c0]

Closed loop (eq. (14)), used by the tests::

    rho_dot         = f_rho(delta) + K1(delta, gamma_tilde)                        (26a)
    delta_dot       = (f_delta(delta) + K2(delta, gamma_tilde))/rho - omega_e      (26b)
    gamma_tilde_dot = -(k + c/rho) gamma_tilde - a(delta) omega_e                  (26c)

All functions accept floats or numpy arrays (broadcasting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.validation import require as _require


@dataclass(frozen=True)
class PursuitGains:
    """Gains of the pursuit law (Theorem 2). The paper's section 5 values are the defaults.

    Attributes:
        epsilon: kinematic advantage, v_p >= (1 + epsilon) v_e (dimensionless), > 0.
        c0: saturation gain of tanh(c0 delta) (1/rad), > 0.
        c: terminal gain of the c/rho term (m/s), > 0.
        k: exponential gain (1/s), >= 0.
    """

    epsilon: float = 0.2
    c0: float = 1.0
    c: float = 5.0
    k: float = 0.1

    def __post_init__(self) -> None:
        _require("epsilon", self.epsilon, self.epsilon > 0, "epsilon > 0")
        _require("c0", self.c0, self.c0 > 0, "c0 > 0 (1/rad)")
        _require("c", self.c, self.c > 0, "c > 0 (m/s)")
        _require("k", self.k, self.k >= 0, "k >= 0 (1/s)")


def a_gain(x, c0: float):
    """a(x) = c0 sech^2(c0 x)/(1 + tanh^2(c0 x)) = -d gamma*/d delta, in (0, c0]."""
    th = np.tanh(c0 * np.asarray(x, dtype=float))
    return c0 * (1.0 - th * th) / (1.0 + th * th)


def gamma_star(delta, c0: float):
    """Desired LOS angle gamma*(delta) = -arctan(tanh(c0 delta)) (rad), eq. (5c)."""
    return -np.arctan(np.tanh(c0 * np.asarray(delta, dtype=float)))


def gamma_tilde(delta, gamma, c0: float):
    """Reorientation error gamma - gamma*(delta) (rad), eq. (5b)."""
    return np.asarray(gamma, dtype=float) - gamma_star(delta, c0)


def pursuer_speed(delta, v_e: float, gains: PursuitGains):
    """Pursuer speed (m/s), eq. (vp): in [(1+eps) v_e, sqrt(2)(1+eps) v_e)."""
    th = np.tanh(gains.c0 * np.asarray(delta, dtype=float))
    return (1.0 + gains.epsilon) * v_e * np.sqrt(1.0 + th * th)


def pursuit_law(rho, delta, gamma, v_e: float, gains: PursuitGains):
    """(v_p m/s, omega_p rad/s) of Theorem 2, eqs. (vp), (5a)-(5c). rho in m, angles in rad."""
    rho = np.asarray(rho, dtype=float)
    delta = np.asarray(delta, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    th = np.tanh(gains.c0 * delta)
    th2 = th * th
    v_p = (1.0 + gains.epsilon) * v_e * np.sqrt(1.0 + th2)
    a = gains.c0 * (1.0 - th2) / (1.0 + th2)
    gt = gamma + np.arctan(th)
    omega_p = (1.0 + a) * (v_p * np.sin(gamma) - v_e * np.sin(delta)) / rho + (
        gains.k + gains.c / rho
    ) * gt
    return v_p, omega_p


def pursuit_law_scalar(
    rho: float, delta: float, gamma: float, v_e: float, gains: PursuitGains
) -> tuple[float, float]:
    """:func:`pursuit_law` for Python floats (math module, ~5x faster than numpy scalars).

    Used in the simulation hot loop; a test checks it equals the array version.
    """
    return pursuit_law_scalar_core(rho, delta, gamma, v_e, gains.epsilon, gains.c0, gains.c,
                                   gains.k)  # fmt: skip


def pursuit_law_scalar_core(
    rho: float, delta: float, gamma: float, v_e: float, epsilon: float, c0: float, c: float,
    k: float,
) -> tuple[float, float]:  # fmt: skip
    """:func:`pursuit_law_scalar` with the gains as floats (epsilon -, c0 1/rad, c m/s, k 1/s),
    eqs. (vp), (5a)-(5c): plain floats and the math module only, so the engines' compiled
    control step compiles this very function (pe_mujoco.engines.mujoco.episode.compiled)."""
    th = math.tanh(c0 * delta)
    th2 = th * th
    v_p = (1.0 + epsilon) * v_e * math.sqrt(1.0 + th2)
    a = c0 * (1.0 - th2) / (1.0 + th2)
    gt = gamma + math.atan(th)
    omega_p = (1.0 + a) * (v_p * math.sin(gamma) - v_e * math.sin(delta)) / rho + (k + c / rho) * gt
    return v_p, omega_p


# Closed-loop functions of the proof, eq. (func); used to verify (26a)-(26c).
def f_rho(delta, v_e: float, gains: PursuitGains):
    """f_rho(delta) = -v_e (1 + eps - cos delta) (m/s), eq. (f_rho)."""
    return -v_e * (1.0 + gains.epsilon - np.cos(delta))


def f_delta(delta, v_e: float, gains: PursuitGains):
    """f_delta(delta) = -v_e ((1 + eps) tanh(c0 delta) + sin delta) (m/s), eq. (f_delta)."""
    return -v_e * ((1.0 + gains.epsilon) * np.tanh(gains.c0 * delta) + np.sin(delta))


def K1(delta, gt, v_e: float, gains: PursuitGains):
    """K1(delta, gamma_tilde) (m/s), eq. (K1)."""
    th = np.tanh(gains.c0 * delta)
    return (1.0 + gains.epsilon) * v_e * ((1.0 - np.cos(gt)) - th * np.sin(gt))


def K2(delta, gt, v_e: float, gains: PursuitGains):
    """K2(delta, gamma_tilde) (m/s), eq. (K2)."""
    th = np.tanh(gains.c0 * delta)
    return (1.0 + gains.epsilon) * v_e * (th * (1.0 - np.cos(gt)) + np.sin(gt))


def lemma1_g(x, epsilon: float, c0: float):
    """g(x) = (1 + eps) tanh(c0 x) + sin x of Lemma 1 (positive on x > 0 for c0 >= c0*)."""
    return (1.0 + epsilon) * np.tanh(c0 * np.asarray(x, dtype=float)) + np.sin(x)


@dataclass(frozen=True)
class PursuitLaw:
    """The Theorem 2 pursuer as a policy on relative polar errors.

    Attributes:
        gains: the law's gains.
        evader_speed: the evader's speed v_e the law assumes (m/s), > 0.
    """

    gains: PursuitGains
    evader_speed: float

    def __post_init__(self) -> None:
        _require("evader_speed", self.evader_speed, self.evader_speed > 0, "v_e > 0 (m/s)")

    def command(self, t, rho, delta, gamma, opponent_speed: float | None = None):
        """(v_p m/s, omega_p rad/s). ``opponent_speed`` (m/s) overrides the nominal v_e."""
        v_e = self.evader_speed if opponent_speed is None else opponent_speed
        return pursuit_law(rho, delta, gamma, v_e, self.gains)

    def command_scalar(self, t, rho, delta, gamma, opponent_speed=None) -> tuple[float, float]:
        """:meth:`command` for Python floats (the simulation hot loop)."""
        v_e = self.evader_speed if opponent_speed is None else opponent_speed
        return pursuit_law_scalar(rho, delta, gamma, v_e, self.gains)

    def reorientation_error(self, rho, delta, gamma):
        """gamma_tilde (rad), eq. (5b)."""
        return gamma_tilde(delta, gamma, self.gains.c0)
