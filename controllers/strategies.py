"""Opponent strategies: constant forward speed and a turn-rate profile.

Every strategy is a policy with the same interface as the laws:
``command(t, rho, delta, gamma) -> (v m/s, omega rad/s)`` on the relative polar errors of eq. (2)
(continuous representatives), vectorised over numpy arrays. ``omega_bound`` (rad/s) is the
largest |omega| the strategy can produce; the theorems need it below the known omega_M.

Strategies (section 5 of the paper first):
    Sinusoids      omega(t) = sum_i A_i sin(w_i t) + sum_j B_j cos(w_j t)
                   pursuit case 1: 1.4 sin(0.7 t) - 0.6 cos(0.5 t); case 2: sin(0.55 t)
    TanhLOS        omega_p = gain * tanh(gamma) for t <= switch_off_time, else 0
                   evasion case 1 (never switched off) and case 2 (off after 40 s)
    ConstantTurn   omega = omega0
    BangBang       omega = +amplitude / -amplitude, switching every half period
    RandomSmooth   seeded random sum of sinusoids, |omega| <= omega_max by construction
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.validation import require


def _const_like(x, value: float):
    return np.full(np.shape(x), value, dtype=float) if np.ndim(x) else float(value)


@dataclass(frozen=True)
class Sinusoids:
    """omega(t) = sum A sin(w t) + sum B cos(w t) (rad/s) at constant speed (m/s).

    Attributes:
        speed: forward speed (m/s), > 0.
        sin_terms: ((A rad/s, w rad/s), ...).
        cos_terms: ((B rad/s, w rad/s), ...).
    """

    speed: float
    sin_terms: tuple[tuple[float, float], ...] = ()
    cos_terms: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        require("speed", self.speed, self.speed > 0, "speed > 0 (m/s)")

    @property
    def omega_bound(self) -> float:
        return float(sum(abs(a) for a, _ in self.sin_terms + self.cos_terms))

    def omega(self, t):
        t = np.asarray(t, dtype=float)
        w = np.zeros_like(t)
        for a, f in self.sin_terms:
            w = w + a * np.sin(f * t)
        for b, f in self.cos_terms:
            w = w + b * np.cos(f * t)
        return w if w.ndim else float(w)

    def command(self, t, rho, delta, gamma):
        return _const_like(rho, self.speed), self.omega(np.broadcast_to(t, np.shape(rho)))


@dataclass(frozen=True)
class TanhLOS:
    """Pursuer turning omega_p = gain * tanh(gamma) (rad/s) until ``switch_off_time`` (s)."""

    speed: float
    gain: float = 1.0
    switch_off_time: float | None = None

    def __post_init__(self) -> None:
        require("speed", self.speed, self.speed > 0, "speed > 0 (m/s)")

    @property
    def omega_bound(self) -> float:
        return abs(self.gain)

    def command(self, t, rho, delta, gamma):
        w = self.gain * np.tanh(gamma)
        if self.switch_off_time is not None:
            w = np.where(np.asarray(t) <= self.switch_off_time, w, 0.0)
        w = w if np.ndim(w) else float(w)
        return _const_like(rho, self.speed), w

    def command_scalar(self, t, rho, delta, gamma) -> tuple[float, float]:
        """:meth:`command` for Python floats (the simulation hot loop)."""
        if self.switch_off_time is not None and t > self.switch_off_time:
            return self.speed, 0.0
        return self.speed, self.gain * math.tanh(gamma)


@dataclass(frozen=True)
class ConstantTurn:
    """Constant turn rate omega0 (rad/s) at constant speed (m/s)."""

    speed: float
    omega0: float = 0.0

    def __post_init__(self) -> None:
        require("speed", self.speed, self.speed > 0, "speed > 0 (m/s)")

    @property
    def omega_bound(self) -> float:
        return abs(self.omega0)

    def command(self, t, rho, delta, gamma):
        return _const_like(rho, self.speed), _const_like(rho, self.omega0)


@dataclass(frozen=True)
class BangBang:
    """Square-wave turn rate +/-amplitude (rad/s), period (s), starting positive at t=0."""

    speed: float
    amplitude: float
    period: float

    def __post_init__(self) -> None:
        require("speed", self.speed, self.speed > 0, "speed > 0 (m/s)")
        require("period", self.period, self.period > 0, "period > 0 (s)")

    @property
    def omega_bound(self) -> float:
        return abs(self.amplitude)

    def command(self, t, rho, delta, gamma):
        t = np.broadcast_to(np.asarray(t, dtype=float), np.shape(rho))
        sign = np.where(np.mod(t, self.period) < 0.5 * self.period, 1.0, -1.0)
        w = self.amplitude * sign
        return _const_like(rho, self.speed), (w if w.ndim else float(w))


@dataclass(frozen=True)
class RandomSmooth:
    """Seeded smooth random turn rate: a sum of ``n_terms`` sinusoids with random frequencies
    in (0, max_frequency] rad/s and phases, amplitudes scaled so |omega| <= omega_max (rad/s)."""

    speed: float
    omega_max: float
    seed: int = 0
    n_terms: int = 5
    max_frequency: float = 1.0
    _amp: np.ndarray = field(init=False, repr=False, compare=False)
    _freq: np.ndarray = field(init=False, repr=False, compare=False)
    _phase: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require("speed", self.speed, self.speed > 0, "speed > 0 (m/s)")
        require("omega_max", self.omega_max, self.omega_max >= 0, "omega_max >= 0 (rad/s)")
        require("n_terms", self.n_terms, self.n_terms >= 1, "n_terms >= 1")
        require("max_frequency", self.max_frequency, self.max_frequency > 0, "> 0 (rad/s)")
        rng = np.random.default_rng(self.seed)
        amp = rng.uniform(0.2, 1.0, self.n_terms)
        amp *= self.omega_max / amp.sum()
        object.__setattr__(self, "_amp", amp)
        object.__setattr__(self, "_freq", rng.uniform(0.05, 1.0, self.n_terms) * self.max_frequency)
        object.__setattr__(self, "_phase", rng.uniform(0.0, 2 * np.pi, self.n_terms))

    @property
    def omega_bound(self) -> float:
        return float(self._amp.sum())

    def omega(self, t):
        t = np.asarray(t, dtype=float)
        w = np.sum(self._amp * np.sin(np.multiply.outer(t, self._freq) + self._phase), axis=-1)
        return w if w.ndim else float(w)

    def command(self, t, rho, delta, gamma):
        return _const_like(rho, self.speed), self.omega(np.broadcast_to(t, np.shape(rho)))
