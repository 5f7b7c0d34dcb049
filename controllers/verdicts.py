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

Where a run has a dense output (the kinematic reference), extremes and first crossings are
located between the samples (:func:`_refine`: zoom search around the smallest local minima
of the sampled margin); ``resolution_s`` says which (0) or the sample spacing. A worst margin
that is the bound's tie at t = 0 by construction is flagged ``tight_at_start``.

On a physical run each guarantee gets an outcome (:func:`classify`) against the model
hypotheses of :func:`execution_hypotheses` (the agent's unicycle does what its law
commands): "held", "assumption_failed" (a hypothesis failed at or before the break) or
"counterexample" (every hypothesis held up to the break).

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
    #: s between the instants compared: 0.0 where extremes and crossings were located on a
    #: dense output between the samples, else the sample spacing (MuJoCo: the control step)
    resolution_s: float | None = None
    #: the worst margin is the tie at t = 0 that the bound has by construction (rho_bar(0) =
    #: rho0, the majorant at 0 is |gt0|, ...): not a measured margin of 0
    tight_at_start: bool = False
    #: on a physical run (see :func:`classify`): "held" | "assumption_failed" |
    #: "counterexample"; None where the theorem does not apply or it is undecided
    outcome: str | None = None
    #: the run's failed model hypotheses: ({name, first_failed_time, before_break}, ...)
    failed_assumptions: tuple = ()

    @property
    def broken(self) -> bool:
        """A guarantee (the theorem applies) that did not hold."""
        return self.holds is False

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("name")
        d["failed_assumptions"] = [
            {k: _clean(x) for k, x in a.items()} for a in self.failed_assumptions
        ]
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


#: Local minima of the sampled margin refined on a dense output (the smallest ones).
REFINE_CANDIDATES = 8
#: Zoom search on a dense output: each level evaluates REFINE_POINTS instants across the
#: bracket (all candidates in one call) and keeps the two spacings around the best (or the
#: first crossing); REFINE_LEVELS levels shrink a two-sample bracket by (REFINE_POINTS - 1)
#: / 2 each, 0.02 s to ~1e-8 s with the defaults (a margin at a smooth minimum is then
#: exact to ~1e-14 of its curvature).
REFINE_POINTS = 25
REFINE_LEVELS = 6


