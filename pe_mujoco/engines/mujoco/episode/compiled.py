"""The compiled control step (issue 22): every running episode's control sample in one call.

:func:`control_step` is one ``numba.njit(cache=True)`` function that does, for every episode
of a batch (the serial kernel calls it with one), what the Python path does per episode
(:func:`pe_mujoco.engines.mujoco.episode.controller.true_sample`, the end checks of
:func:`pe_mujoco.engines.mujoco.episode.rules.end_status` and
:class:`pe_mujoco.engines.mujoco.episode.controller.Controller`), in the same order and on the
same IEEE doubles:

1. the true sample: poses from the free joints, each pair's unwrapped (rho, delta, gamma)
   (PolarTracker's arithmetic; ``math.hypot`` as CPython computes it, :func:`_hypot`), the
   divergence check;
2. the end checks (diverged, captured, safety_breach, then *pending* when a chassis contact
   may end the run: the caller reads MuJoCo's contacts and resumes the episode, then
   time_limit) and the sampled figures (range extremes, samples);
3. the measured errors (the plan's noise through a second tracker), the laws, the threat rule,
   the wheel layers and the latency ring, writing each episode's set points, commands and
   saturation flags.

The laws are controllers/' own scalar functions compiled here (``*_scalar_core``,
controllers.wheels.rate_limit and _saturate): one definition. What is written here again is
checked against the Python path by tests/test_compiled.py: the polar tracking, CPython's
hypot, the threat rules (numpy's argmin and pairwise sum), the wheel mapper's inverse
kinematics. Every registered law and opponent has a compiled form; a law or opponent that
has none (a user's own class) runs its episode on the Python path, and
:func:`compiled_form` says why, once per process.

State lives in arrays, one row per episode (:class:`Packed`): the float state ``fs``, the int
state ``ist``, the parameters ``fp`` / ``ip``, the latency ring, the opponent tables and the
noise in windows (:attr:`Packed.window`: :data:`WINDOW` samples in a batch, the whole run up to
PLAN_BLOCK in the serial kernel; copied from the plan's blocks of PLAN_BLOCK rows, so the
numbers are the plan's), and the output ``out``. Units SI.
"""

from __future__ import annotations

import functools
import math
import sys

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from controllers.baselines import (
    HalfGlobalPursuit,
    PurePursuit,
    half_global_scalar_core,
    pure_pursuit_scalar_core,
)
from controllers.evasion import EvasionLaw, evasion_law_scalar_core
from controllers.pursuit import PursuitLaw, pursuit_law_scalar_core
from controllers.strategies import TanhLOS, tanh_los_scalar_core
from controllers.wheels import _saturate, rate_limit
from pe_mujoco.engines.mujoco import tyre
from pe_mujoco.engines.mujoco.episode.lane import ENV  # noqa: F401 - re-exported
from pe_mujoco.engines.mujoco.episode.plan import PLAN_BLOCK
from pe_mujoco.engines.mujoco.wheel_layer import wheel_layer_config

_pursuit = njit(cache=True)(pursuit_law_scalar_core)
_evasion = njit(cache=True)(evasion_law_scalar_core)
_pure = njit(cache=True)(pure_pursuit_scalar_core)
_half = njit(cache=True)(half_global_scalar_core)
_tanh_los = njit(cache=True)(tanh_los_scalar_core)
_rate_limit = njit(cache=True)(rate_limit)
_sat = njit(cache=True)(_saturate)
#: the tyre's per-sample slip check (tyre.sample_step, written once in plain Python)
tyre_step = njit(cache=True)(tyre.sample_step)

#: Samples of opponent table and noise the batched kernel holds per episode (a divisor of
#: PLAN_BLOCK): its memory stays bounded whatever the batch size and t_final.
WINDOW = 250
assert PLAN_BLOCK % WINDOW == 0


def serial_window(n_samples: int) -> int:
    """The serial kernel's window (one episode): the whole run up to PLAN_BLOCK samples
    (at most 10,000 rows of table, 480 kB of noise), so a run of up to that many samples
    loads its tables once and :func:`serial_run` returns to Python only at its end, the
    full logs and every RUN_LIMIT samples."""
    return max(1, min(int(n_samples), PLAN_BLOCK))


# law codes (ip[LC + j]) and opponent codes (ip[OC + j])
LAW_PURSUIT, LAW_EVASION, LAW_PURE, LAW_HALF = 0, 1, 2, 3
OPP_TABLE, OPP_TANH = 0, 1
# statuses (ist[:, ST])
S_NONE, S_CAPTURED, S_BREACH, S_CONTACT, S_TIME, S_DIVERGED, S_PENDING = range(7)
STATUS_NAMES = (None, "captured", "safety_breach", "contact", "time_limit", "diverged")
# int state columns
FIRST, FIRST_M, TARGET, NSAMP, ST, BY, RESUME, BADCMD = range(8)
N_IST = 8
# float parameter columns (then the laws' 8 per pair, the opponents' 4 per pair)
CAP, BREACH, CRANGE, WMAX, RAD, INV_R, HALF, DT, LEAD, HYST = range(10)
VB, WB = 10, 16  # v and omega bounds: lo, hi of value, first, second derivative
LP = 22
# int parameter columns (then law codes, opponent codes, v_p indices, qpos addresses)
STOP, LAST, POLICY, LAT, DEPTH, MEAS, NOISE, RULE, UNLIM, JERK_V, JERK_W, COMP, PURSUIT, VE = range(
    14
)
IP0 = 14


@njit(cache=True)
def _add_product(csum, frac1, frac2, a, b):
    """CPython 3.11's vector_norm step: the exact product a b (dl_mul, Dekker's split) added
    to the running sum csum with its two error terms; returns (csum, frac1, frac2)."""
    t = a * 134217729.0
    ahi = t - (t - a)
    alo = a - ahi
    t = b * 134217729.0
    bhi = t - (t - b)
    blo = b - bhi
    p = ahi * bhi
    q = ahi * blo + alo * bhi
    z = p + q
    zz = p - z + q + alo * blo
    s = csum + z
    return s, frac1 + zz, frac2 + ((csum - s) + z)


@njit(cache=True)
def _hypot(x, y):
    """math.hypot(x, y) as CPython 3.11 computes it (vector_norm: lossless scaling and
    squaring, a differential correction), not libm's hypot (which differs by an ulp)."""
    x, y = abs(x), abs(y)
    mx = x if x > y else y
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if mx == 0.0:
        return mx
    m, e = math.frexp(mx)
    if e < -1023:  # subnormals (CPython rescales by DBL_MIN and recurses)
        dmin = 2.2250738585072014e-308
        return dmin * _hypot(x / dmin, y / dmin)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x, y):
        v = v * scale
        csum, frac1, frac2 = _add_product(csum, frac1, frac2, v, v)
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    csum, frac1, frac2 = _add_product(csum, frac1, frac2, -h, h)
    v = csum - 1.0 + (frac1 + frac2)
    h += v / (2.0 * h)
    return h / scale


@njit(cache=True)
def _wrap(a):
    """controllers.angles.wrap_to_pi of a float."""
    two_pi = 2.0 * math.pi
    w = (a + math.pi) % two_pi - math.pi
    return w + two_pi if w <= -math.pi + 1e-9 else w


