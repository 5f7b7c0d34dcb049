"""Explicit guarantees of Theorems 2 and 3 as functions of the initial condition.

Pursuit (Theorem 2), with gamma_tilde_0 = gamma0 + arctan(tanh(c0 delta0)):
    T1 = max{0, (1/k) ln(|gamma_tilde_0| / (eta - c0 omega_M/k))}                 (eq. T1)
    T2 = 2 rho0/(eps v_e) + (6 + 5 eps)/eps * T1           capture time T <= T2 (eq. T1)
    rho_bar(t): two-phase range majorant                                          (eq. rho_bar)
    max rho <= rho0 + (1+eps) v_e/k |gt0| [1 + c0 omega_M/k + |gt0|/4]            (eq. bound_rho)
    max |gamma_tilde| <= max{|gt0|, c0 omega_M/k}                      (eq. bound_tilde_gamma)
    |gamma_tilde(t)| <= e^{-kt}|gt0| + c0 omega_M/k (1 - e^{-kt})      (eq. tilde_gamma_bound)
    (1+eps) v_e <= v_p < sqrt(2)(1+eps) v_e                                       (eq. bound_vp)
Evasion (Theorem 3), with delta_tilde_0 = delta0 - arctan(tanh(c0 phi0)), r0 = rho0 - rho_min,
nu = c - (3 + 2 eps) v_p:
    zeta_M = max{|dt0|/r0, c0 omega_M/nu},  r* = (sqrt(1 + eps/(1+eps)) - 1)/zeta_M
    T_eta = (1/k) max{0, ln(|dt0|/(eta - c0 omega_M/k))}
    rho(t) >= rho_lower(t) = rho_min + min{r0, r*} (+ eps v_p/2 (t - T_eta) for t >= T_eta)
                                                                                   (eq. safety)
    (1+eps) v_p <= v_e < sqrt(2)(1+eps) v_p                                       (eq. bound_ve)

A formula whose hypotheses fail (for example eta <= c0 omega_M/k, which makes the logarithm's
argument negative) returns None: the bound is *not available*, which is not the same as zero.
Times in s, lengths in m, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.conditions import resolve_eta
from controllers.evasion import EvasionGains, delta_tilde
from controllers.pursuit import PursuitGains, gamma_tilde


def _log_time(err0: float, eta: float, b_over_k: float, k: float) -> float | None:
    """(1/k) max{0, ln(err0/(eta - b/k))}; None when eta <= b/k or k == 0; ln 0 := -inf."""
    denom = eta - b_over_k
    if k <= 0 or denom <= 0:
        return None
    if err0 <= 0:
        return 0.0
    return max(0.0, math.log(err0 / denom) / k)


@dataclass(frozen=True)
class PursuitBounds:
    """Theorem 2's bounds for one initial condition. Fields are None where not available."""

    gamma_tilde0: float  # rad, |gamma_tilde_0|
    T1: float | None  # s
    T2: float | None  # s, capture-time bound
    max_range: float  # m, eq. (bound_rho)
    max_gamma_tilde: float | None  # rad, eq. (bound_tilde_gamma)
    speed_min: float  # m/s
    speed_max: float  # m/s (strict upper bound)
    rho0: float
    epsilon: float
    evader_speed: float
    k: float
    b: float  # c0 omega_M (rad/s)

    def rho_bar(self, t) -> np.ndarray:
        """Two-phase range majorant (m) at times t (s), eq. (rho_bar); NaN where unavailable or
        beyond T2."""
        t = np.asarray(t, dtype=float)
        if self.T1 is None or self.T2 is None:
            return np.full_like(t, np.nan)
        L = (3.0 + 2.0 * self.epsilon) * self.evader_speed
        q2 = 0.5 * self.epsilon * self.evader_speed
        out = np.where(
            t < self.T1,
            self.rho0 + L * t,
            self.rho0 + L * self.T1 - q2 * (t - self.T1),
        )
        return np.where(t <= self.T2, out, np.nan)

    def gamma_tilde_majorant(self, t) -> np.ndarray:
        """e^{-kt}|gt0| + (c0 omega_M/k)(1 - e^{-kt}) (rad), eq. (tilde_gamma_bound)."""
        t = np.asarray(t, dtype=float)
        if self.k <= 0:
            return self.gamma_tilde0 + self.b * t
        e = np.exp(-self.k * t)
        return e * self.gamma_tilde0 + self.b / self.k * (1.0 - e)


