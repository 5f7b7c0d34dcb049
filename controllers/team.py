"""How one evader reacts to several pursuers (issue 21): the threat rules.

The paper treats one pursuer against one evader. With N pursuers, Theorem 2 still applies to
every pursuer on its own pair (it asks nothing of the evader but |omega_e| <= omega_M at a
constant speed), but the evader's law (Theorem 3) or scripted strategy needs one set of polar
errors (rho, delta, gamma) to react to. No theorem covers either rule below; the tool measures
them.

State: the polar errors of every pair i = 0..N-1 (eq. (2), continuous representatives):
rho_i (m), delta_i (rad), gamma_i (rad).

Rules (``THREAT_RULES``):

``nearest``
    The evader reacts to one pursuer, the *target*: at t = 0 the nearest one (the lowest
    index on a tie); afterwards it switches to pursuer j only when
    rho_j < (1 - h) rho_target, with the hysteresis h (``hysteresis``, dimensionless,
    0 <= h < 1). Between switches the law is smooth in the state, so an integrator can locate
    each switch as an event; the hysteresis keeps two pursuers at nearly equal range from
    making the evader chatter between them.
``weighted``
    The evader's command is the range-weighted mean of the commands its law (or strategy)
    gives against each pursuer: u = sum_i w_i u_i / sum_i w_i with w_i = rho_i^-2 (1/m^2),
    for u = v (m/s) and omega (rad/s). Smooth wherever every rho_i > 0; the nearest threat
    dominates as its range shrinks.
"""

from __future__ import annotations

import numpy as np

THREAT_RULES = ("nearest", "weighted")


def nearest_target(rho, current: int | None, hysteresis: float) -> int:
    """The pursuer the evader reacts to under the ``nearest`` rule.

    Args:
        rho: ranges rho_i (m), shape (N,).
        current: the present target, or None at t = 0 (then the nearest, lowest index on a tie).
        hysteresis: h, 0 <= h < 1: switch to j only when rho_j < (1 - h) rho_current.
    Returns:
        the target's index.
    """
    rho = np.asarray(rho, dtype=float)
    best = int(np.argmin(rho))
    if current is None:
        return best
    return best if rho[best] < (1.0 - hysteresis) * rho[current] else int(current)


def switch_margins(rho, current: int, hysteresis: float):
    """rho_j - (1 - h) rho_current for every j (m): the event functions of the ``nearest``
    rule (a zero crossing downwards is a switch; the entry of ``current`` itself is h rho > 0)."""
    rho = np.asarray(rho, dtype=float)
    return rho - (1.0 - hysteresis) * rho[..., current : current + 1]


def range_weights(rho):
    """w_i = rho_i^-2 (1/m^2), normalised to sum 1 along the last axis: the ``weighted`` rule."""
    w = 1.0 / np.square(np.asarray(rho, dtype=float))
    return w / np.sum(w, axis=-1, keepdims=True)


def weighted_command(v, w, rho):
    """(v, omega) of the ``weighted`` rule from the per-pursuer commands v_i (m/s), w_i
    (rad/s) and ranges rho_i (m), each of shape (..., N)."""
    weights = range_weights(rho)
    return np.sum(weights * v, axis=-1), np.sum(weights * w, axis=-1)


__all__ = ["THREAT_RULES", "nearest_target", "range_weights", "switch_margins", "weighted_command"]