@njit(cache=True)
def _polar(fs, i, col_d, col_g, first, xp, yp, thp, xe, ye, the):
    """PolarTracker.update with its state in fs[i, col_d], fs[i, col_g]."""
    dx = xp - xe
    dy = yp - ye
    rho = _hypot(dx, dy)
    delta_raw = math.atan2(dy, dx) + math.pi - the
    gamma_raw = delta_raw + the - thp
    if first:
        d = _wrap(delta_raw)
        g = _wrap(gamma_raw)
    else:
        two_pi = 2.0 * math.pi
        d0, g0 = fs[i, col_d], fs[i, col_g]
        d = d0 + ((delta_raw - d0 + math.pi) % two_pi - math.pi)
        g = g0 + ((gamma_raw - g0 + math.pi) % two_pi - math.pi)
    fs[i, col_d] = d
    fs[i, col_g] = g
    return rho, d, g


@njit(cache=True)
def _law(code, fp, i, o, t, rho, delta, gamma, speed):
    """The agent's law of one pair (params fp[i, o:o + 8]); ``speed``: the measured
    opponent speed, or NaN for the nominal one."""
    if code == LAW_PURSUIT:
        v = fp[i, o + 4] if math.isnan(speed) else speed
        return _pursuit(rho, delta, gamma, v, fp[i, o], fp[i, o + 1], fp[i, o + 2], fp[i, o + 3])
    if code == LAW_EVASION:
        v = fp[i, o + 5] if math.isnan(speed) else speed
        return _evasion(rho, delta, gamma - math.pi, v, fp[i, o], fp[i, o + 1], fp[i, o + 2],
                        fp[i, o + 3], fp[i, o + 4])  # fmt: skip
    if code == LAW_HALF:
        v = fp[i, o + 5] if math.isnan(speed) else speed
        return _half(rho, delta, gamma, v, fp[i, o], fp[i, o + 1], fp[i, o + 2], fp[i, o + 3],
                     fp[i, o + 4])  # fmt: skip
    return _pure(gamma, fp[i, o], fp[i, o + 1])


@njit(cache=True)
def _strategy(code, fp, i, o, tab, j, row, t, gamma):
    """The opponent's strategy of pair j: its table row or its closed-loop form."""
    if code == OPP_TABLE:
        return tab[i, j, row, 0], tab[i, j, row, 1]
    return _tanh_los(t, gamma, fp[i, o], fp[i, o + 1], fp[i, o + 2])


@njit(cache=True)
def _np_sum(a, n):
    """np.sum of a[:n] for n <= 128, numpy's pairwise summation: a plain loop below 8
    elements, else 8 accumulators combined pairwise, then the remainder."""
    if n < 8:
        r = 0.0
        for j in range(n):
            r += a[j]
        return r
    acc = np.empty(8)
    for j in range(8):
        acc[j] = a[j]
    j = 8
    while j < n - (n % 8):
        for q in range(8):
            acc[q] += a[j + q]
        j += 8
    r = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    while j < n:
        r += a[j]
        j += 1
    return r


@njit(cache=True)
def control_step(k, t, row, Q, V, bad, ids, fs, ist, fp, ip, fifo, tab, noise, out, ws):
    """Control sample k (time t s, window row ``row``) of the episodes ``ids``.

    Q, V: the simulations' qpos, qvel (rows = episodes); bad: a divergence warning's
    counter is non-zero. An episode with ist[i, RESUME] = 1 was left pending (a possible
    chassis contact) by the previous call and its status resolved by the caller: it goes on
    from the laws. Writes ist[i, ST] (S_*), ist[i, BY], and for the sampled ones out[i]:
    set points (2R), commands (2R), saturation flags (R). ``ws``: (n, P, 10) scratch of
    :func:`_commands` (Packed.ws; an allocation per sample and episode cost ~0.3 us each)."""
    for ii in range(len(ids)):
        i = ids[ii]
        P = _npairs(ip, i)
        R = P + 1
        TD, TG, MD, MG, RP, ERR, POS, WL, FIN = _fs_cols(P)
        if ist[i, RESUME] == 0:
            # --- 1. the true sample (controller.true_sample)
            for r in range(R):
                a = ip[i, IP0 + 3 * P + r]
                w, x, y, z = Q[i, a + 3], Q[i, a + 4], Q[i, a + 5], Q[i, a + 6]
                fs[i, POS + 3 * r] = Q[i, a]
                fs[i, POS + 3 * r + 1] = Q[i, a + 1]
                fs[i, POS + 3 * r + 2] = math.atan2(2.0 * (w * z + x * y),
                                                    1.0 - 2.0 * (y * y + z * z))  # fmt: skip
            first = ist[i, FIRST] == 1
            ist[i, FIRST] = 0
            xe, ye, the = fs[i, POS + 3], fs[i, POS + 4], fs[i, POS + 5]
            check = 0.0
            for j in range(P):
                o = 0 if j == 0 else 3 * (j + 1)
                rho, d, g = _polar(fs, i, TD + j, TG + j, first, fs[i, POS + o],
                                   fs[i, POS + o + 1], fs[i, POS + o + 2], xe, ye, the)  # fmt: skip
                fs[i, ERR + 3 * j] = rho
                fs[i, ERR + 3 * j + 1] = d
                fs[i, ERR + 3 * j + 2] = g
                check = rho + g if j == 0 else check + (rho + g)
            # --- 2. the end checks (rules.end_status) and the sampled figures
            if bad[i] or not math.isfinite(check):
                ist[i, ST] = S_DIVERGED
                ist[i, BY] = -1
                continue
            ist[i, NSAMP] += 1
            fs[i, FIN], fs[i, FIN + 1], fs[i, FIN + 2] = fs[i, ERR], fs[i, ERR + 1], fs[i, ERR + 2]
            rho0 = fs[i, ERR]
            if rho0 < fs[i, 0]:
                fs[i, 0] = rho0
            if rho0 > fs[i, 1]:
                fs[i, 1] = rho0
            best, jb = fs[i, ERR], 0
            for j in range(1, P):
                if fs[i, ERR + 3 * j] < best:
                    best, jb = fs[i, ERR + 3 * j], j
            if P > 1 and best < fs[i, 2]:
                fs[i, 2] = best
            st, by = S_NONE, -1
            if best <= fp[i, CAP]:
                st, by = S_CAPTURED, jb
            elif best <= fp[i, BREACH]:
                st, by = S_BREACH, jb
            else:
                if ip[i, STOP] == 1:
                    for j in range(P):
                        if fs[i, ERR + 3 * j] < fp[i, CRANGE]:
                            st = S_PENDING
                if st == S_NONE and k >= ip[i, LAST]:
                    st = S_TIME
            ist[i, ST] = st
            ist[i, BY] = by
            if st == S_PENDING:
                continue
        ist[i, RESUME] = 0
        _commands(k, t, row, V, i, P, fs, ist, fp, ip, tab, noise, out, ws[i])
        if ist[i, ST] == S_NONE:
            _set_points(k, i, P, fs, ist, fp, ip, fifo, out)
            for j in range(P):  # the ranges of the last sample that went on
                fs[i, RP + j] = fs[i, ERR + 3 * j]


@njit(cache=True)
def _npairs(ip, i):
    return (ip.shape[1] - IP0 - 1) // 4  # LC, OC, VP per pair and R = P + 1 addresses


