"""Verdicts: did each guarantee of Theorem 2 or 3 hold on a sampled run? Pure numpy.

A *verdict* compares a sampled signal of one run with one of the theorem's explicit bounds
(controllers.bounds) and returns a :class:`Verdict`:

    margin                signed distance to the bound at the worst sample, in the bound's
                          unit (m, s, rad, m/s): >= 0 where the bound is respected
    worst_time            s, the sample with the smallest margin
    first_violation_time  s, the first sample with a negative margin (None: none)
    value, bound          the signal and the bound at worst_time (relation: '<=' or '>=')
    within                the comparison's outcome (margin >= -tolerance)
    holds                 the verdict: ``within`` where the theorem applies (kind
                          "guarantee"), None where it does not (kind "comparison": the same
                          formula evaluated, not a guarantee) or where the formula is not
                          defined (kind "unavailable")

Guarantees (keys of :func:`pursuit_verdicts` / :func:`evasion_verdicts`):

Theorem 2 (pursuit), with gt = gamma_tilde (eq. 5b) and bounds b = PursuitBounds:
    capture_by_T2          capture time <= T2                                      (eq. T1)
    max_range              max_t rho(t) <= rho0 + ...                         (eq. bound_rho)
    range_majorant         rho(t) <= rho_bar(t) for t < T2                     (eq. rho_bar)
    gamma_tilde_majorant   |gt(t)| <= e^{-kt}|gt0| + c0 omega_M/k (1 - e^{-kt})
                                                                       (eq. tilde_gamma_bound)
    gamma_tilde_bound      max_t |gt(t)| <= max{|gt0|, c0 omega_M/k}   (eq. bound_tilde_gamma)
    speed_bounds           (1+eps) v_e <= v_p(t) < sqrt(2)(1+eps) v_e          (eq. bound_vp)
Theorem 3 (evasion), bounds b = EvasionBounds:
    range_minorant         rho(t) >= rho_lower(t)                               (eq. safety)
    safety_margin          rho(t) > rho_min for all t                           (Theorem 3)
    speed_bounds           (1+eps) v_p <= v_e(t) < sqrt(2)(1+eps) v_p          (eq. bound_ve)

The comparison is made on the run's samples; a sample within ``NUMERIC_TOL`` (relative to
the bound's magnitude, at least 1) of its bound counts as within: that is the floating-point
resolution of the bounds, which are tight at t = 0 (rho_bar(0) = rho0, the majorant at 0 is
|gt0|), not a modelling tolerance.

Hypotheses on the realised run (:func:`opponent_hypotheses`): the opponent's largest |omega|
against omega_M and its speed against the constant speed the law assumes, each with a stated
relative tolerance.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

#: Relative floating-point resolution of a comparison (see module docstring).
NUMERIC_TOL = 1e-9

KINDS = ("guarantee", "comparison", "unavailable")


@dataclass(frozen=True)
class Verdict:
    """One guarantee on one run (see module docstring). Units in ``unit``."""

    name: str
    label: str  # human name, e.g. "max-range bound"
    kind: str  # "guarantee" | "comparison" | "unavailable"
    holds: bool | None
    within: bool | None
    margin: float | None
    unit: str
    worst_time: float | None
    first_violation_time: float | None
    value: float | None
    bound: float | None
    relation: str  # "<=" or ">="
    note: str | None = None

    @property
    def broken(self) -> bool:
        """A guarantee (the theorem applies) that did not hold."""
        return self.holds is False

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("name")
        return {k: _clean(v) for k, v in d.items()}


def _clean(v):
    if isinstance(v, float | np.floating):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _tol(bound_scale: float) -> float:
    return NUMERIC_TOL * max(1.0, abs(float(bound_scale)))


def _kind(applies: bool, available: bool) -> str:
    if not available:
        return "unavailable"
    return "guarantee" if applies else "comparison"


def _unavailable(name: str, label: str, unit: str, relation: str, note: str) -> Verdict:
    return Verdict(
        name, label, "unavailable", None, None, None, unit, None, None, None, None, relation, note
    )


def signal_verdict(
    name: str,
    label: str,
    t: np.ndarray,
    value: np.ndarray,
    bound: np.ndarray | float,
    relation: str,
    unit: str,
    applies: bool,
    note: str | None = None,
) -> Verdict:
    """value(t) <= bound(t) (relation '<=') or >= (relation '>=') at every sample where the
    bound is finite. Margin = bound - value ('<=') or value - bound ('>='), minimised over t."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(value, dtype=float)
    b = np.broadcast_to(np.asarray(bound, dtype=float), v.shape)
    ok = np.isfinite(b) & np.isfinite(v)
    if not ok.any():
        return _unavailable(name, label, unit, relation, note or "bound not defined on the run")
    m = np.where(ok, (b - v) if relation == "<=" else (v - b), np.inf)
    i = int(np.argmin(m))
    tol = _tol(float(np.max(np.abs(b[ok]))))
    bad = np.flatnonzero(m < -tol)
    within = bad.size == 0
    return Verdict(
        name,
        label,
        _kind(applies, True),
        within if applies else None,
        within,
        float(m[i]),
        unit,
        float(t[i]),
        float(t[bad[0]]) if bad.size else None,
        float(v[i]),
        float(b[i]),
        relation,
        note,
    )