def _zoom_min(f, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum of f on each bracket [a_i, b_i] by zoom search: (t, f(t))."""
    a, b = a.astype(float), b.astype(float)
    u = np.linspace(0.0, 1.0, REFINE_POINTS)
    for _ in range(REFINE_LEVELS):
        X = a[:, None] + (b - a)[:, None] * u[None, :]
        F = f(X.ravel()).reshape(X.shape)
        k = np.argmin(F, axis=1)
        h = (b - a) / (REFINE_POINTS - 1)
        c = X[np.arange(len(a)), k]
        a, b = np.maximum(c - h, a), np.minimum(c + h, b)
    X = a[:, None] + (b - a)[:, None] * u[None, :]
    F = f(X.ravel()).reshape(X.shape)
    k = np.argmin(F, axis=1)
    r = np.arange(len(a))
    return X[r, k], F[r, k]


def _zoom_crossing(f, a: float, b: float, level: float) -> float:
    """The first time in [a, b] where f drops below ``level`` (f(a) >= level > f(b)), to
    the zoom search's resolution; the returned instant is below the level."""
    u = np.linspace(0.0, 1.0, REFINE_POINTS)
    for _ in range(REFINE_LEVELS):
        X = a + (b - a) * u
        below = np.flatnonzero(f(X) < level)
        if below.size == 0:  # not resolved at this level: keep the right end
            return b
        k = int(below[0])
        if k == 0:
            return float(X[0])
        a, b = float(X[k - 1]), float(X[k])
    return b


def _refine(t, m, margin_at, tol):
    """(worst margin, its time, first violation time or None) of the margin m(t) from the
    samples (t, m) and, with ``margin_at(times) -> margins`` (a dense output), between
    them: the REFINE_CANDIDATES smallest local minima of the sampled margin are located by
    zoom search over their two neighbouring intervals, and the first crossing below -tol
    likewise in the interval that holds it."""
    i = int(np.argmin(m))
    worst, t_worst = float(m[i]), float(t[i])
    bad = np.flatnonzero(m < -tol)
    first = float(t[bad[0]]) if bad.size else None
    if margin_at is None or t.size < 2:
        return worst, t_worst, first
    n = t.size
    mm = np.where(np.isfinite(m), m, np.inf)
    left = np.concatenate(([np.inf], mm[:-1]))
    right = np.concatenate((mm[1:], [np.inf]))
    loc = np.flatnonzero((mm <= left) & (mm <= right) & np.isfinite(mm))
    loc = loc[np.argsort(mm[loc], kind="stable")[:REFINE_CANDIDATES]]
    a = t[np.maximum(loc - 1, 0)]
    b = t[np.minimum(loc + 1, n - 1)]

    def f(x):
        return np.asarray(margin_at(np.asarray(x, dtype=float)), dtype=float)

    tm, fm = _zoom_min(f, a, b)
    k = int(np.argmin(fm))
    if fm[k] < worst:
        worst, t_worst = float(fm[k]), float(tm[k])
    # first crossing: the earliest sampled violation, or a dip between samples
    starts = []
    if bad.size:
        j = int(bad[0])
        starts.append((t[j - 1] if j > 0 else t[0], t[j]))
    for q in np.flatnonzero(fm < -tol):
        j = int(np.searchsorted(t, tm[q], side="right")) - 1  # sample at or before the dip
        starts.append((t[j], tm[q]))
    if starts:
        a0, b0 = min(starts, key=lambda ab: ab[1])
        if f(np.array([a0]))[0] < -tol:
            first = float(a0)  # already below at the interval's start (t = 0)
        else:
            first = float(_zoom_crossing(f, float(a0), float(b0), -tol))
    return worst, t_worst, first


def _resolution(t: np.ndarray, margin_at) -> float | None:
    if margin_at is not None:
        return 0.0
    return float(np.max(np.diff(t))) if t.size > 1 else None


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
    at=None,
) -> Verdict:
    """value(t) <= bound(t) (relation '<=') or >= (relation '>=') at every sample where the
    bound is finite. Margin = bound - value ('<=') or value - bound ('>='), minimised over t.

    ``at(times) -> (value, bound)`` (optional): the same signal and bound on a dense output,
    for extremes and crossings between the samples (:func:`_refine`)."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(value, dtype=float)
    b = np.broadcast_to(np.asarray(bound, dtype=float), v.shape)
    ok = np.isfinite(b) & np.isfinite(v)
    if not ok.any():
        return _unavailable(name, label, unit, relation, note or "bound not defined on the run")
    m = np.where(ok, (b - v) if relation == "<=" else (v - b), np.inf)
    tol = _tol(float(np.max(np.abs(b[ok]))))
    margin_at = None
    if at is not None:

        def margin_at(x):
            vx, bx = (np.broadcast_to(np.asarray(a, dtype=float), np.shape(x)) for a in at(x))
            mx = (bx - vx) if relation == "<=" else (vx - bx)
            return np.where(np.isfinite(mx), mx, np.inf)

    worst, t_worst, first = _refine(t, m, margin_at, tol)
    i = int(np.argmin(m))
    val, bnd = float(v[i]), float(b[i])
    if at is not None and t_worst != float(t[i]):
        vx, bx = at(np.array([t_worst]))
        val = float(np.ravel(vx)[0])
        bnd = float(np.ravel(np.broadcast_to(bx, np.shape(vx)))[0])
    within = first is None
    return Verdict(
        name,
        label,
        _kind(applies, True),
        within if applies else None,
        within,
        worst,
        unit,
        t_worst,
        first,
        val,
        bnd,
        relation,
        note,
        resolution_s=_resolution(t, margin_at),
        tight_at_start=bool(t_worst - t[0] <= 1e-9 * max(1.0, t[-1]) and abs(worst) <= tol),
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
    t: np.ndarray,
    v: np.ndarray,
    v_min: float,
    v_max: float,
    applies: bool,
    who: str,
    at=None,
    note: str | None = None,
    tolerance=0.0,
) -> Verdict:
    """v_min <= v(t) < v_max (m/s): margin min over t of min(v - v_min, v_max - v).
    ``at(times) -> v`` (optional): the speed on a dense output (see :func:`signal_verdict`).
    ``tolerance`` (m/s, scalar or per sample): how far a *realised* speed may depart from
    its command and still count as the command carried out (the commanded speed meets the
    bounds by construction, eq. bound_vp / bound_ve, so a realised break within it is the
    robot's tracking, which its own hypothesis judges); the margin is reported unchanged.
    A run without a dense output compares the samples."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    lo, hi = v - v_min, v_max - v
    tol_v = np.broadcast_to(np.asarray(tolerance, dtype=float), v.shape)
    m = np.minimum(lo, hi)
    tol = _tol(v_max)
    if tol_v.any():
        # judge m + tolerance (the verdict), report m (the margin)
        bad = np.flatnonzero(m + tol_v < -tol)
        i = int(np.argmin(m))
        return Verdict(
            "speed_bounds", f"{who} speed bounds", _kind(applies, True),
            (bad.size == 0) if applies else None, bad.size == 0, float(m[i]), "m/s",
            float(t[i]), float(t[bad[0]]) if bad.size else None, float(v[i]),
            v_max if hi[i] < lo[i] else v_min, "<=" if hi[i] < lo[i] else ">=", note,
            resolution_s=_resolution(t, None),
        )  # fmt: skip
    margin_at = None
    if at is not None:

        def margin_at(x):
            vx = np.asarray(at(x), dtype=float)
            return np.minimum(vx - v_min, v_max - vx)

    worst, t_worst, first = _refine(t, m, margin_at, tol)
    i = int(np.argmin(m))
    val = float(v[i])
    if at is not None and t_worst != float(t[i]):
        val = float(np.ravel(at(np.array([t_worst])))[0])
    upper = (v_max - val) < (val - v_min)
    within = first is None
    return Verdict(
        "speed_bounds",
        f"{who} speed bounds",
        _kind(applies, True),
        within if applies else None,
        within,
        worst,
        "m/s",
        t_worst,
        first,
        val,
        v_max if upper else v_min,
        "<=" if upper else ">=",
        note,
        resolution_s=_resolution(t, margin_at),
        tight_at_start=bool(t_worst - t[0] <= 1e-9 * max(1.0, t[-1]) and abs(worst) <= tol),
    )


def _dense_of(dense, key, fn=None):
    """``times -> fn(dense(times)[key])`` or None without a dense output."""
    if dense is None:
        return None

    def at(x):
        y = np.asarray(dense(x)[key], dtype=float)
        return y if fn is None else fn(y)

    return at


def pursuit_verdicts(
    b,
    t: np.ndarray,
    rho: np.ndarray,
    gamma_tilde: np.ndarray,
    v_p: np.ndarray,
    capture_time: float | None,
    applies: bool,
    dense=None,
    speed_note: str | None = None,
    speed_tolerance=0.0,
) -> dict[str, Verdict]:
    """Theorem 2's guarantees on a run; ``b`` is a controllers.bounds.PursuitBounds.

    ``t`` (s), ``rho`` (m), ``gamma_tilde`` (rad, eq. 5b), ``v_p`` (m/s, the pursuer's speed)
    are the run's samples, up to capture or the end; ``capture_time`` (s) or None.
    ``dense(times) -> {"rho", "reorientation_error", "speed"}`` (optional): the same signals
    on a dense output, so that extremes and crossings are located between the samples.
    ``speed_note``, ``speed_tolerance``: see :func:`speed_verdict`.
    """
    t = np.asarray(t, dtype=float)
    rho = np.asarray(rho, dtype=float)
    agt = np.abs(np.asarray(gamma_tilde, dtype=float))
    rho_at = _dense_of(dense, "rho")
    agt_at = _dense_of(dense, "reorientation_error", np.abs)
    out = [capture_verdict(b.T2, capture_time, float(t[-1]), applies)]
    if math.isfinite(b.max_range):
        mr = b.max_range
        at = None if rho_at is None else (lambda x: (rho_at(x), mr))
        out.append(
            signal_verdict("max_range", "max-range bound", t, rho, mr, "<=", "m", applies, at=at)
        )
    else:
        out.append(_unavailable("max_range", "max-range bound", "m", "<=", "k = 0"))
    if b.T2 is not None:
        at = None if rho_at is None else (lambda x: (rho_at(x), b.rho_bar(x)))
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
                at=at,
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
        at = None if agt_at is None else (lambda x: (agt_at(x), b.gamma_tilde_majorant(x)))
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
                at=at,
            )
        )
        mg = b.max_gamma_tilde
        at = None if agt_at is None else (lambda x: (agt_at(x), mg))
        out.append(
            signal_verdict(
                "gamma_tilde_bound", "gamma_tilde bound", t, agt, mg, "<=", "rad", applies, at=at
            )
        )
    else:
        for n, lab in (
            ("gamma_tilde_majorant", "gamma_tilde majorant"),
            ("gamma_tilde_bound", "gamma_tilde bound"),
        ):
            out.append(_unavailable(n, lab, "rad", "<=", "k = 0"))
    out.append(
        speed_verdict(
            t,
            v_p,
            b.speed_min,
            b.speed_max,
            applies,
            "pursuer",
            at=_dense_of(dense, "speed"),
            note=speed_note,
            tolerance=speed_tolerance,
        )  # fmt: skip
    )
    return {v.name: v for v in out}