@njit(cache=True)
def _fs_cols(P):
    """Float state columns: 0 min range, 1 max range, 2 team min range, then the true and
    measured trackers' delta and gamma, the previous ranges, the errors (3P), the poses
    (3R), the wheel layers (6R: x0, x1 of v and omega, the previous v and omega) and the
    last sampled errors of pair 0 (3, the row's final_*; a diverged sample is not one)."""
    TD = 3
    TG = TD + P
    MD = TG + P
    MG = MD + P
    RP = MG + P
    ERR = RP + P
    POS = ERR + 3 * P
    WL = POS + 3 * (P + 1)
    return TD, TG, MD, MG, RP, ERR, POS, WL, WL + 6 * (P + 1)


@njit(cache=True)
def _commands(k, t, row, V, i, P, fs, ist, fp, ip, tab, noise, out, ws):
    """Controller.commands: the measured errors, every robot's (v, omega) in out[i, CM:].
    ``ws``: (P, 10) scratch (the measured errors, the team's and the evader's commands, the
    weighted threat rule's terms)."""
    R = P + 1
    TD, TG, MD, MG, RP, ERR, POS, WL, FIN = _fs_cols(P)
    meas = ws[:, 0:3]
    if ip[i, NOISE] == 1:
        first = ist[i, FIRST_M] == 1
        ist[i, FIRST_M] = 0
        xe = fs[i, POS + 3] + noise[i, row, 3]
        ye = fs[i, POS + 4] + noise[i, row, 4]
        the = fs[i, POS + 5] + noise[i, row, 5]
        for j in range(P):
            a = 0 if j == 0 else 3 * (j + 1)
            rho, d, g = _polar(fs, i, MD + j, MG + j, first, fs[i, POS + a] + noise[i, row, a],
                               fs[i, POS + a + 1] + noise[i, row, a + 1],
                               fs[i, POS + a + 2] + noise[i, row, a + 2], xe, ye, the)  # fmt: skip
            meas[j, 0], meas[j, 1], meas[j, 2] = rho, d, g
    else:
        for j in range(P):
            meas[j, 0] = fs[i, ERR + 3 * j]
            meas[j, 1] = fs[i, ERR + 3 * j + 1]
            meas[j, 2] = fs[i, ERR + 3 * j + 2]
    LC, OC, VP = IP0, IP0 + P, IP0 + 2 * P
    OPf = LP + 8 * P
    measured = ip[i, MEAS] == 1
    team = ws[:, 3:5]
    ev = ws[:, 5:7]  # the evader's command against each pair
    pursuit = ip[i, PURSUIT] == 1
    for j in range(P):
        m0, m1, m2 = meas[j, 0], meas[j, 1], meas[j, 2]
        if pursuit:
            speed = math.nan
            if measured:
                a = ip[i, VE]
                speed = _hypot(V[i, a], V[i, a + 1])
            team[j, 0], team[j, 1] = _law(ip[i, LC + j], fp, i, LP + 8 * j, t, m0, m1, m2, speed)
            ev[j, 0], ev[j, 1] = _strategy(ip[i, OC + j], fp, i, OPf + 4 * j, tab, j, row, t, m2)
        else:
            team[j, 0], team[j, 1] = _strategy(ip[i, OC + j], fp, i, OPf + 4 * j, tab, j, row,
                                               t, m2)  # fmt: skip
            speed = math.nan
            if measured:
                a = ip[i, VP + j]
                speed = _hypot(V[i, a], V[i, a + 1])
            ev[j, 0], ev[j, 1] = _law(ip[i, LC + j], fp, i, LP + 8 * j, t, m0, m1, m2, speed)
    # the threat rule (episode.threat, controllers.team)
    if P == 1:
        ve, we = ev[0, 0], ev[0, 1]
        ist[i, TARGET] = 0
    elif ip[i, RULE] == 0:  # nearest, with hysteresis
        best, jb = meas[0, 0], 0
        for j in range(1, P):
            if meas[j, 0] < best:
                best, jb = meas[j, 0], j
        cur = ist[i, TARGET]
        if cur >= 0 and not (meas[jb, 0] < (1.0 - fp[i, HYST]) * meas[cur, 0]):
            jb = cur
        ist[i, TARGET] = jb
        ve, we = ev[jb, 0], ev[jb, 1]
    else:  # weighted by rho^-2
        w = ws[:, 7]
        for j in range(P):
            w[j] = 1.0 / (meas[j, 0] * meas[j, 0])
        s = _np_sum(w, P)
        pv = ws[:, 8]
        pw = ws[:, 9]
        for j in range(P):
            wj = w[j] / s
            pv[j] = wj * ev[j, 0]
            pw[j] = wj * ev[j, 1]
        ve, we = _np_sum(pv, P), _np_sum(pw, P)
        ist[i, TARGET] = -1
    CM = 2 * R
    out[i, CM], out[i, CM + 1] = team[0, 0], team[0, 1]
    out[i, CM + 2], out[i, CM + 3] = ve, we
    for j in range(1, P):
        out[i, CM + 2 * (j + 1)] = team[j, 0]
        out[i, CM + 2 * (j + 1) + 1] = team[j, 1]
    SAT = 4 * R
    for r in range(R):
        out[i, SAT + r] = 0.0


@njit(cache=True)
def _set_points(k, i, P, fs, ist, fp, ip, fifo, out):
    """Controller.set_points: every robot's WheelLayer, then the latency ring."""
    R = P + 1
    WL = _fs_cols(P)[7]
    CM, SAT = 2 * R, 4 * R
    dt = fp[i, DT]
    for r in range(R):
        v, w = out[i, CM + 2 * r], out[i, CM + 2 * r + 1]
        c = WL + 6 * r
        if ip[i, COMP] == 1:  # hold compensation
            lead = fp[i, LEAD]
            vh = v + lead * (v - fs[i, c + 4])
            wh = w + lead * (w - fs[i, c + 5])
            fs[i, c + 4] = v
            fs[i, c + 5] = w
            v, w = vh, wh
        if not (math.isfinite(v) and math.isfinite(w)):
            ist[i, BADCMD] = 1  # the caller raises the mapper's error
            return
        if ip[i, UNLIM] == 1:
            vl, wl_ = v, w
        else:
            vl = _rate_limit(v, fs[i, c], fs[i, c + 1], ip[i, JERK_V] == 1, fp[i, VB],
                             fp[i, VB + 1], fp[i, VB + 2], fp[i, VB + 3], fp[i, VB + 4],
                             fp[i, VB + 5], dt)  # fmt: skip
            fs[i, c + 1] = fs[i, c]
            fs[i, c] = vl
            wl_ = _rate_limit(w, fs[i, c + 2], fs[i, c + 3], ip[i, JERK_W] == 1, fp[i, WB],
                              fp[i, WB + 1], fp[i, WB + 2], fp[i, WB + 3], fp[i, WB + 4],
                              fp[i, WB + 5], dt)  # fmt: skip
            fs[i, c + 3] = fs[i, c + 2]
            fs[i, c + 2] = wl_
        half = fp[i, HALF] * wl_
        left = (vl - half) * fp[i, INV_R]
        right = (vl + half) * fp[i, INV_R]
        wmax, pol = fp[i, WMAX], ip[i, POLICY]
        if pol == 0:
            left, right, sat = _sat(left, right, wmax, "clip")
        elif pol == 1:
            left, right, sat = _sat(left, right, wmax, "scale")
        else:
            left, right, sat = _sat(left, right, wmax, "steer-first")
        if sat:  # anti-windup: the limiters' last outputs are what was applied
            rad = fp[i, RAD]
            fs[i, c] = 0.5 * rad * (right + left)
            fs[i, c + 2] = rad * (right - left) / (2.0 * fp[i, HALF])
            out[i, SAT + r] = 1.0
        out[i, 2 * r] = left
        out[i, 2 * r + 1] = right
    lat = ip[i, LAT]
    if lat:
        depth = ip[i, DEPTH]
        s = k % depth
        for c in range(2 * R):
            fifo[i, s, c] = out[i, c]
        s = (k - lat) % depth
        for c in range(2 * R):
            out[i, c] = fifo[i, s, c]