def capture_verdict(
    T2: float | None, capture_time: float | None, t_end: float, applies: bool
) -> Verdict:
    """Capture time <= T2 (s). Not captured by the run's end t_end: broken if t_end >= T2
    (first violation at T2), undecided (holds None) if the run stopped earlier."""
    name, label = "capture_by_T2", "capture by T2"
    if T2 is None or not math.isfinite(T2):
        return _unavailable(name, label, "s", "<=", "T2 not defined (eta <= c0 omega_M/k)")
    kind = _kind(applies, True)
    if capture_time is not None:
        m = T2 - capture_time
        within = m >= -_tol(T2)
        return Verdict(
            name,
            label,
            kind,
            within if applies else None,
            within,
            m,
            "s",
            capture_time,
            None if within else T2,
            capture_time,
            T2,
            "<=",
        )
    if t_end >= T2:
        m = T2 - t_end
        return Verdict(
            name,
            label,
            kind,
            False if applies else None,
            False,
            m,
            "s",
            t_end,
            T2,
            t_end,
            T2,
            "<=",
            "not captured by T2",
        )
    return Verdict(
        name,
        label,
        kind,
        None,
        None,
        None,
        "s",
        None,
        None,
        None,
        T2,
        "<=",
        f"undecided: the run ended at {t_end:.4g} s < T2 without capture",
    )


