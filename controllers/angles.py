"""Relative polar errors of two planar poses, eq. (2), as continuous representatives.

State: pursuer pose (x_p, y_p, theta_p) and evader pose (x_e, y_e, theta_e), in m and rad.
Output: range rho (m), relative polar angle delta (rad), line-of-sight angle gamma (rad)::

    rho   = |p_p - p_e|
    delta = atan2(y_p - y_e, x_p - x_e) + pi - theta_e
    gamma = delta + theta_e - theta_p

The paper reads every angle as a continuous representative on the universal cover of the
circle (footnote to eq. (2)): the laws use tanh(c0 * delta), so delta = 2 pi is *not*
delta = 0. Initial values are wrapped to (-pi, pi]; afterwards :class:`PolarTracker` picks
the representative closest to the previous one (unwrapping), so a trajectory that circles
the opponent accumulates its turns in delta and gamma. For evasion phi = gamma - pi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * np.pi

#: Values within this distance (rad) of -pi are taken as +pi when wrapping. The paper's
#: pursuit case 2 starts at gamma0 = pi exactly; floating-point rounding of the pose
#: arithmetic can land on -pi - 1e-16 or -pi + 1e-16, which would reverse the first turn.
WRAP_SNAP_RAD = 1e-9


def wrap_to_pi(angle):
    """Wrap angle(s) in rad to (-pi, pi]; values within WRAP_SNAP_RAD of -pi map to +pi."""
    if type(angle) is float:  # a Python float: the same arithmetic, ~10x faster
        w = (angle + math.pi) % TWO_PI - math.pi  # float % is np.mod: fmod, sign of TWO_PI
        return w + TWO_PI if w <= -math.pi + WRAP_SNAP_RAD else w
    a = np.asarray(angle, dtype=float)
    w = np.mod(a + np.pi, TWO_PI) - np.pi  # in [-pi, pi)
    w = np.where(w <= -np.pi + WRAP_SNAP_RAD, w + TWO_PI, w)
    return w if w.ndim else float(w)


def polar_errors_wrapped(pursuer_pose, evader_pose):
    """(rho, delta, gamma) of eq. (2) with delta and gamma each wrapped to (-pi, pi].

    Poses are (..., 3) arrays (x m, y m, theta rad). This is the initial-value convention.
    Two tuples (one pose pair, e.g. a scenario's start) return Python floats.
    """
    if type(pursuer_pose) is tuple and type(evader_pose) is tuple:
        # one pose pair: the same operations on floats (~10x faster than 0-d arrays)
        (xp, yp, thp), (xe, ye, the) = pursuer_pose, evader_pose
        dx, dy = float(xp) - float(xe), float(yp) - float(ye)
        delta = wrap_to_pi(float(np.arctan2(dy, dx)) + math.pi - float(the))
        return float(np.hypot(dx, dy)), delta, wrap_to_pi(delta + float(the) - float(thp))
    p = np.asarray(pursuer_pose, dtype=float)
    e = np.asarray(evader_pose, dtype=float)
    dx = p[..., 0] - e[..., 0]
    dy = p[..., 1] - e[..., 1]
    rho = np.hypot(dx, dy)
    delta = wrap_to_pi(np.arctan2(dy, dx) + np.pi - e[..., 2])
    gamma = wrap_to_pi(delta + e[..., 2] - p[..., 2])
    return rho, delta, gamma


@dataclass(frozen=True)
class PolarErrors:
    """Relative polar errors: range rho (m), polar angle delta (rad), LOS angle gamma (rad)."""

    rho: float
    delta: float
    gamma: float

    @property
    def phi(self) -> float:
        """Evasion error phi = gamma - pi (rad), eq. above (95)."""
        return self.gamma - np.pi


class PolarTracker:
    """Unwraps (delta, gamma) across successive calls.

    The first call wraps delta and gamma to (-pi, pi] independently; each later call returns
    the 2 pi-representatives nearest the previous ones. Call it at a rate at which neither
    angle moves by pi or more between calls (any control rate above a few Hz here).
    """

    def __init__(self) -> None:
        self._delta: float | None = None
        self._gamma: float | None = None

    def reset(self) -> None:
        self._delta = None
        self._gamma = None

    def __call__(self, pursuer_pose, evader_pose) -> PolarErrors:
        """PolarErrors of poses (x m, y m, theta rad), continuing the previous call's branch."""
        xp, yp, thp = (float(v) for v in pursuer_pose)
        xe, ye, the = (float(v) for v in evader_pose)
        return PolarErrors(*self.update(xp, yp, thp, xe, ye, the))

    def update(
        self, xp: float, yp: float, thp: float, xe: float, ye: float, the: float
    ) -> tuple[float, float, float]:
        """(rho, delta, gamma) from plain floats: the form used in the simulation hot loop
        (no numpy scalars, no allocation beyond the tuple)."""
        dx = xp - xe
        dy = yp - ye
        rho = math.hypot(dx, dy)
        delta_raw = math.atan2(dy, dx) + math.pi - the
        gamma_raw = delta_raw + the - thp
        if self._delta is None:
            d = wrap_to_pi(delta_raw)
            g = wrap_to_pi(gamma_raw)
        else:
            # The representative nearest the previous value (Python's float % keeps the
            # divisor's sign, like numpy.mod).
            d0, g0 = self._delta, self._gamma
            d = d0 + ((delta_raw - d0 + math.pi) % TWO_PI - math.pi)
            g = g0 + ((gamma_raw - g0 + math.pi) % TWO_PI - math.pi)
        self._delta = d
        self._gamma = g
        return rho, d, g