_POLICIES = {"clip": 0, "scale": 1, "steer-first": 2}


def compiled_form(plan) -> str | None:
    """None when the plan's every law and opponent has a compiled form, else one line
    saying which has none (the episode then runs on the Python path)."""
    for j, (a, o) in enumerate(zip(plan.agents, plan.opponents, strict=True)):
        if not isinstance(a, PursuitLaw | EvasionLaw | PurePursuit | HalfGlobalPursuit):
            return f"law {type(a).__name__} (pair {j}) has no compiled form"
        if not plan.open_loop_pairs[j] and not isinstance(o, TanhLOS):
            if plan.measured_opponent_speed and _time_only(plan, j):
                continue  # tabulated below from the same strategy
            return f"opponent {type(o).__name__} (pair {j}) has no compiled form"
    return None


def _time_only(plan, j) -> bool:
    from pe_mujoco.spec.registry import OPPONENTS

    return bool(OPPONENTS[plan.pairs[j].opponent.kind].time_only)


class Packed:
    """The compiled step's arrays for ``plans`` (one team size), their start set points
    ``start`` ((n, 2R) rad/s, scene order) and the free-joint qpos addresses ``adr`` and
    planar-velocity qvel indices ``vadr`` of the robots (scene order)."""

    def __init__(self, plans, start, adr, vadr, window: int = WINDOW) -> None:
        n, P = len(plans), plans[0].n_pursuers
        if PLAN_BLOCK % window and window < max(p.n_samples for p in plans):
            raise ValueError(f"window {window}: allowed a divisor of {PLAN_BLOCK} or at least "
                             f"every plan's samples")  # fmt: skip
        self.window = window
        R = P + 1
        self.n, self.P, self.R, self.plans = n, P, R, plans
        cols = _fs_cols(P)
        self.RP, self.ERR, self.POS, self.FIN = cols[4], cols[5], cols[6], cols[8]
        self.fs = np.zeros((n, cols[8] + 3))
        self.fs[:, cols[8] :] = math.nan
        self.fs[:, 0], self.fs[:, 1], self.fs[:, 2] = math.inf, -math.inf, math.inf
        self.ist = np.zeros((n, N_IST), dtype=np.int64)
        self.ist[:, FIRST] = self.ist[:, FIRST_M] = 1
        self.ist[:, TARGET] = -2
        self.fp = np.zeros((n, LP + 12 * P))
        self.ip = np.zeros((n, IP0 + 3 * P + R), dtype=np.int64)
        depth = max(p.latency_steps for p in plans) + 1
        self.fifo = np.zeros((n, depth, 2 * R))
        self.tab = np.zeros((n, P, window, 2))
        width = 3 * R
        self.noise = np.zeros((n, window if any(p.has_noise for p in plans) else 1, width))
        self.out = np.zeros((n, 5 * R))
        self.ws = np.zeros((n, P, 10))  # control_step's scratch (_commands)
        self.bad = np.zeros(1, np.bool_)  # serial_step's divergence flag (scratch)
        self.big_tab: list = [None] * n  # the plan's current block of PLAN_BLOCK rows
        self.big_noise: list = [None] * n
        for i, p in enumerate(plans):
            self._pack(i, p, start[i], adr, vadr)

    def _pack(self, i, p, start, adr, vadr) -> None:
        fp, ip, fs, P = self.fp[i], self.ip[i], self.fs[i], self.P
        cfg = p.config
        wl = wheel_layer_config(cfg)
        fp[CAP], fp[BREACH], fp[CRANGE] = p.capture_radius, p.breach_level, p.contact_range
        fp[WMAX] = math.inf if wl.w_max is None else float(wl.w_max)
        fp[RAD], fp[INV_R], fp[HALF] = float(wl.radius), 1.0 / wl.radius, 0.5 * wl.track
        fp[DT] = float(wl.control_dt)
        fp[LEAD] = (0.5 * fp[DT] + float(wl.servo_lag_s)) / fp[DT]
        fp[HYST] = p.hysteresis
        lims = []
        for c0, axis in ((VB, wl.linear), (WB, wl.angular)):
            bounds, unlimited, jerk = _limiter(axis)
            lims.append((unlimited, jerk))
            fp[c0 : c0 + 6] = bounds
        ip[STOP], ip[LAST], ip[POLICY] = int(p.stop_on_contact), p.last_step, _POLICIES[wl.policy]
        ip[LAT], ip[DEPTH] = p.latency_steps, p.latency_steps + 1
        ip[MEAS], ip[NOISE] = int(p.measured_opponent_speed), int(p.has_noise)
        ip[RULE] = 0 if p.evader_rule == "nearest" else 1
        ip[UNLIM] = int(lims[0][0] and lims[1][0])
        ip[JERK_V], ip[JERK_W] = int(lims[0][1]), int(lims[1][1])
        ip[COMP], ip[PURSUIT] = int(wl.hold_compensation), int(p.is_pursuit)
        ip[VE] = vadr[1]
        for j, (a, o) in enumerate(zip(p.agents, p.opponents, strict=True)):
            o8 = LP + 8 * j
            if isinstance(a, PursuitLaw):
                g = a.gains
                ip[IP0 + j] = LAW_PURSUIT
                fp[o8 : o8 + 5] = (g.epsilon, g.c0, g.c, g.k, a.evader_speed)
            elif isinstance(a, EvasionLaw):
                g = a.gains
                ip[IP0 + j] = LAW_EVASION
                fp[o8 : o8 + 6] = (g.epsilon, g.c0, g.c, g.k, g.rho_min, a.pursuer_speed)
            elif isinstance(a, HalfGlobalPursuit):
                ip[IP0 + j] = LAW_HALF
                fp[o8 : o8 + 6] = (a.epsilon, a.c0, a.c, a.v_max, a.omega_cap, a.evader_speed)
            else:
                ip[IP0 + j] = LAW_PURE
                fp[o8 : o8 + 2] = (a.speed, a.gain)
            o4 = LP + 8 * P + 4 * j
            if isinstance(o, TanhLOS) and not p.open_loop_pairs[j]:
                ip[IP0 + P + j] = OPP_TANH
                off = math.inf if o.switch_off_time is None else o.switch_off_time
                fp[o4 : o4 + 3] = (o.speed, o.gain, off)
            else:
                ip[IP0 + P + j] = OPP_TABLE
            ip[IP0 + 2 * P + j] = vadr[0] if j == 0 else vadr[j + 1]
        ip[IP0 + 3 * P : IP0 + 3 * P + self.R] = adr
        # wheel layers reset to the start commands (WheelLayer.reset)
        WL = _fs_cols(P)[7]
        for r, name in enumerate(p.robot_names):
            v0, w0 = (float(x) for x in p.start_commands[name])
            fs[WL + 6 * r : WL + 6 * r + 6] = (v0, v0, w0, w0, v0, w0)
        self.fifo[i, :] = start

    def refill(self, k: int, ids) -> None:
        """Copy samples k .. k + window - 1 of the episodes' opponent tables and noise into
        the kernel's windows (k a multiple of ``window``), drawing the plan's next block of
        PLAN_BLOCK rows where k starts one: the Python path's draws, the same numbers."""
        r0 = k % PLAN_BLOCK
        for i in ids:
            p = self.plans[i]
            if r0 == 0:
                self.big_tab[i] = [_table_block(p, j, k) for j in range(self.P)]
                self.big_noise[i] = p.noise_block(k, k + PLAN_BLOCK) if p.has_noise else None
            for j, blk in enumerate(self.big_tab[i]):
                if blk is not None:
                    rows = blk[r0 : r0 + self.window]
                    self.tab[i, j, : len(rows)] = rows
            z = self.big_noise[i]
            if z is not None:
                rows = z[r0 : r0 + self.window]
                self.noise[i, : len(rows)] = rows

    def finite(self, i: int) -> bool:
        """Whether episode i's last true sample passed the divergence check (the sum of
        every pair's rho and gamma is finite)."""
        e = self.fs[i, self.ERR : self.ERR + 3 * self.P].tolist()
        check = e[0] + e[2]
        for j in range(1, self.P):
            check += e[3 * j] + e[3 * j + 2]
        return math.isfinite(check)

    def status(self, i: int) -> str | None:
        return STATUS_NAMES[int(self.ist[i, ST])]