def speed_verdict(
    t: np.ndarray, v: np.ndarray, v_min: float, v_max: float, applies: bool, who: str
) -> Verdict:
    """v_min <= v(t) < v_max (m/s): margin min over t of min(v - v_min, v_max - v)."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    lo, hi = v - v_min, v_max - v
    m = np.minimum(lo, hi)
    i = int(np.argmin(m))
    bad = np.flatnonzero(m < -_tol(v_max))
    within = bad.size == 0
    upper = hi[i] < lo[i]
    return Verdict(
        "speed_bounds",
        f"{who} speed bounds",
        _kind(applies, True),
        within if applies else None,
        within,
        float(m[i]),
        "m/s",
        float(t[i]),
        float(t[bad[0]]) if bad.size else None,
        float(v[i]),
        v_max if upper else v_min,
        "<=" if upper else ">=",
    )


def pursuit_verdicts(
    b,
    t: np.ndarray,
    rho: np.ndarray,
    gamma_tilde: np.ndarray,
    v_p: np.ndarray,
    capture_time: float | None,
    applies: bool,
) -> dict[str, Verdict]:
    """Theorem 2's guarantees on a run; ``b`` is a controllers.bounds.PursuitBounds.

    ``t`` (s), ``rho`` (m), ``gamma_tilde`` (rad, eq. 5b), ``v_p`` (m/s, the pursuer's speed)
    are the run's samples, up to capture or the end; ``capture_time`` (s) or None.
    """
    t = np.asarray(t, dtype=float)
    rho = np.asarray(rho, dtype=float)
    agt = np.abs(np.asarray(gamma_tilde, dtype=float))
    out = [capture_verdict(b.T2, capture_time, float(t[-1]), applies)]
    if math.isfinite(b.max_range):
        i = int(np.argmax(rho))
        out.append(
            signal_verdict(
                "max_range",
                "max-range bound",
                t[i : i + 1],
                rho[i : i + 1],
                b.max_range,
                "<=",
                "m",
                applies,
            )
        )
        v = out[-1]
        bad = np.flatnonzero(rho > b.max_range + _tol(b.max_range))
        out[-1] = _replace(v, first_violation_time=float(t[bad[0]]) if bad.size else None)
    else:
        out.append(_unavailable("max_range", "max-range bound", "m", "<=", "k = 0"))
    if b.T2 is not None:
        out.append(
            signal_verdict(
                "range_majorant",
                "range majorant rho_bar(t)",
                t,
                rho,
                b.rho_bar(t),
                "<=",
                "m",
                applies,
            )
        )
    else:
        out.append(
            _unavailable(
                "range_majorant",
                "range majorant rho_bar(t)",
                "m",
                "<=",
                "T1 not defined (eta <= c0 omega_M/k)",
            )
        )
    if b.k > 0:
        out.append(
            signal_verdict(
                "gamma_tilde_majorant",
                "gamma_tilde majorant",
                t,
                agt,
                b.gamma_tilde_majorant(t),
                "<=",
                "rad",
                applies,
            )
        )
        i = int(np.argmax(agt))
        v = signal_verdict(
            "gamma_tilde_bound",
            "gamma_tilde bound",
            t[i : i + 1],
            agt[i : i + 1],
            b.max_gamma_tilde,
            "<=",
            "rad",
            applies,
        )
        bad = np.flatnonzero(agt > b.max_gamma_tilde + _tol(b.max_gamma_tilde))
        out.append(_replace(v, first_violation_time=float(t[bad[0]]) if bad.size else None))
    else:
        for n, lab in (
            ("gamma_tilde_majorant", "gamma_tilde majorant"),
            ("gamma_tilde_bound", "gamma_tilde bound"),
        ):
            out.append(_unavailable(n, lab, "rad", "<=", "k = 0"))
    out.append(speed_verdict(t, v_p, b.speed_min, b.speed_max, applies, "pursuer"))
    return {v.name: v for v in out}


def evasion_verdicts(
    b, t: np.ndarray, rho: np.ndarray, v_e: np.ndarray, applies: bool
) -> dict[str, Verdict]:
    """Theorem 3's guarantees on a run; ``b`` is a controllers.bounds.EvasionBounds.

    ``t`` (s), ``rho`` (m), ``v_e`` (m/s, the evader's speed) are the run's samples.
    """
    t = np.asarray(t, dtype=float)
    rho = np.asarray(rho, dtype=float)
    out = []
    lo = b.rho_lower(t)
    if np.isfinite(lo).any():
        out.append(
            signal_verdict(
                "range_minorant", "safety lower bound rho_lower(t)", t, rho, lo, ">=", "m", applies
            )
        )
    else:
        why = "nu = c - (3+2eps) v_p <= 0" if b.r_lower is None else "eta <= c0 omega_M/k"
        out.append(
            _unavailable("range_minorant", "safety lower bound rho_lower(t)", "m", ">=", why)
        )
    # rho > rho_min is strict: a sample at rho_min is a breach (the runners stop there).
    v = signal_verdict(
        "safety_margin", "safety margin rho > rho_min", t, rho, b.rho_min, ">=", "m", applies
    )
    bad = np.flatnonzero(rho <= b.rho_min)
    if bad.size and v.within:
        v = _replace(v, within=False, holds=False if applies else None)
    if bad.size:
        v = _replace(v, first_violation_time=float(t[bad[0]]))
    out.append(v)
    out.append(speed_verdict(t, v_e, b.speed_min, b.speed_max, applies, "evader"))
    return {v.name: v for v in out}


def _replace(v: Verdict, **kw) -> Verdict:
    d = asdict(v)
    d.update(kw)
    return Verdict(**d)


@dataclass(frozen=True)
class Hypothesis:
    """One assumption of a theorem, checked on the run (``value`` against ``limit``)."""

    name: str
    holds: bool
    value: float | None
    limit: float | None
    margin: float | None
    unit: str
    detail: str

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("name")
        return {k: _clean(v) for k, v in d.items()}


def opponent_hypotheses(
    v_opp: np.ndarray,
    w_opp: np.ndarray,
    speed_assumed: float,
    omega_M: float,
    tolerance: float,
    source: str,
) -> list[Hypothesis]:
    """The opponent's realised max |omega| <= omega_M (1 + tolerance) and its speed within
    ``tolerance`` (relative) of the constant speed the law assumes.

    ``v_opp`` (m/s), ``w_opp`` (rad/s) are the opponent's samples; ``source`` says which
    signal they are (for the message).
    """
    w = np.abs(np.asarray(w_opp, dtype=float))
    v = np.asarray(v_opp, dtype=float)
    w_max = float(np.max(w)) if w.size else 0.0
    lim_w = omega_M * (1.0 + tolerance)
    dv = np.abs(v - speed_assumed)
    i = int(np.argmax(dv)) if dv.size else 0
    dv_max = float(dv[i]) if dv.size else 0.0
    lim_v = tolerance * speed_assumed
    return [
        Hypothesis(
            "opponent_turn_rate",
            w_max <= lim_w,
            w_max,
            omega_M,
            omega_M - w_max,
            "rad/s",
            f"opponent's max |omega| ({source}) {w_max:.4g} rad/s vs omega_M = {omega_M:g} rad/s"
            f" (tolerance {tolerance:g} relative)",
        ),
        Hypothesis(
            "opponent_speed_constant",
            dv_max <= lim_v,
            float(v[i]) if v.size else None,
            speed_assumed,
            lim_v - dv_max,
            "m/s",
            f"opponent's speed ({source}) departs from the assumed {speed_assumed:g} m/s by "
            f"up to {dv_max:.3g} m/s (tolerance {tolerance:g} relative)",
        ),
    ]