def evasion_verdicts(
    b,
    t: np.ndarray,
    rho: np.ndarray,
    v_e: np.ndarray,
    applies: bool,
    dense=None,
    speed_note: str | None = None,
    speed_tolerance=0.0,
) -> dict[str, Verdict]:
    """Theorem 3's guarantees on a run; ``b`` is a controllers.bounds.EvasionBounds.

    ``t`` (s), ``rho`` (m), ``v_e`` (m/s, the evader's speed) are the run's samples;
    ``dense`` as in :func:`pursuit_verdicts`.
    """
    t = np.asarray(t, dtype=float)
    rho = np.asarray(rho, dtype=float)
    rho_at = _dense_of(dense, "rho")
    out = []
    lo = b.rho_lower(t)
    if np.isfinite(lo).any():
        at = None if rho_at is None else (lambda x: (rho_at(x), b.rho_lower(x)))
        out.append(
            signal_verdict(
                "range_minorant",
                "safety lower bound rho_lower(t)",
                t,
                rho,
                lo,
                ">=",
                "m",
                applies,
                at=at,
            )  # fmt: skip
        )
    else:
        why = "nu = c - (3+2eps) v_p <= 0" if b.r_lower is None else "eta <= c0 omega_M/k"
        out.append(
            _unavailable("range_minorant", "safety lower bound rho_lower(t)", "m", ">=", why)
        )
    # rho > rho_min is strict: a sample at rho_min is a breach (the runners stop there).
    at = None if rho_at is None else (lambda x: (rho_at(x), b.rho_min))
    v = signal_verdict(
        "safety_margin", "safety margin rho > rho_min", t, rho, b.rho_min, ">=", "m", applies,
        at=at,
    )  # fmt: skip
    bad = np.flatnonzero(rho <= b.rho_min)
    if bad.size and v.within:
        v = _replace(v, within=False, holds=False if applies else None)
    if bad.size and v.first_violation_time is None:
        v = _replace(v, first_violation_time=float(t[bad[0]]))
    v = _replace(v, tight_at_start=False)  # rho0 > rho_min is a hypothesis, not a tie
    out.append(v)
    out.append(
        speed_verdict(
            t,
            v_e,
            b.speed_min,
            b.speed_max,
            applies,
            "evader",
            at=_dense_of(dense, "speed"),
            note=speed_note,
            tolerance=speed_tolerance,
        )  # fmt: skip
    )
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
    #: s, the first sample where it failed (None: it held, or it is a static condition)
    first_failed_time: float | None = None
    #: share of the run's samples where it failed (0..1; None for a static condition)
    failed_fraction: float | None = None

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