@functools.lru_cache(maxsize=64)
def _limiter(axis) -> tuple[tuple[float, ...], bool, bool]:
    """What the compiled step reads of a rate limiter (controllers.wheels.SpeedLimiter) of
    ``axis`` (an AxisLimits, None: unlimited): its six bounds (lower, upper of velocity,
    acceleration, jerk), whether it is unlimited, whether it limits jerk. Derived by the
    limiter itself, once per axis (a limiter's construction validates its limits)."""
    from controllers.wheels import AxisLimits, SpeedLimiter

    lim = SpeedLimiter(AxisLimits() if axis is None else axis)
    (a, b), (c, d), (e, f) = lim.limits.bounds()
    return (a, b, c, d, e, f), bool(lim.unlimited), bool(lim._has_jerk)


def _table_block(plan, j, k0):
    """The opponent's table of pair j from sample k0 (PLAN_BLOCK rows), or None (closed
    loop). With the measured opponent speed a time-only strategy is not tabulated by the
    plan (the Python path calls its ``command`` each sample); the same function on the
    block's times gives the same doubles (tests/test_compiled.py)."""
    blk = plan.opponent_block(k0, k0 + PLAN_BLOCK, j)
    if blk is not None or not plan.measured_opponent_speed or not _time_only(plan, j):
        return blk
    k1 = min(k0 + PLAN_BLOCK, plan.n_samples)
    m = max(0, k1 - k0)
    t = np.arange(k0, k0 + m) * plan.control_dt
    v, w = plan.opponents[j].command(t, np.ones(m), np.zeros(m), np.zeros(m))
    return np.stack(np.broadcast_arrays(v, w, t)[:2], axis=1).astype(float)


@njit(cache=True)
def serial_step(k, t, row, Q, V, wnum, badw, bad, ids, fs, ist, fp, ip, fifo, tab, noise, out,
                ws, ctrl, j, QPOS, QVEL, POL, CMD, CTRL, SAT, TGT, LCOL, sd, tyf, tyi, pair_rows,
                tc0, slips, H1, M1, MT, MWL, MCL, MLV, MAV, mon_f, MTH, MACC, MSER, order, scr,
                hj):  # fmt: skip
    """:func:`control_step` of the serial kernel's one episode (row 0), then its logs at row
    j, as pe_mujoco.engines.mujoco.serial writes them: the state (each robot's freejoint
    qpos into ``QPOS[r, :, j]``, its freejoint qvel and wheel speeds into ``QVEL[r, :, j]``,
    robot r's columns of qpos and qvel at ``LCOL[r, :7]`` and ``LCOL[r, 7:]``) and every
    pair's errors;
    unless diverged the commands and the evader's target; the set points into ``ctrl``
    (while it goes on) and the ctrl and saturation logs. A pending episode logs nothing
    beyond the state (the caller resolves it and calls again).

    The divergence flag is read from MuJoCo's warning counters (``wnum``, the live
    ``MjData.warning.number``, at ``badw``). Where the sample's hooks run (it goes on or
    ended, neither pending nor diverged) the step also does the two built-in hooks' work:
    the tyre's (:func:`pe_mujoco.engines.mujoco.tyre.sample_step` with
    :meth:`~pe_mujoco.engines.mujoco.tyre.TyreHook.kernel_state`'s arrays; ``tyf[2]`` its
    hot flag) and, from sample 1, the plausibility monitor's record of the interval, reduced
    at once (:func:`reduce_into` for each robot, the sensor history ``H1`` (1, 1, nhistory)
    read in place; the accumulators ``MACC``, the per-record series into column ``hj`` of
    ``MSER``: :meth:`~pe_mujoco.engines.mujoco.plausibility.PlausibilityMonitor.
    direct_reduction`'s arrays; no robots, no record)."""
    bad[0] = False
    for c in range(len(badw)):
        if wnum[badw[c]] != 0:
            bad[0] = True
    control_step(k, t, row, Q, V, bad, ids, fs, ist, fp, ip, fifo, tab, noise, out, ws)
    P = _npairs(ip, 0)
    R = P + 1
    ERR = _fs_cols(P)[5]
    for r in range(LCOL.shape[0]):
        for c in range(7):
            QPOS[r, c, j] = Q[0, LCOL[r, c]]
        for c in range(LCOL.shape[1] - 7):
            QVEL[r, c, j] = V[0, LCOL[r, 7 + c]]
    for c in range(3 * P):
        POL[j, c] = fs[0, ERR + c]
    st = ist[0, ST]
    if ist[0, BADCMD] == 1:
        return -1
    if st == S_DIVERGED or st == S_PENDING:
        return st
    for c in range(2 * R):
        CMD[j, c] = out[0, 2 * R + c]
    TGT[j] = ist[0, TARGET]
    if st == S_NONE:
        for c in range(2 * R):
            ctrl[c] = out[0, c]
        for r in range(R):
            SAT[j, r] = out[0, 4 * R + r]
    for c in range(2 * R):
        CTRL[j, c] = ctrl[c]
    if tyf[1] != math.inf:  # the tyre (off: the model's own rows)
        nw, npair = tyi[0], tyi[1]
        a = 2 + 4 * nw
        hot = tyre_step(sd, tyi[2:a], tyf[0], tyf[1], tyf[2] != 0.0, pair_rows,
                         tyi[a : a + npair], tc0, tyi[a + npair : a + 2 * npair],
                         slips)  # fmt: skip
        tyf[2] = 1.0 if hot else 0.0
    if k > 0:  # the plausibility record of the interval (k - 1, k], reduced now
        reduce_into(H1, M1, MT, MWL, MCL, MLV, MAV, MTH, mon_f[0], mon_f[1], MACC, MSER, hj,
                    order, scr)  # fmt: skip
    return st


