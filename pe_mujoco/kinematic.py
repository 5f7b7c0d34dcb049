"""Exact kinematic reference: the ideal closed loop of two unicycles, eq. (unicycle).

State: pursuer pose (x_p, y_p, theta_p), evader pose (x_e, y_e, theta_e) in m and rad, plus
the line-of-sight angle lambda = atan2(y_p - y_e, x_p - x_e) integrated as a state, so that
delta = lambda + pi - theta_e and gamma = lambda + pi - theta_p are continuous representatives
(eq. (2)) at every evaluation, RK stage or event iteration alike. The constant 2 pi n offsets
are fixed at t = 0 so that delta0 and gamma0 lie in (-pi, pi].

:func:`simulate` integrates adaptively (scipy DOP853, rtol 1e-10) with event location for
capture (rho <= capture_radius) and, in evasion, a safety breach (rho <= rho_min), and
resamples on a uniform grid. :func:`simulate_batch` is a vectorised fixed-step RK4 for many
initial conditions at once (Monte Carlo), locating capture by cubic Hermite interpolation.
numpy/scipy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from controllers.angles import wrap_to_pi
from pe_mujoco.scenarios import Scenario
from pe_mujoco.trajectory import Trajectory

RTOL = 1e-10
ATOL = 1e-10


def _initial_state(pursuer_pose, evader_pose):
    """(state with lambda, delta offset, gamma offset) for poses (..., 3)."""
    p = np.asarray(pursuer_pose, dtype=float)
    e = np.asarray(evader_pose, dtype=float)
    lam = np.arctan2(p[..., 1] - e[..., 1], p[..., 0] - e[..., 0])
    delta_raw = lam + np.pi - e[..., 2]
    delta0 = wrap_to_pi(delta_raw)
    gamma0 = wrap_to_pi(delta0 + e[..., 2] - p[..., 2])
    off_d = delta0 - delta_raw
    off_g = gamma0 - (lam + np.pi - p[..., 2])
    y0 = np.concatenate([p, e, np.asarray(lam)[..., None]], axis=-1)
    return y0, off_d, off_g


class _ClosedLoop:
    """Right-hand side of the two-unicycle closed loop for one scenario."""

    def __init__(self, scenario: Scenario, off_d, off_g):
        self.role = scenario.role
        self.agent = scenario.make_agent()
        self.opponent = scenario.make_opponent()
        self.off_d = off_d
        self.off_g = off_g

    def errors(self, y):
        """(rho, delta, gamma) from state(s) y (..., 7)."""
        dx = y[..., 0] - y[..., 3]
        dy = y[..., 1] - y[..., 4]
        rho = np.hypot(dx, dy)
        lam = y[..., 6]
        delta = lam + np.pi - y[..., 5] + self.off_d
        gamma = lam + np.pi - y[..., 2] + self.off_g
        return rho, delta, gamma

    def commands(self, t, y):
        """((v_p, w_p), (v_e, w_e)) at state(s) y."""
        rho, delta, gamma = self.errors(y)
        a = self.agent.command(t, rho, delta, gamma)
        o = self.opponent.command(t, rho, delta, gamma)
        return (a, o) if self.role == "pursuit" else (o, a)

    def __call__(self, t, y):
        (vp, wp), (ve, we) = self.commands(t, y)
        cp, sp = math.cos(y[2]), math.sin(y[2])
        ce, se = math.cos(y[5]), math.sin(y[5])
        dxp, dyp = vp * cp, vp * sp
        dxe, dye = ve * ce, ve * se
        dx, dy = y[0] - y[3], y[1] - y[4]
        lam_dot = (dx * (dyp - dye) - dy * (dxp - dxe)) / (dx * dx + dy * dy)
        return np.array([dxp, dyp, wp, dxe, dye, we, lam_dot])


def simulate(scenario: Scenario) -> Trajectory:
    """Integrate the ideal closed loop of ``scenario`` until capture, breach or t_final.

    Returns a Trajectory sampled every ``scenario.sample_dt`` s, plus the exact end point.
    """
    y0, off_d, off_g = _initial_state(scenario.pursuer.as_tuple(), scenario.evader.as_tuple())
    f = _ClosedLoop(scenario, float(off_d), float(off_g))

    def capture(t, y):
        return math.hypot(y[0] - y[3], y[1] - y[4]) - scenario.capture_radius

    capture.terminal = True
    capture.direction = -1
    events = [capture]
    if scenario.role == "evasion":

        def breach(t, y):
            return math.hypot(y[0] - y[3], y[1] - y[4]) - scenario.rho_min

        breach.terminal = True
        breach.direction = -1
        events.append(breach)

    # Integrate piecewise between the strategy's switching times so no step straddles one.
    edges = [0.0, *scenario.breakpoints(), scenario.t_final]
    sols, y, status, t_end = [], y0, "time_limit", scenario.t_final
    for t0, t1 in zip(edges[:-1], edges[1:], strict=True):
        sol = solve_ivp(
            f, (t0, t1), y, method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True, events=events
        )
        if sol.status == -1:
            raise RuntimeError(
                f"{scenario.name}: integration failed at t={sol.t[-1]:.6g}: {sol.message}"
            )
        sols.append(sol)
        y = sol.y[:, -1]
        if sol.status == 1:  # a terminal event
            t_end = float(sol.t[-1])
            status = "captured" if len(sol.t_events[0]) else "safety_breach"
            break

    n = int(math.floor(t_end / scenario.sample_dt + 1e-9))
    t = np.arange(n + 1) * scenario.sample_dt
    if t[-1] < t_end - 1e-12:
        t = np.append(t, t_end)
    else:
        t[-1] = t_end
    Y = np.empty((t.size, 7))
    starts = [s.t[0] for s in sols]
    idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(sols) - 1)
    for i, s in enumerate(sols):
        m = idx == i
        if m.any():
            Y[m] = s.sol(np.clip(t[m], s.t[0], s.t[-1])).T
    Y[-1] = y  # exact end state (event location)
    return _to_trajectory(scenario, f, t, Y, status)


def _to_trajectory(scenario: Scenario, f: _ClosedLoop, t, Y, status: str) -> Trajectory:
    rho, delta, gamma = f.errors(Y)
    (vp, wp), (ve, we) = f.commands(t, Y)
    bc = np.broadcast_to
    cmd_p = np.stack([bc(vp, t.shape), bc(wp, t.shape)], axis=1).astype(float)
    cmd_e = np.stack([bc(ve, t.shape), bc(we, t.shape)], axis=1).astype(float)
    reo = np.asarray(f.agent.reorientation_error(rho, delta, gamma), dtype=float)
    captured = status == "captured"
    breached = status == "safety_breach"
    if scenario.role == "evasion" and not breached:
        breached = bool(np.any(rho <= scenario.rho_min))
    return Trajectory(
        t=t,
        pursuer_pose=Y[:, 0:3].copy(),
        evader_pose=Y[:, 3:6].copy(),
        rho=rho,
        delta=delta,
        gamma=gamma,
        cmd_pursuer=cmd_p,
        cmd_evader=cmd_e,
        reorientation_error=bc(reo, t.shape).copy(),
        role=scenario.role,
        captured=captured,
        capture_time=float(t[-1]) if captured else None,
        safety_violated=breached,
        breach_time=float(t[-1]) if status == "safety_breach" else None,
        status=status,
        meta={"model": "kinematic", "scenario": scenario.name, "integrator": "DOP853"},
    )


@dataclass
class BatchResult:
    """Per-episode results of :func:`simulate_batch` (arrays of length N)."""

    captured: np.ndarray  # bool
    capture_time: np.ndarray  # s, NaN if not captured
    breached: np.ndarray  # bool, rho <= rho_min (evasion)
    min_range: np.ndarray  # m
    max_range: np.ndarray  # m
    final_errors: np.ndarray  # (N, 3) rho, delta, gamma at capture or t_final


def simulate_batch(
    scenario: Scenario, pursuer_poses, evader_poses, dt: float = 1e-3
) -> BatchResult:
    """Fixed-step RK4 of ``scenario``'s closed loop for N initial pose pairs at once.

    ``pursuer_poses`` and ``evader_poses`` are (N, 3) arrays (m, m, rad). The step ``dt`` (s)
    must resolve the c/rho gain near capture (dt * c / capture_radius < 2.7 for RK4); the
    default 1 ms gives capture times within 0.1% of :func:`simulate` on the paper's cases.
    """
    if not dt > 0:
        raise ValueError(f"dt={dt!r} is out of range: allowed dt > 0 (s)")
    y, off_d, off_g = _initial_state(pursuer_poses, evader_poses)
    y = np.atleast_2d(y).astype(float)
    f = _ClosedLoop(scenario, np.atleast_1d(off_d), np.atleast_1d(off_g))
    N = y.shape[0]
    rc = scenario.capture_radius
    rmin = scenario.rho_min if scenario.role == "evasion" else -np.inf

    def rhs(t, Y):
        (vp, wp), (ve, we) = f.commands(t, Y)
        cp, sp = np.cos(Y[:, 2]), np.sin(Y[:, 2])
        ce, se = np.cos(Y[:, 5]), np.sin(Y[:, 5])
        dxp, dyp, dxe, dye = vp * cp, vp * sp, ve * ce, ve * se
        dx, dy = Y[:, 0] - Y[:, 3], Y[:, 1] - Y[:, 4]
        lam_dot = (dx * (dyp - dye) - dy * (dxp - dxe)) / (dx * dx + dy * dy)
        return np.stack([dxp, dyp, wp, dxe, dye, we, lam_dot], axis=1)

    def rho_and_rate(Y, dY):
        dx, dy = Y[:, 0] - Y[:, 3], Y[:, 1] - Y[:, 4]
        r = np.hypot(dx, dy)
        return r, (dx * (dY[:, 0] - dY[:, 3]) + dy * (dY[:, 1] - dY[:, 4])) / r

    OD, OG = f.off_d, f.off_g
    active = np.ones(N, dtype=bool)
    t_cap = np.full(N, np.nan)
    breached = np.zeros(N, dtype=bool)
    final = np.zeros((N, 3))
    k1 = rhs(0.0, y)
    rho, rdot = rho_and_rate(y, k1)
    rmin_seen, rmax_seen = rho.copy(), rho.copy()
    n_steps = int(math.ceil(scenario.t_final / dt - 1e-9))
    t = 0.0
    ids = np.arange(N)
    for _ in range(n_steps):
        h = min(dt, scenario.t_final - t)
        f.off_d, f.off_g = OD[ids], OG[ids]
        ya, k1a = y[ids], k1[ids]
        k2 = rhs(t + h / 2, ya + h / 2 * k1a)
        k3 = rhs(t + h / 2, ya + h / 2 * k2)
        k4 = rhs(t + h, ya + h * k3)
        yn = ya + h / 6 * (k1a + 2 * k2 + 2 * k3 + k4)
        k1n = rhs(t + h, yn)
        r0, rd0 = rho[ids], rdot[ids]
        r1, rd1 = rho_and_rate(yn, k1n)
        y[ids], k1[ids], rho[ids], rdot[ids] = yn, k1n, r1, rd1
        rmin_seen[ids] = np.minimum(rmin_seen[ids], r1)
        rmax_seen[ids] = np.maximum(rmax_seen[ids], r1)
        t += h
        hit = r1 <= rc
        brk = r1 <= rmin
        done = hit | brk
        if done.any():
            for j in np.flatnonzero(done):
                i = ids[j]
                level = rc if hit[j] else rmin
                s_frac = _hermite_root(r0[j], rd0[j], r1[j], rd1[j], h, level)
                if hit[j]:
                    t_cap[i] = t - h + h * s_frac
                    rmin_seen[i] = rc
                else:
                    breached[i] = True
            active[ids[done]] = False
            ids = np.flatnonzero(active)
        if ids.size == 0:
            break
    f.off_d, f.off_g = OD, OG
    rho_f, delta_f, gamma_f = f.errors(y)
    final = np.stack([rho_f, delta_f, gamma_f], axis=1)
    return BatchResult(
        captured=~np.isnan(t_cap),
        capture_time=t_cap,
        breached=breached,
        min_range=rmin_seen,
        max_range=rmax_seen,
        final_errors=final,
    )


def _hermite_root(r0: float, d0: float, r1: float, d1: float, h: float, level: float) -> float:
    """Fraction s in [0, 1] where the cubic Hermite interpolant of rho crosses ``level``."""

    def p(s):
        h00 = 2 * s**3 - 3 * s**2 + 1
        h10 = s**3 - 2 * s**2 + s
        h01 = -2 * s**3 + 3 * s**2
        h11 = s**3 - s**2
        return h00 * r0 + h10 * h * d0 + h01 * r1 + h11 * h * d1 - level

    lo, hi = 0.0, 1.0
    if p(lo) <= 0:
        return 0.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if p(mid) > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
