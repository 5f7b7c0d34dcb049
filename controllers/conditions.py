"""Sufficient conditions of Theorems 2 and 3, and the conservative gains of the paper's remark.

Theorem 2 (pursuit) asks, for evader speed v_e (m/s) and turn-rate bound omega_M (rad/s):
    c0 >= max{1, c0*(eps)},  c0*(eps) = ln((2 + eps)/eps)/(2 pi)          (Lemma 1)
    c  > eps v_e
    eta > 0 with (1 + eps)(eta + eta^2/2) <= eps/2                        (eq. eta)
    k  > c0 omega_M / eta
Theorem 3 (evasion) asks, for pursuer speed v_p and turn-rate bound omega_M:
    c0 >= c0*(eps),  c > (3 + 2 eps) v_p,  eta as above,  k > c0 omega_M/eta,  rho0 > rho_min.

The largest admissible eta is eta_max(eps) = sqrt(1 + eps/(1 + eps)) - 1; it makes the k
condition least restrictive and is the default. The paper's own simulations use gains below
these sufficient conditions (k = 0.1), so a violated condition is reported (and warned about by
:meth:`ConditionReport.warn`), never fatal. Impossible values raise ValueError.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from controllers.evasion import EvasionGains
from controllers.pursuit import PursuitGains
from controllers.validation import require


class TheoremConditionWarning(UserWarning):
    """A sufficient condition of Theorem 2 or 3 does not hold: the guarantees may not apply."""


def c0_star(epsilon: float) -> float:
    """c0*(eps) = ln((2 + eps)/eps)/(2 pi) (1/rad), Lemma 1."""
    require("epsilon", epsilon, epsilon > 0, "epsilon > 0")
    return math.log((2.0 + epsilon) / epsilon) / (2.0 * math.pi)


def eta_max(epsilon: float) -> float:
    """Largest eta with (1 + eps)(eta + eta^2/2) <= eps/2 (rad): sqrt(1 + eps/(1+eps)) - 1."""
    require("epsilon", epsilon, epsilon > 0, "epsilon > 0")
    return math.sqrt(1.0 + epsilon / (1.0 + epsilon)) - 1.0


def eta_conservative(epsilon: float) -> float:
    """eta = eps/(4 + 4 eps), the paper's 'Gain selection' remark."""
    require("epsilon", epsilon, epsilon > 0, "epsilon > 0")
    return epsilon / (4.0 + 4.0 * epsilon)


def eta_condition_holds(eta: float, epsilon: float) -> bool:
    """Whether (1 + eps)(eta + eta^2/2) <= eps/2, eq. (eta)."""
    return eta > 0 and (1.0 + epsilon) * (eta + 0.5 * eta * eta) <= 0.5 * epsilon * (1 + 1e-12)


def resolve_eta(eta: float | None, epsilon: float) -> float:
    """The eta used by the bounds: ``eta`` if given (validated), else eta_max(eps)."""
    if eta is None:
        return eta_max(epsilon)
    require(
        "eta",
        eta,
        eta_condition_holds(eta, epsilon),
        f"0 < eta <= {eta_max(epsilon):.6g} (eq. eta for epsilon={epsilon})",
    )
    return float(eta)


@dataclass(frozen=True)
class Condition:
    """One sufficient condition: its name, whether it holds, and the numbers behind it."""

    name: str
    holds: bool
    detail: str


@dataclass(frozen=True)
class ConditionReport:
    """The conditions of one theorem for one set of gains."""

    theorem: str
    conditions: tuple[Condition, ...]
    eta: float

    @property
    def all_hold(self) -> bool:
        return all(c.holds for c in self.conditions)

    def as_dict(self) -> dict[str, bool]:
        return {c.name: c.holds for c in self.conditions}

    def violated(self) -> list[Condition]:
        return [c for c in self.conditions if not c.holds]

    def warn(self, stacklevel: int = 2) -> None:
        """Emit one TheoremConditionWarning listing the violated conditions, if any."""
        bad = self.violated()
        if bad:
            msg = "; ".join(f"{c.name} fails ({c.detail})" for c in bad)
            warnings.warn(
                f"{self.theorem}: sufficient conditions violated: {msg}. The run goes on; "
                "the theorem's guarantees and bounds may not apply.",
                TheoremConditionWarning,
                stacklevel=stacklevel,
            )

    def __str__(self) -> str:
        lines = [f"{self.theorem} (eta = {self.eta:.6g}):"]
        for c in self.conditions:
            lines.append(f"  [{'ok' if c.holds else 'FAILS'}] {c.name}: {c.detail}")
        return "\n".join(lines)