# --- the serial loop compiled: MuJoCo's own mj_step called from numba (issue 22 item 1)

#: :func:`serial_run`'s return code when it stopped for the caller's bookkeeping (the logs
#: full, the monitor's buffer full, a window boundary, the bound on samples per call) with
#: every sample before ``k`` complete; a status S_* or -1 (a bad command) is
#: :func:`serial_step`'s of sample ``k``, not yet handled.
S_MORE = -2
#: :func:`serial_step`'s return when the law gave a non-finite command (check_commands raises).
S_BADCMD = -1
#: :func:`serial_run`'s return code when two pursuers are near at sample k (within the
#: plan's ``teammate_range``, the test of TeammateContacts.near): sample k's control step is
#: done (and its monitor record counted), its hold interval is not: the caller steps it one
#: physics step at a time, reading the teammates' contacts.
S_NEAR = -3
#: Samples one :func:`serial_run` call runs at most (Ctrl-C waits for the call's end; the
#: window boundary, every WINDOW samples, comes first while WINDOW is smaller).
RUN_LIMIT = 1000


@intrinsic
def _call_model_data(typingctx, fn, m, d):
    """``fn(m, d)``: a C function ``void f(const mjModel*, mjData*)`` at address ``fn``
    called on the structs at addresses ``m`` and ``d`` (int64 each): MuJoCo's own
    ``mj_step`` with no Python in between. The address is an argument, not a global, so
    the functions that call it are cached (numba refuses to cache ctypes objects)."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
        f = builder.inttoptr(args[0], fty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], i8p), builder.inttoptr(args[2], i8p)])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, nogil=True)  # the GIL released, as mujoco.mj_step releases it
def serial_run(fn, ma, da, nsub, dt_c, limit, window, k, cap, hcap, Q, V, wnum, badw, bad, ids,
               fs, ist, fp, ip, fifo, tab, noise, out, ws, ctrl, j, QPOS, QVEL, POL, CMD, CTRL,
               SAT, TGT, LCOL, sd, tyf, tyi, pair_rows, tc0, slips, H1, M1, MT, MWL, MCL, MLV,
               MAV, mon_f, MTH, MACC, MSER, order, scr, hj, near_r, padr):  # fmt: skip
    """The serial kernel's loop from control sample k (log row j, monitor row hj) with no
    Python per sample: :func:`serial_step` at t = k dt_c (s) and window row k % window
    (:attr:`Packed.window`), then the hold's ``nsub`` physics steps, ``mj_step`` (address
    ``fn``) on the MjModel and MjData at addresses ``ma``, ``da`` (whose arrays Q, V, wnum,
    ctrl, sd, history and the model's friction rows ``pair_rows`` view), sample after
    sample, the same operations in the same order as the per-sample loop of
    pe_mujoco.engines.mujoco.serial.

    Returns (code, k, j, hj). code :data:`S_MORE`: samples up to k - 1 are complete and
    the caller's bookkeeping is due before sample k: the logs are full (j == cap), the
    monitor's per-record series are full (hj == hcap > 0: hand them over, then hj = 0), k
    starts a window of
    the opponent tables and noise (refill), or ``limit`` samples ran (Ctrl-C is seen
    between calls). Else code is serial_step's return of sample k (S_NONE excluded), which
    the caller handles as the per-sample loop does, nothing of sample k after the step
    done. ``hcap`` 0: no monitor records. Code :data:`S_NEAR`: two of the pursuers at qpos
    addresses ``padr`` are within ``near_r`` (m) at sample k (``near_r`` <= 0: never; a
    pair or a pass-through team); sample k's step is done, its hold is the caller's.

    One difference from ``mujoco.mj_step``: a MuJoCo *error* (mju_error, not a warning;
    none is raised by stepping a valid model whose arena fits) is not turned into
    ``mujoco.FatalError`` here (the bindings do that around each of their calls): MuJoCo's
    default handler prints it and ends the process."""
    n = 0
    while True:
        s = serial_step(k, k * dt_c, k % window, Q, V, wnum, badw, bad, ids, fs, ist, fp, ip,
                        fifo, tab, noise, out, ws, ctrl, j, QPOS, QVEL, POL, CMD, CTRL, SAT, TGT,
                        LCOL, sd, tyf, tyi, pair_rows, tc0, slips, H1, M1, MT, MWL, MCL, MLV,
                        MAV, mon_f, MTH, MACC, MSER, order, scr, hj)  # fmt: skip
        if s != S_NONE:
            return s, k, j, hj
        if k > 0 and hcap > 0:  # the step reduced the monitor's record into column hj
            hj += 1
        if near_r > 0.0 and _near(Q, padr, near_r):
            return S_NEAR, k, j, hj
        for _ in range(nsub):
            _call_model_data(fn, ma, da)
        k += 1
        j += 1
        n += 1
        if j == cap or (hcap > 0 and hj == hcap) or k % window == 0 or n >= limit:
            return S_MORE, k, j, hj


@njit(cache=True)
def _near(Q, padr, r):
    """TeammateContacts.near's test on qpos row Q[0]: any two pursuers (free-joint qpos
    addresses ``padr``) with centres closer than r (m) in the plane, by CPython's hypot."""
    n = len(padr)
    for b in range(1, n):
        xb, yb = Q[0, padr[b]], Q[0, padr[b] + 1]
        for a in range(b):
            if _hypot(xb - Q[0, padr[a]], yb - Q[0, padr[a] + 1]) < r:
                return True
    return False


_MJ_STEP: list = []  # (address of MuJoCo's mj_step, or None, and why not)


def mj_step_address() -> tuple[int | None, str | None]:
    """The address of ``mj_step`` in the libmujoco the ``mujoco`` package loaded, for
    :func:`serial_run`, or (None, why not): the library not found beside the package or
    the bindings' structs without ``_address``. Looked up once per process."""
    if not _MJ_STEP:
        _MJ_STEP.append(_find_mj_step())
    return _MJ_STEP[0]


def _find_mj_step() -> tuple[int | None, str | None]:
    import ctypes
    import glob
    import os

    import mujoco

    if not hasattr(mujoco.MjModel, "_address") or not hasattr(mujoco.MjData, "_address"):
        return None, "mujoco's MjModel/MjData have no _address"
    folder = os.path.dirname(mujoco.__file__)
    libs = sorted(p for pat in ("libmujoco.so*", "libmujoco.*dylib", "mujoco.dll")
                  for p in glob.glob(os.path.join(folder, pat)))  # fmt: skip
    if not libs:
        return None, f"no libmujoco in {folder}"
    try:  # the library already loaded by the bindings: dlopen gives the same one
        return ctypes.cast(ctypes.CDLL(libs[0]).mj_step, ctypes.c_void_p).value, None
    except (OSError, AttributeError) as e:
        return None, f"cannot load mj_step from {libs[0]}: {e}"


def serial_loop_note(why: str) -> None:
    """One note per reason and process: the serial kernel's loop stays per sample."""
    _note_once(why, "the serial loop calls mj_step from Python")


