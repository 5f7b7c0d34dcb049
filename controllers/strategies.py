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
    KnotTurnRate   omega(t) through knots omega_i at t_i = i * knot_dt, held ("hold") or linearly
                   interpolated ("linear"), saturated at omega_bound: |omega| <= omega_bound by
                   construction (the falsifier's parametrised admissible input)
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
        off = math.inf if self.switch_off_time is None else self.switch_off_time
        return tanh_los_scalar_core(t, gamma, self.speed, self.gain, off)


def tanh_los_scalar_core(t: float, gamma: float, speed: float, gain: float, switch_off: float):
    """:meth:`TanhLOS.command_scalar` with the parameters as floats: (speed m/s, gain *
    tanh(gamma) rad/s) until ``switch_off`` (s; inf: never), then (speed, 0). Plain floats and
    the math module (the engines' compiled control step compiles this very function)."""
    if t > switch_off:
        return speed, 0.0
    return speed, gain * math.tanh(gamma)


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


KNOT_INTERPOLATIONS = ("hold", "linear")


def _knot_omega(knots: np.ndarray, knot_dt: float, bound: float, interpolation: str, t):
    """omega(t) (rad/s) through ``knots`` (..., K) at t_i = i knot_dt, saturated at +/-bound.

    ``t`` broadcasts against the leading axes of ``knots`` (one row of knots per episode).
    "hold": omega = knots[floor(t/knot_dt)]; "linear": linear between t_i and t_{i+1}. Beyond
    the last knot the last value is held; before 0 the first. The clip is what makes
    |omega| <= bound hold for any knot values (a convex combination of clipped values would
    too, but the clip also covers knots written by hand beyond the bound).
    """
    K = knots.shape[-1]
    s = np.clip(np.asarray(t, dtype=float) / knot_dt, 0.0, K - 1)
    i = np.minimum(np.floor(s).astype(np.intp), K - 1)
    if knots.ndim == 1:
        w0 = knots[i]
        w1 = knots[np.minimum(i + 1, K - 1)]
    else:
        rows = np.arange(knots.shape[0])
        i = np.broadcast_to(i, rows.shape)
        w0 = knots[rows, i]
        w1 = knots[rows, np.minimum(i + 1, K - 1)]
    w = w0 if interpolation == "hold" else w0 + (s - np.floor(s)) * (w1 - w0)
    return np.clip(w, -bound, bound)


@dataclass(frozen=True)
class KnotTurnRate:
    """Parametrised admissible turn rate at constant speed: the falsifier's opponent input.

    omega(t) = sat_{omega_bound}(interp(knots, t)) (rad/s), knots omega_i at t_i = i * knot_dt
    (s), i = 0..K-1, held piecewise constant ("hold") or linear between knots ("linear"); the
    last value is held after t_{K-1}. |omega(t)| <= omega_bound for every t and every knot
    vector (by the saturation), and the speed is the constant ``speed``, so the opponent meets
    the theorems' assumption whenever omega_bound <= omega_M.

    Attributes:
        speed: forward speed (m/s), > 0.
        knots: (omega_0, ..., omega_{K-1}) (rad/s), K >= 1.
        knot_dt: knot spacing (s), > 0.
        omega_max: saturation bound (rad/s), > 0 (the scenario's omega_M by default).
        interpolation: "hold" or "linear".
    """

    speed: float
    knots: tuple[float, ...]
    knot_dt: float
    omega_max: float
    interpolation: str = "hold"

    def __post_init__(self) -> None:
        require("speed", self.speed, self.speed > 0, "speed > 0 (m/s)")
        require("knot_dt", self.knot_dt, self.knot_dt > 0, "knot_dt > 0 (s)")
        require("omega_max", self.omega_max, self.omega_max > 0, "omega_max > 0 (rad/s)")
        if len(self.knots) < 1:
            raise ValueError("knots=(): allowed at least one knot (rad/s)")
        if self.interpolation not in KNOT_INTERPOLATIONS:
            raise ValueError(
                f"interpolation={self.interpolation!r}: allowed {', '.join(KNOT_INTERPOLATIONS)}"
            )
        for w in self.knots:
            require("knots", w, True, "finite turn rates (rad/s)")

    @property
    def omega_bound(self) -> float:
        return float(min(self.omega_max, max(abs(w) for w in self.knots)))

    def switch_times(self, t_final: float) -> list[float]:
        """Times (s) in (0, t_final) where omega or its slope jumps (the knot times)."""
        return [i * self.knot_dt for i in range(1, len(self.knots)) if i * self.knot_dt < t_final]

    def omega(self, t):
        w = _knot_omega(
            np.asarray(self.knots, dtype=float), self.knot_dt, self.omega_max,
            self.interpolation, t,
        )  # fmt: skip
        return w if np.ndim(w) else float(w)

    def command(self, t, rho, delta, gamma):
        return _const_like(rho, self.speed), self.omega(np.broadcast_to(t, np.shape(rho)))

    @staticmethod
    def stack(strategies: list[KnotTurnRate]) -> KnotTurnRateBatch:
        """One vectorised strategy for N episodes (row i for episode i). All must share
        speed, knot count, knot_dt and interpolation (what batches together)."""
        first = strategies[0]
        for s in strategies:
            if (s.speed, len(s.knots), s.knot_dt, s.interpolation) != (
                first.speed, len(first.knots), first.knot_dt, first.interpolation
            ):  # fmt: skip
                raise ValueError("KnotTurnRate.stack: speed, knots, knot_dt must agree")
        return KnotTurnRateBatch(
            speed=first.speed,
            knots=np.array([s.knots for s in strategies], dtype=float),
            knot_dt=first.knot_dt,
            omega_max=np.array([s.omega_max for s in strategies], dtype=float),
            interpolation=first.interpolation,
        )


@dataclass
class KnotTurnRateBatch:
    """N :class:`KnotTurnRate` inputs as arrays: knots (N, K) rad/s, omega_max (N,) rad/s.

    ``command(t, rho, ...)`` takes per-episode arrays of length N; :meth:`take` selects the
    rows of the episodes still running (the batch integrator compacts its arrays). The knots
    are saturated once here, so that holding or interpolating them stays within omega_max
    (a convex combination of values in [-w, w] is in [-w, w])."""

    speed: float
    knots: np.ndarray
    knot_dt: float
    omega_max: np.ndarray
    interpolation: str = "hold"

    def __post_init__(self) -> None:
        self.knots = np.clip(self.knots, -self.omega_max[:, None], self.omega_max[:, None])
        n, k = self.knots.shape
        self._flat = self.knots.ravel()
        self._base = np.arange(n) * k
        self._v = np.full(n, float(self.speed))

    def take(self, ix) -> KnotTurnRateBatch:
        out = object.__new__(KnotTurnRateBatch)  # rows of saturated knots: no clip again
        out.speed, out.knot_dt, out.interpolation = self.speed, self.knot_dt, self.interpolation
        out.knots, out.omega_max = self.knots[ix], self.omega_max[ix]
        n, k = out.knots.shape
        out._flat, out._base, out._v = out.knots.ravel(), np.arange(n) * k, self._v[ix]
        return out

    def command(self, t, rho, delta, gamma):
        n, k = self.knots.shape
        s = np.clip(np.asarray(t, dtype=float) / self.knot_dt, 0.0, k - 1)
        i = s.astype(np.intp)  # floor, s >= 0
        w = self._flat[self._base + i]
        if self.interpolation == "linear":
            w1 = self._flat[self._base + np.minimum(i + 1, k - 1)]
            w = w + (s - i) * (w1 - w)
        return self._v, w