def series_hypothesis(
    name: str,
    t: np.ndarray,
    excess: np.ndarray,
    value: np.ndarray,
    limit,
    unit: str,
    what: str,
) -> Hypothesis:
    """A hypothesis that must hold at every sample: it fails where ``excess`` > 0 (the
    signal past its limit, in ``unit``). ``value`` and ``limit`` are the signal and its
    limit (arrays or scalars, reported at the largest excess); ``what`` names them."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(excess, dtype=float)
    if e.size == 0:
        return Hypothesis(name, True, None, None, None, unit, f"{what}: no samples", None, 0.0)
    e = np.where(np.isfinite(e), e, np.inf)
    bad = e > 0
    i = int(np.argmax(e))
    val = float(np.broadcast_to(np.asarray(value, float), e.shape)[i])
    lim = float(np.broadcast_to(np.asarray(limit, float), e.shape)[i])
    holds = not bad.any()
    first = None if holds else float(t[np.argmax(bad)])
    frac = float(np.mean(bad))
    tail = (
        "held at every sample"
        if holds
        else f"failed first at t = {first:.4g} s, in {100 * frac:.1f} % of the samples"
    )
    worst = f"worst {val:.4g} {unit} against {lim:.4g} {unit}; " if unit else ""
    detail = f"{what}: {worst}{tail}"
    return Hypothesis(name, holds, val, lim, -float(e[i]), unit, detail, first, frac)


@dataclass(frozen=True)
class ExecutionTolerance:
    """How closely a physical agent must carry out its command for the theorem's model
    (the commanded (v, omega) is what its unicycle does) to count as met.

    speed_abs (m/s), speed_rel (-): |v_realised - v_cmd| <= speed_abs + speed_rel |v_cmd|;
    turn_abs (rad/s), turn_rel (-): likewise for omega; slip (m/s): the largest sideways
    axle speed of a rolling (not skidding) robot."""

    speed_abs: float
    speed_rel: float
    turn_abs: float
    turn_rel: float
    slip: float


def execution_hypotheses(
    who: str,
    t: np.ndarray,
    cmd: np.ndarray,
    realised: np.ndarray | None,
    saturated: np.ndarray | None,
    torque_at_limit: np.ndarray | None,
    executed: np.ndarray | None,
    mu_g: float | None,
    slip: np.ndarray | None,
    tol: ExecutionTolerance,
) -> list[Hypothesis]:
    """The theorem's model assumption on a run: the agent's unicycle does what its law
    commands (Theorems 2 and 3 take the commanded (v, omega) as applied exactly).

    ``cmd`` (N, 2): the law's (v m/s, omega rad/s); ``realised`` (N, 2): what the robot did
    (chassis speed along its heading, yaw rate), None where the model applies the command
    exactly; ``saturated`` (N,): 1 where the wheel-speed limit changed the command;
    ``torque_at_limit`` (N,): 1 where a motor was at its torque limit; ``executed`` (N, 2):
    the command after saturation, whose lateral demand |v omega| must stay within ``mu_g``
    (m/s^2, the floor's friction; None: no friction in the model); ``slip`` (N,): the
    measured sideways axle speed (m/s). Each present series gives one hypothesis
    (:func:`series_hypothesis`) named ``<who>_<what>``."""
    t = np.asarray(t, dtype=float)
    cmd = np.asarray(cmd, dtype=float)
    out = []
    if saturated is not None:
        sat = np.asarray(saturated, dtype=float)
        out.append(series_hypothesis(
            f"{who}_wheel_saturation", t, sat - 0.5, sat, 0.0, "",
            f"{who}'s wheels within their speed limit",
        ))  # fmt: skip
    if torque_at_limit is not None:
        tq = np.asarray(torque_at_limit, dtype=float)
        out.append(series_hypothesis(
            f"{who}_torque_limit", t, tq - 0.5, tq, 0.0, "",
            f"{who}'s motors below their torque limit",
        ))  # fmt: skip
    if realised is not None:
        r = np.asarray(realised, dtype=float)
        dv = np.abs(r[:, 0] - cmd[:, 0])
        lim_v = tol.speed_abs + tol.speed_rel * np.abs(cmd[:, 0])
        out.append(series_hypothesis(
            f"{who}_speed_tracking", t, dv - lim_v, dv, lim_v, "m/s",
            f"{who}'s realised speed against its command, |v - v_cmd| (tolerance "
            f"{tol.speed_abs:g} m/s + {tol.speed_rel:g} |v_cmd|)",
        ))  # fmt: skip
        dw = np.abs(r[:, 1] - cmd[:, 1])
        lim_w = tol.turn_abs + tol.turn_rel * np.abs(cmd[:, 1])
        out.append(series_hypothesis(
            f"{who}_turn_rate_tracking", t, dw - lim_w, dw, lim_w, "rad/s",
            f"{who}'s realised yaw rate against its command, |omega - omega_cmd| (tolerance "
            f"{tol.turn_abs:g} rad/s + {tol.turn_rel:g} |omega_cmd|)",
        ))  # fmt: skip
    if executed is not None and mu_g is not None:
        ex = np.asarray(executed, dtype=float)
        dem = np.abs(ex[:, 0] * ex[:, 1])
        out.append(series_hypothesis(
            f"{who}_grip", t, dem - mu_g, dem, mu_g, "m/s^2",
            f"{who}'s executed lateral demand |v omega| within mu g",
        ))  # fmt: skip
    if slip is not None:
        sl = np.abs(np.asarray(slip, dtype=float))
        out.append(series_hypothesis(
            f"{who}_slip", t, sl - tol.slip, sl, tol.slip, "m/s",
            f"{who}'s sideways axle speed (rolling, not skidding)",
        ))  # fmt: skip
    return out


#: Outcomes of a guarantee on a run (:func:`classify`).
OUTCOMES = ("held", "assumption_failed", "counterexample")


def classify(v: Verdict, hypotheses) -> Verdict:
    """``v`` with its outcome against the run's model hypotheses (:func:`execution_hypotheses`):

    - "held": a guarantee (the theorem applies) within its bound;
    - "assumption_failed": broken, and at least one model hypothesis failed at or before
      the break (its first violation; the worst time where it has none);
    - "counterexample": broken while every model hypothesis held through [0, break].

    ``failed_assumptions`` lists every failed hypothesis with its first failure and whether
    that was at or before the break. Comparisons, undecided and undefined verdicts keep
    outcome None."""
    failed = [h for h in hypotheses if not h.holds and h.first_failed_time is not None]
    if v.kind != "guarantee" or v.holds is None:
        return v
    if v.holds:
        fa = tuple(
            {"name": h.name, "first_failed_time": h.first_failed_time, "before_break": None}
            for h in failed
        )
        return _replace(v, outcome="held", failed_assumptions=fa)
    t_b = v.first_violation_time if v.first_violation_time is not None else v.worst_time
    t_b = math.inf if t_b is None else float(t_b)
    eps = 1e-9 * max(1.0, abs(t_b)) if math.isfinite(t_b) else 0.0
    fa = tuple(
        {"name": h.name, "first_failed_time": h.first_failed_time,
         "before_break": bool(h.first_failed_time <= t_b + eps)}
        for h in sorted(failed, key=lambda h: h.first_failed_time)
    )  # fmt: skip
    outcome = "assumption_failed" if any(a["before_break"] for a in fa) else "counterexample"
    return _replace(v, outcome=outcome, failed_assumptions=fa)