def _note_once(why: str, then: str) -> None:
    """``pe-mujoco: note: {why}: {then}`` on stderr, once per reason and process."""
    if why not in _NOTED:
        _NOTED.add(why)
        print(f"pe-mujoco: note: {why}: {then}", file=sys.stderr)


def resolve_pending(pk: Packed, i: int, k: int, touching) -> None:
    """Finish rules.end_status for episode i left pending at sample k: a chassis contact
    with the nearest touching pursuer (``touching(j)``, MuJoCo's contacts), else time_limit
    at the last sample, else none; the next :func:`control_step` call on i resumes it."""
    P, ERR = pk.P, pk.ERR
    rhos = [float(pk.fs[i, ERR + 3 * j]) for j in range(P)]
    st, by = S_NONE, -1
    order = (0,) if P == 1 else sorted(range(P), key=rhos.__getitem__)
    for j in order:  # nearest first
        if rhos[j] < pk.fp[i, CRANGE] and touching(j):
            st, by = S_CONTACT, j
            break
    if st == S_NONE and k >= pk.ip[i, LAST]:
        st = S_TIME
    pk.ist[i, ST], pk.ist[i, BY], pk.ist[i, RESUME] = st, by, 1


@njit(cache=True, nogil=True)  # run_batch's threads: the GIL released
def batch_step(k, t, row, Q, V, warning, badw, ids, fs, ist, fp, ip, fifo, tab, noise, out,
               ws, ctrl, acols):  # fmt: skip
    """:func:`control_step` of a batch's episodes ``ids``, the divergence flags read from
    MuJoCo's warning counters (``warning[i, badw, 1]``), the set points of those that go on
    written into the batch's ``ctrl`` (columns ``acols``). Returns (pending, ended,
    bad command): how many episodes wait for a contact check, ended, gave a non-finite
    command."""
    n = Q.shape[0]
    bad = np.zeros(n, np.bool_)
    for ii in range(len(ids)):
        i = ids[ii]
        for c in range(len(badw)):
            if warning[i, badw[c], 1] > 0:
                bad[i] = True
    control_step(k, t, row, Q, V, bad, ids, fs, ist, fp, ip, fifo, tab, noise, out, ws)
    pending = ended = badcmd = 0
    for ii in range(len(ids)):
        i = ids[ii]
        st = ist[i, ST]
        if ist[i, BADCMD] == 1:
            badcmd += 1
        elif st == S_PENDING:
            pending += 1
        elif st != S_NONE:
            ended += 1
        else:
            for c in range(len(acols)):
                ctrl[i, acols[c]] = out[i, c]
    return pending, ended, badcmd


@njit(cache=True, nogil=True)  # run_batch's threads: the GIL released
def gather_metrics(j, qpos, qvel, ctrl, sampled, out, sat_col, qcols, vcols, wcols, acols, Q, V,
                   W, C, SAT, SAMPLED):  # fmt: skip
    """Row j of the batch's physical-metric buffers (pe_mujoco.engines.mujoco.batch): every
    episode's state columns, its set points; the sampled episodes marked, with their
    saturation flags (out[i, sat_col + r] > 0)."""
    for i in range(qpos.shape[0]):
        for c in range(len(qcols)):
            Q[j, i, c] = qpos[i, qcols[c]]
        for c in range(len(vcols)):
            V[j, i, c] = qvel[i, vcols[c]]
        for c in range(len(wcols)):
            W[j, i, c] = qvel[i, wcols[c]]
        for c in range(len(acols)):
            C[j, i, c] = ctrl[i, acols[c]]
    for ii in range(len(sampled)):
        i = sampled[ii]
        SAMPLED[j, i] = True
        for r in range(SAT.shape[2]):
            SAT[j, i, r] = out[i, sat_col + r] > 0.0


def step(pk: Packed, k: int, t: float, Q, V, warning, badw, ids, touch, ctrl, acols):
    """One control sample of a batch's episodes ``ids`` (an int64 array): :func:`batch_step`,
    the pending contact checks (``touch[i](j)``) and their resumption; raises the wheel
    layer's error on a non-finite command, as the Python path does. Returns whether any
    episode ended."""
    row = k % pk.window
    if row == 0:
        pk.refill(k, ids.tolist())
    args = (pk.fs, pk.ist, pk.fp, pk.ip, pk.fifo, pk.tab, pk.noise, pk.out, pk.ws, ctrl, acols)
    pending, ended, badcmd = batch_step(k, t, row, Q, V, warning, badw, ids, *args)
    if pending:
        pend = ids[pk.ist[ids, ST] == S_PENDING]
        for i in pend.tolist():
            resolve_pending(pk, i, k, touch[i])
        _, more, bad2 = batch_step(k, t, row, Q, V, warning, badw, pend, *args)
        ended, badcmd = ended + more, badcmd + bad2
    if badcmd:
        check_commands(pk, ids, k)
    return ended > 0


def check_commands(pk: Packed, ids, k: int) -> None:
    """Raise the wheel layer's error when an episode's law gave a non-finite command."""
    bad = pk.ist[ids, BADCMD] == 1
    if bad.any():
        i = int(ids[bad][0])
        cm = pk.out[i, 2 * pk.R : 4 * pk.R]
        raise ValueError(f"v and omega must be finite, got commands {cm.tolist()!r} "
                         f"(episode {i}, sample {k})")  # fmt: skip


_NOTED: set[str] = set()


def pack(plans, sp, ctrl, window: int = WINDOW) -> Packed | None:
    """The compiled step's arrays for ``plans`` on the ScenePhysics ``sp`` (start set points
    read from ``ctrl``, one row per plan, or one MjData's ctrl), or None: a plan has no
    compiled form; then one note on stderr per reason and process (``pe-mujoco: note:
    ...``), and the episodes run on the Python path. The kernels call it only where
    :func:`pe_mujoco.engines.mujoco.episode.lane.choose` took the compiled lane."""
    for p in plans:
        why = compiled_form(p)
        if why is not None:
            _note_once(why, "the episode runs on the Python control step")
            return None
    names = plans[0].robot_names
    robots = [sp.robots[r] for r in names]
    cols = [int(a) for r in robots for a in r.actuators]
    start = np.atleast_2d(ctrl)[:, cols]
    adr, vadr = [int(r.qpos) for r in robots], [int(r.qvel) for r in robots]
    return Packed(plans, start, adr, vadr, window)


@njit(cache=True)
def _mx(a, b):
    """np.maximum of two floats (NaN propagates)."""
    return a if (a > b or a != a) else b


@njit(cache=True)
def _mn(a, b):
    """np.minimum of two floats (NaN propagates)."""
    return a if (a < b or a != a) else b