def pursuit_bounds(
    rho0: float,
    delta0: float,
    gamma0: float,
    gains: PursuitGains,
    evader_speed: float,
    omega_max: float,
    eta: float | None = None,
) -> PursuitBounds:
    """Evaluate Theorem 2's explicit bounds (see module docstring) at (rho0, delta0, gamma0)."""
    e = resolve_eta(eta, gains.epsilon)
    eps, k, c0, ve = gains.epsilon, gains.k, gains.c0, evader_speed
    b = c0 * omega_max
    gt0 = abs(float(gamma_tilde(delta0, gamma0, c0)))
    T1 = _log_time(gt0, e, b / k if k > 0 else math.inf, k)
    T2 = None if T1 is None else 2.0 * rho0 / (eps * ve) + (6.0 + 5.0 * eps) / eps * T1
    if k > 0:
        max_range = rho0 + (1.0 + eps) * ve / k * gt0 * (1.0 + b / k + 0.25 * gt0)
        max_gt = max(gt0, b / k)
    else:
        max_range, max_gt = math.inf, None
    return PursuitBounds(
        gamma_tilde0=gt0,
        T1=T1,
        T2=T2,
        max_range=max_range,
        max_gamma_tilde=max_gt,
        speed_min=(1.0 + eps) * ve,
        speed_max=math.sqrt(2.0) * (1.0 + eps) * ve,
        rho0=rho0,
        epsilon=eps,
        evader_speed=ve,
        k=k,
        b=b,
    )


@dataclass(frozen=True)
class EvasionBounds:
    """Theorem 3's bounds for one initial condition. Fields are None where not available."""

    delta_tilde0: float  # rad, |delta_tilde_0|
    zeta_M: float | None  # 1/m
    r_star: float | None  # m
    r_lower: float | None  # m, min{r0, r*}
    T_eta: float | None  # s
    speed_min: float  # m/s
    speed_max: float  # m/s (strict)
    rho_min: float
    epsilon: float
    pursuer_speed: float

    @property
    def safety_floor(self) -> float | None:
        """rho_min + min{r0, r*} (m): the constant part of the safety bound."""
        return None if self.r_lower is None else self.rho_min + self.r_lower

    def rho_lower(self, t) -> np.ndarray:
        """Safety lower bound rho_lower(t) (m), eq. (safety); NaN where unavailable."""
        t = np.asarray(t, dtype=float)
        if self.r_lower is None or self.T_eta is None:
            return np.full_like(t, np.nan)
        base = self.rho_min + self.r_lower
        grow = 0.5 * self.epsilon * self.pursuer_speed * np.maximum(t - self.T_eta, 0.0)
        return base + grow


def evasion_bounds(
    rho0: float,
    delta0: float,
    gamma0: float,
    gains: EvasionGains,
    pursuer_speed: float,
    omega_max: float,
    eta: float | None = None,
) -> EvasionBounds:
    """Evaluate Theorem 3's explicit bounds at (rho0, delta0, gamma0); phi0 = gamma0 - pi."""
    e = resolve_eta(eta, gains.epsilon)
    eps, k, c0, vp = gains.epsilon, gains.k, gains.c0, pursuer_speed
    b = c0 * omega_max
    dt0 = abs(float(delta_tilde(delta0, gamma0 - math.pi, c0)))
    r0 = rho0 - gains.rho_min
    nu = gains.c - (3.0 + 2.0 * eps) * vp
    if nu > 0 and r0 > 0:
        zeta = max(dt0 / r0, b / nu)
        r_star = (math.sqrt(1.0 + eps / (1.0 + eps)) - 1.0) / zeta
        r_lower = min(r0, r_star)
    else:
        zeta = r_star = r_lower = None
    T_eta = _log_time(dt0, e, b / k if k > 0 else math.inf, k)
    return EvasionBounds(
        delta_tilde0=dt0,
        zeta_M=zeta,
        r_star=r_star,
        r_lower=r_lower,
        T_eta=T_eta,
        speed_min=(1.0 + eps) * vp,
        speed_max=math.sqrt(2.0) * (1.0 + eps) * vp,
        rho_min=gains.rho_min,
        epsilon=eps,
        pursuer_speed=vp,
    )