def _validate_common(speed_name: str, speed: float, omega_max: float) -> None:
    require(speed_name, speed, speed > 0, f"{speed_name} > 0 (m/s)")
    require("omega_max", omega_max, omega_max > 0, "omega_max > 0 (rad/s)")


def check_pursuit(
    gains: PursuitGains, evader_speed: float, omega_max: float, eta: float | None = None
) -> ConditionReport:
    """Theorem 2's conditions for ``gains`` against an evader of speed v_e (m/s), |omega_e| <=
    omega_max (rad/s). ``eta`` defaults to eta_max(eps)."""
    _validate_common("evader_speed", evader_speed, omega_max)
    eps, c0, c, k = gains.epsilon, gains.c0, gains.c, gains.k
    e = resolve_eta(eta, eps)
    c0s = c0_star(eps)
    k_min = c0 * omega_max / e
    conds = (
        Condition("c0 >= max(1, c0*)", c0 >= max(1.0, c0s), f"c0={c0:g}, c0*={c0s:.4g}"),
        Condition(
            "c > eps*v_e", c > eps * evader_speed, f"c={c:g}, eps*v_e={eps * evader_speed:g}"
        ),
        Condition("eta", eta_condition_holds(e, eps), f"eta={e:.4g}, eta_max={eta_max(eps):.4g}"),
        Condition("k > c0*omega_M/eta", k > k_min, f"k={k:g}, c0*omega_M/eta={k_min:.4g}"),
    )
    return ConditionReport("Theorem 2 (pursuit)", conds, e)


def check_evasion(
    gains: EvasionGains,
    pursuer_speed: float,
    omega_max: float,
    rho0: float,
    eta: float | None = None,
) -> ConditionReport:
    """Theorem 3's conditions for ``gains`` against a pursuer of speed v_p (m/s), |omega_p| <=
    omega_max (rad/s), from initial range rho0 (m). rho0 <= rho_min raises ValueError."""
    _validate_common("pursuer_speed", pursuer_speed, omega_max)
    require("rho0", rho0, rho0 > gains.rho_min, f"rho0 > rho_min = {gains.rho_min:g} (m)")
    eps, c0, c, k = gains.epsilon, gains.c0, gains.c, gains.k
    e = resolve_eta(eta, eps)
    c0s = c0_star(eps)
    c_min = (3.0 + 2.0 * eps) * pursuer_speed
    k_min = c0 * omega_max / e
    conds = (
        Condition("c0 >= c0*", c0 >= c0s, f"c0={c0:g}, c0*={c0s:.4g}"),
        Condition("c > (3+2eps)*v_p", c > c_min, f"c={c:g}, (3+2eps)*v_p={c_min:g}"),
        Condition("eta", eta_condition_holds(e, eps), f"eta={e:.4g}, eta_max={eta_max(eps):.4g}"),
        Condition("k > c0*omega_M/eta", k > k_min, f"k={k:g}, c0*omega_M/eta={k_min:.4g}"),
        Condition(
            "rho0 > rho_min", rho0 > gains.rho_min, f"rho0={rho0:g}, rho_min={gains.rho_min:g}"
        ),
    )
    return ConditionReport("Theorem 3 (evasion)", conds, e)


def conservative_pursuit_gains(
    epsilon: float, evader_speed: float, omega_max: float, margin: float = 1.5
) -> PursuitGains:
    """Gains that satisfy Theorem 2 by the paper's 'Gain selection' remark.

    c0 = max(1, c0*), eta = eps/(4 + 4 eps) so k = margin * 4 c0 (1 + eps) omega_M / eps, and
    c = margin * eps * v_e. ``margin`` > 1 (dimensionless) sets how far past each threshold.
    """
    _validate_common("evader_speed", evader_speed, omega_max)
    require("margin", margin, margin > 1.0, "margin > 1")
    c0 = max(1.0, c0_star(epsilon))
    k = margin * c0 * omega_max / eta_conservative(epsilon)
    return PursuitGains(epsilon=epsilon, c0=c0, c=margin * epsilon * evader_speed, k=k)


def conservative_evasion_gains(
    epsilon: float, pursuer_speed: float, omega_max: float, rho_min: float, margin: float = 1.5
) -> EvasionGains:
    """Gains that satisfy Theorem 3: c0 = max(1, c0*), c = margin (3 + 2 eps) v_p,
    k = margin * 4 c0 (1 + eps) omega_M / eps."""
    _validate_common("pursuer_speed", pursuer_speed, omega_max)
    require("margin", margin, margin > 1.0, "margin > 1")
    c0 = max(1.0, c0_star(epsilon))
    k = margin * c0 * omega_max / eta_conservative(epsilon)
    c = margin * (3.0 + 2.0 * epsilon) * pursuer_speed
    return EvasionGains(epsilon=epsilon, c0=c0, c=c, k=k, rho_min=rho_min)