@njit(cache=True, nogil=True)  # run_batch's threads: the GIL released
def monitor_reduce(H, M, time_idx, wl, cl, lv, av, loaded_min, over, r, dt, acc, series):
    """The plausibility monitor's reduction (its numpy form, the Python lane's, is
    pe_mujoco.engines.mujoco.plausibility._reduce) of one robot's figures over the buffered records
    H (k, S, ncols) with mask M (k, S): each record's samples in time order (the history is a ring
    buffer), element for element numpy's vectorised form (same comparisons, products, sums and
    running sums in the same order: the same bits). ``wl``/``cl`` (n, 2), ``lv`` (n, 2, 3), ``av``
    (n, 2, 2): the robot's columns in H; ``loaded_min``: the unloaded threshold (N); ``over``: the
    loaded-caster threshold (N); ``r``: the rolling radius (m); ``dt``: the physics step (s);
    ``acc``: the accumulators (rows _ACC, one column per simulation), updated; ``series`` (3, k) or
    (3, 0): simulation 0's per record smallest wheel load, largest caster load, largest slip."""
    n = time_idx.shape[0]
    TH = np.empty((1, 2))
    TH[0, 0], TH[0, 1] = loaded_min, over
    reduce_into(H, M, time_idx, wl.reshape((1,) + wl.shape), cl.reshape((1,) + cl.shape),
                lv.reshape((1,) + lv.shape), av.reshape((1,) + av.shape), TH, r, dt,
                acc.reshape((1,) + acc.shape), series.reshape((1,) + series.shape), 0,
                np.empty(n, np.int64), np.empty((2, n)))  # fmt: skip


# inlined into its callers: a call with these 15 arguments cost ~0.2 us per control sample
@njit(cache=True, nogil=True, inline="always")
def reduce_into(H, M, time_idx, WL, CL, LV, AV, TH, r, dt, ACC, SER, col0, order, scr):
    """:func:`monitor_reduce` of every robot q of stacked columns (``WL``/``CL`` (Q, n, 2),
    ``LV`` (Q, n, 2, 3), ``AV`` (Q, n, 2, 2), ``TH`` (Q, 2): [unloaded threshold, loaded-caster
    threshold] N, ``ACC`` (Q, rows, S), ``SER`` (Q, 3, m) written at columns col0 + kk, or
    (Q, 3, 0)), with its scratch passed in (``order`` (n,) int64, ``scr`` (2, n)): the serial
    kernel's compiled step reduces each record as it comes (k = 1, col0 its column) with no
    allocation and no array view per sample. The reduction is the same however the records
    are chunked (its running sums go record by record)."""
    k, S = M.shape
    n = time_idx.shape[0]
    tv = scr[0]
    P = scr[1]
    for q in range(WL.shape[0]):
        loaded_min, over = TH[q, 0], TH[q, 1]
        for s in range(S):
            unl = ACC[q, 0, s]
            cst = ACC[q, 1, s]
            pw = ACC[q, 2, s]
            pc = ACC[q, 3, s]
            ps = ACC[q, 4, s]
            W = ACC[q, 5, s]
            wmin = ACC[q, 6, s]
            inj = ACC[q, 7, s]
            for kk in range(k):
                m = M[kk, s]
                h = H[kk, s]
                smin, cmax, slmax = np.inf, -np.inf, -np.inf
                for i in range(n):
                    f0, f1 = h[WL[q, i, 0]], h[WL[q, i, 1]]
                    c0, c1 = h[CL[q, i, 0]], h[CL[q, i, 1]]
                    l0, l1 = f0 >= loaded_min, f1 >= loaded_min
                    if m:
                        if not (l0 and l1):
                            unl += 1.0
                        if c0 > over or c1 > over:
                            cst += 1.0
                    pw = _mx(pw, _mx(f0, f1) if m else 0.0)
                    pc = _mx(pc, _mx(c0, c1) if m else 0.0)
                    sl = -np.inf
                    for w in range(2):
                        sx = h[LV[q, i, w, 0]] - r * h[AV[q, i, w, 1]]
                        sy = h[LV[q, i, w, 1]] + r * h[AV[q, i, w, 0]]
                        lw = l0 if w == 0 else l1
                        v = math.hypot(sx, sy) if (lw and m) else 0.0
                        sl = _mx(sl, v)
                    ps = _mx(ps, sl)
                    if s == 0 and SER.shape[2]:
                        smin = _mn(smin, _mn(f0, f1))
                        cmax = _mx(cmax, _mx(c0, c1))
                        slmax = _mx(slmax, sl)
                    P[i] = (f0 * h[LV[q, i, 0, 2]] + f1 * h[LV[q, i, 1, 2]]) if m else 0.0
                    tv[i] = h[time_idx[i]]
                if s == 0 and SER.shape[2]:
                    c = col0 + kk
                    SER[q, 0, c], SER[q, 1, c], SER[q, 2, c] = smin, cmax, slmax
                # the samples in time order (insertion sort: stable, as numpy's on a few values)
                for i in range(n):
                    order[i] = i
                for i in range(1, n):
                    j = i
                    while j > 0 and tv[order[j - 1]] > tv[order[j]]:
                        order[j - 1], order[j] = order[j], order[j - 1]
                        j -= 1
                for i in range(n):
                    W = W + P[order[i]] * dt
                    wmin = _mn(wmin, W)
                    inj = _mx(inj, W - wmin)
            ACC[q, 0, s], ACC[q, 1, s], ACC[q, 2, s], ACC[q, 3, s] = unl, cst, pw, pc
            ACC[q, 4, s], ACC[q, 5, s], ACC[q, 6, s], ACC[q, 7, s] = ps, W, wmin, inj


@njit(cache=True, nogil=True)  # run_batch's threads: the GIL released
def batch_tyre_step(sd, ids, idx, r, s_sat, hot, tc, pairs, tc0, wheel):
    """One control sample of the batched tyre (pe_mujoco.engines.mujoco.tyre.BatchTyreHook)
    for the simulations ``ids``, as its numpy form computes it, element for element: each
    wheel's contact-point slip from ``sd`` (nsim, nsensordata) at the columns ``idx`` (4 per
    wheel: v_x, v_y, omega_x, omega_y), its largest as numpy's max finds it (a NaN anywhere
    gives NaN, not hot), hot where it exceeds ``s_sat[i]`` (m/s); where hot now or on the
    sample before, the pairs' time constants ``tc[i, pairs[p], 0]`` = ``tc0[i, p]`` times
    numpy's maximum(1, slip of the pair's wheel / s_sat[i]); ``hot`` updated."""
    nw = idx.size // 4
    slips = np.empty(nw)
    for ii in range(ids.size):
        i = ids[ii]
        top = -np.inf
        nan = False
        for q in range(nw):
            c = 4 * q
            sx = sd[i, idx[c]] - r * sd[i, idx[c + 3]]
            sy = sd[i, idx[c + 1]] + r * sd[i, idx[c + 2]]
            v = np.sqrt(sx * sx + sy * sy)
            slips[q] = v
            if v != v:
                nan = True
            elif v > top:
                top = v
        now = (not nan) and top > s_sat[i]
        if now or hot[i]:
            for p in range(pairs.size):
                x = slips[wheel[p]] / s_sat[i]
                tc[i, pairs[p], 0] = tc0[i, p] * (x if (x > 1.0 or x != x) else 1.0)
        hot[i] = now


@njit(cache=True, nogil=True)  # run_batch's threads: the GIL released
def monitor_gather(buf, mask, j, history, cols, active):
    """The plausibility monitor's record of a batch (PlausibilityMonitor.record, its numpy
    form ``buf[j] = history[..., cols]``, ``mask[j] = active``): the used sensor-history
    columns of every simulation copied into row ``j`` of the buffer."""
    for i in range(history.shape[0]):
        for c in range(cols.size):
            buf[j, i, c] = history[i, cols[c]]
        mask[j, i] = active[i]
