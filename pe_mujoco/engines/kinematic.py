"""Exact kinematic reference: the ideal closed loop of two unicycles, eq. (unicycle).

State: pursuer pose (x_p, y_p, theta_p), evader pose (x_e, y_e, theta_e) in m and rad, plus
the line-of-sight angle lambda = atan2(y_p - y_e, x_p - x_e) integrated as a state, so that
delta = lambda + pi - theta_e and gamma = lambda + pi - theta_p are continuous representatives
(eq. (2)) at every evaluation, RK stage or event iteration alike. The constant 2 pi n offsets
are fixed at t = 0 so that delta0 and gamma0 lie in (-pi, pi].

:func:`simulate` integrates adaptively (scipy DOP853, rtol 1e-10; LSODA above a gain of
:data:`STIFF_GAIN` 1/s, where the loop is stiff) with event location for
capture (rho <= capture_radius) and, in evasion, a safety breach (rho <= rho_min), and
resamples on a uniform grid. :func:`simulate_batch` is a vectorised RK4 for many initial
conditions at once (Monte Carlo, sweeps), with a per-episode step set by the closed loop's
stiffness, locating capture by cubic Hermite interpolation.
numpy/scipy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from controllers.angles import wrap_to_pi
from controllers.team import nearest_target, switch_margins, weighted_command
from controllers.wheels import WheelGeometry, saturate_unicycle
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.registry import OPPONENTS
from pe_mujoco.spec.scenarios import Scenario, ScenarioError
from pe_mujoco.spec.trajectory import Trajectory, pursuer_key

RTOL = 1e-10
ATOL = 1e-10
#: The exact integrator's progress guard: past STALL_MIN_EVALS evaluations of the closed loop
#: in one segment, more than STALL_EVALS_PER_S per simulated second means it makes no
#: progress. The paper's cases take 14-29 evaluations per simulated second (1,400-2,900 in
#: all); a loop that switches on its own state (an opponent turning at omega_M sign(sin
#: delta)) chatters on the switching surface with steps of 1e-9 s and would never end.
STALL_MIN_EVALS = 20_000
STALL_EVALS_PER_S = 100_000


class IntegrationStalled(ScenarioError):
    """The exact integrator stopped making progress (chattering on a state switch)."""


class _ProgressGuard:
    """Counts the closed loop's evaluations in a segment and stops a stalled one."""

    def __init__(self, name: str, gain: float = 0.0) -> None:
        self.name = name
        self.gain = gain  # the law's gain (1/s) when above STIFF_GAIN: a stall then names it
        self.start(0.0)

    def start(self, t0: float) -> None:
        self.t0, self.n = t0, 0

    def __call__(self, t: float) -> None:
        self.n += 1
        if self.n > STALL_MIN_EVALS and self.n > STALL_EVALS_PER_S * max(t - self.t0, 1e-300):
            if self.gain > STIFF_GAIN:
                raise IntegrationStalled(
                    f"{self.name}: the kinematic integrator makes no progress near t = {t:.6g} "
                    f"s: the law's gain {self.gain:g} 1/s makes the closed loop too stiff even "
                    "for the implicit method (LSODA, rtol 1e-10; law.k = 1e6 integrates in "
                    "seconds): use a smaller gain, or run the MuJoCo model"
                )
            raise IntegrationStalled(
                f"{self.name}: the kinematic integrator makes no progress near t = {t:.6g} s "
                f"({self.n:,} evaluations of the closed loop for {t - self.t0:.3g} s): the loop "
                "switches on its own state there (chattering, e.g. an opponent whose turn rate "
                "is the sign of an error), which no ODE step crosses; give the switch a smooth "
                "form (tanh(x / width)) or run the MuJoCo model, whose fixed step has no such "
                "limit"
            )


#: Above this gain (1/s: the law's k, or a pure pursuit's gain) the closed loop is stiff and
#: the explicit DOP853 crawls (k = 1e3: 21 s, 1e6: over 120 s for pursuit-case1); such runs
#: integrate with LSODA, which switches to an implicit BDF method where the loop is stiff
#: (k = 1e3: 1.5 s, 1e6: 1.6 s; capture times within 3e-9 relative of DOP853 at k = 100,
#: shared machine, /tmp timings in the issue-19 report).
STIFF_GAIN = 100.0


def law_gain(scenario: Scenario) -> float:
    """The largest gain of the agent's law (1/s): its k, or a pure pursuit's gain."""
    return max(float(getattr(scenario.law, "k", 0.0) or 0.0),
               float(getattr(scenario.law, "gain", 0.0) or 0.0))  # fmt: skip


def integrator_for(scenario: Scenario) -> str:
    """The solve_ivp method: DOP853, or LSODA for a stiff loop (gain > :data:`STIFF_GAIN`)."""
    return "LSODA" if law_gain(scenario) > STIFF_GAIN else "DOP853"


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


def _wheel_limit(scenario: Scenario):
    """(geometry, wheel-speed limit rad/s, policy) of ``[kinematic] wheel_limit``, else None."""
    if not scenario.kinematic.wheel_limit:
        return None
    mj = scenario.mujoco
    rs = mj.robot_spec
    return (WheelGeometry(rs.wheel_radius_m, rs.track_m), float(mj.wheel_speed_limit_rad_s),
            mj.saturation_policy)  # fmt: skip


class _ClosedLoop:
    """Right-hand side of the two-unicycle closed loop for one scenario.

    With ``scenario.kinematic.wheel_limit`` each robot's command passes through the robot's
    wheel-speed limit (controllers.wheels.saturate_unicycle) before it moves the unicycle."""

    def __init__(self, scenario: Scenario, off_d, off_g):
        self.role = scenario.role
        self.agent = scenario.make_agent()
        self.opponent = scenario.make_opponent()
        self.off_d = off_d
        self.off_g = off_g
        self.limit = _wheel_limit(scenario)

    def executed(self, v, w):
        """(v, omega, saturated) the unicycle executes for the command (v m/s, omega rad/s):
        the command itself without a wheel limit; elementwise on arrays."""
        if self.limit is None:
            return v, w, np.zeros(np.shape(v))
        if np.ndim(v) == 0 and np.ndim(w) == 0:
            return saturate_unicycle(v, w, *self.limit)
        vb, wb = np.broadcast_arrays(np.asarray(v, float), np.asarray(w, float))
        pairs = zip(vb.ravel(), wb.ravel(), strict=True)
        out = np.array([saturate_unicycle(a, b, *self.limit) for a, b in pairs])
        return (out[:, 0].reshape(vb.shape), out[:, 1].reshape(vb.shape),
                out[:, 2].reshape(vb.shape))  # fmt: skip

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
        if self.limit is not None:
            vp, wp, _ = self.executed(vp, wp)
            ve, we, _ = self.executed(ve, we)
        cp, sp = math.cos(y[2]), math.sin(y[2])
        ce, se = math.cos(y[5]), math.sin(y[5])
        dxp, dyp = vp * cp, vp * sp
        dxe, dye = ve * ce, ve * se
        dx, dy = y[0] - y[3], y[1] - y[4]
        lam_dot = (dx * (dyp - dye) - dy * (dxp - dxe)) / (dx * dx + dy * dy)
        return np.array([dxp, dyp, wp, dxe, dye, we, lam_dot])


class _TeamLoop:
    """Right-hand side of N pursuers and one evader (issue 21), N >= 2.

    State y: pursuer 1's pose, the evader's pose and the LOS angle lambda_1 (as the
    one-on-one state), then per further pursuer i its pose and lambda_i: 7 + 4 (N - 1) values.
    Each pursuer's law (pursuit) or strategy (evasion) reacts to its own pair's errors; the
    evader's strategy (pursuit) or law (evasion) to its target (rule ``nearest``: ``target``,
    fixed between the switch events :meth:`switches`) or to every pair (``weighted``):
    controllers.team."""

    def __init__(self, scenario: Scenario, off_d, off_g):
        self.role = scenario.role
        self.n = scenario.n_pursuers
        self.rule = scenario.team.evader_rule
        self.h = scenario.team.hysteresis
        pairs = scenario.pairs()
        if self.role == "pursuit":
            self.pursuers = [pr.make_agent() for pr in pairs]
            self.evader = scenario.make_opponent()
        else:
            self.pursuers = [pr.make_opponent() for pr in pairs]
            self.evader = scenario.make_agent()
        #: the laws whose reorientation error each pair reports (as one-on-one: the agent's)
        self.agents = self.pursuers if self.role == "pursuit" else [self.evader] * self.n
        self.off_d = np.asarray(off_d, float)
        self.off_g = np.asarray(off_g, float)
        self.pose = np.array([0] + [7 + 4 * (i - 1) for i in range(1, self.n)])
        self.lam = np.array([6] + [10 + 4 * (i - 1) for i in range(1, self.n)])
        self.target = 0
        self.limit = _wheel_limit(scenario)
        #: the pursuers' one law (or strategy) when they all have the same one (frozen
        #: dataclasses, equal by value): one call on every pair's errors, (..., N), not N
        #: calls. numpy's loops are elementwise, so each pair's command is the same double
        #: as from a call on its own errors (tests/test_team.py checks this on every law and
        #: opponent); None: a call per pursuer.
        self.shared = self.pursuers[0] if _all_equal(self.pursuers) else None

    executed = _ClosedLoop.executed

    def errors(self, y):
        """(rho, delta, gamma), each (..., N), from state(s) y (..., 7 + 4 (N - 1))."""
        px = y[..., self.pose]
        py = y[..., self.pose + 1]
        pth = y[..., self.pose + 2]
        ex, ey, eth = y[..., 3:4], y[..., 4:5], y[..., 5:6]
        rho = np.hypot(px - ex, py - ey)
        lam = y[..., self.lam]
        delta = lam + np.pi - eth + self.off_d
        gamma = lam + np.pi - pth + self.off_g
        return rho, delta, gamma

    def commands(self, t, y, target=None):
        """(v_p, w_p) each (..., N) and (v_e, w_e) (...,) at state(s) y; ``target``: the
        evader's target (an index, or an index array over samples) under the nearest rule."""
        rho, delta, gamma = self.errors(y)
        tn = t if np.ndim(t) == 0 else np.asarray(t)[..., None]  # samples' times over pairs
        if self.shared is not None:
            v, w = self.shared.command(tn, rho, delta, gamma)
            vp, wp = (np.array(np.broadcast_to(x, rho.shape), dtype=float) for x in (v, w))
        else:
            vp, wp = [], []
            for i, law in enumerate(self.pursuers):
                v, w = law.command(t, rho[..., i], delta[..., i], gamma[..., i])
                vp.append(np.broadcast_to(v, np.shape(rho[..., i])))
                wp.append(np.broadcast_to(w, np.shape(rho[..., i])))
            vp, wp = np.stack(vp, axis=-1), np.stack(wp, axis=-1)
        if self.rule == "weighted":  # the evader's command against every pair: one call
            ev, ew = self.evader.command(tn, rho, delta, gamma)
            ve, we = weighted_command(np.broadcast_to(ev, rho.shape),
                                      np.broadcast_to(ew, rho.shape), rho)  # fmt: skip
        else:
            j = self.target if target is None else target
            if np.ndim(j) == 0:
                ve, we = self.evader.command(t, rho[..., j], delta[..., j], gamma[..., j])
            else:
                ix = np.arange(len(j))
                ve, we = self.evader.command(t, rho[ix, j], delta[ix, j], gamma[ix, j])
        return (vp, wp), (ve, we)

    def switches(self):
        """Event functions of the nearest rule: pursuer j becomes the target when
        rho_j < (1 - h) rho_target (controllers.team.switch_margins)."""
        out = []
        for j in range(self.n):

            def ev(t, y, j=j):
                rho = self.errors(y)[0]
                return float(switch_margins(rho, self.target, self.h)[j])

            ev.terminal = True
            ev.direction = -1
            out.append(ev)
        return out

    def __call__(self, t, y):
        (vp, wp), (ve, we) = self.commands(t, y)
        if self.limit is not None:
            vp, wp, _ = self.executed(vp, wp)
            ve, we, _ = self.executed(ve, we)
        ce, se = math.cos(y[5]), math.sin(y[5])
        dxe, dye = ve * ce, ve * se
        out = np.empty_like(y)
        out[3], out[4], out[5] = dxe, dye, we
        th = y[self.pose + 2]
        dxp, dyp = vp * np.cos(th), vp * np.sin(th)
        dx, dy = y[self.pose] - y[3], y[self.pose + 1] - y[4]
        out[self.pose], out[self.pose + 1], out[self.pose + 2] = dxp, dyp, wp
        out[self.lam] = (dx * (dyp - dye) - dy * (dxp - dxe)) / (dx * dx + dy * dy)
        return out


def _all_equal(objs) -> bool:
    """Whether every object of the list equals the first (by value)."""
    try:
        return all(o == objs[0] for o in objs[1:])
    except Exception:  # an object whose == is not a bool (arrays inside): not shared
        return False


def _team_initial_state(scenario: Scenario):
    """(state, delta offsets, gamma offsets) of a team (the layout of :class:`_TeamLoop`)."""
    e = scenario.evader.as_tuple()
    parts, od, og = [], [], []
    for i, p in enumerate(scenario.pursuer_poses()):
        y0, d, g = _initial_state(p.as_tuple(), e)
        parts.append(y0 if i == 0 else np.append(y0[0:3], y0[6]))
        od.append(float(d))
        og.append(float(g))
    return np.concatenate(parts), np.array(od), np.array(og)


def simulate(scenario: Scenario) -> Trajectory:
    """Integrate the ideal closed loop of ``scenario`` until capture, breach or t_final.

    Returns a Trajectory sampled every ``scenario.sample_dt`` s, plus the exact end point.
    A team (N > 1 pursuers, issue 21) integrates N + 1 unicycles (:class:`_TeamLoop`): capture
    by any pursuer, in evasion a breach by any pursuer, and the evader's target switches of the
    nearest rule are events located by the integrator; the Trajectory has the team series
    (pe_mujoco.spec.trajectory). Raises :class:`IntegrationStalled` (a ScenarioError: one line)
    when the loop switches on its own state and the integrator stops making progress (see
    ``STALL_EVALS_PER_S``).
    """
    team = scenario.n_pursuers > 1
    if team:
        y0, off_d, off_g = _team_initial_state(scenario)
        f = _TeamLoop(scenario, off_d, off_g)
        f.target = nearest_target(f.errors(y0)[0], None, f.h)
        events = _team_events(scenario, f)
    else:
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
    n_end = scenario.n_pursuers * (2 if scenario.role == "evasion" else 1) if team else len(events)

    # Integrate piecewise between the strategy's switching times so no step straddles one.
    edges = [0.0, *scenario.breakpoints(), scenario.t_final]
    sols, y, status, t_end = [], y0, "time_limit", scenario.t_final
    method = integrator_for(scenario)
    guard = _ProgressGuard(scenario.name, law_gain(scenario) if method == "LSODA" else 0.0)
    by, switched = None, []  # the pursuer that ended the run; the target switches (t, j)

    def rhs(t, y):
        guard(t)
        return f(t, y)

    for t0, t1 in zip(edges[:-1], edges[1:], strict=True):
        guard.start(t0)
        while True:
            sol = solve_ivp(
                rhs, (t0, t1), y, method=method, rtol=RTOL, atol=ATOL, dense_output=True,
                events=events,
            )  # fmt: skip
            if sol.status == -1:
                raise RuntimeError(
                    f"{scenario.name}: integration failed at t={sol.t[-1]:.6g}: {sol.message}"
                )
            sols.append(sol)
            y = sol.y[:, -1]
            if sol.status != 1:
                break
            fired = min(range(len(events)), key=lambda k: (len(sol.t_events[k]) == 0, k))
            if fired >= n_end:  # the evader's target switched (nearest rule): go on
                f.target = fired - n_end
                t0 = float(sol.t[-1])
                switched.append((t0, f.target))
                continue
            t_end = float(sol.t[-1])
            if team:
                status = "captured" if fired < scenario.n_pursuers else "safety_breach"
                by = fired % scenario.n_pursuers
            else:
                status = "captured" if len(sol.t_events[0]) else "safety_breach"
            break
        if status != "time_limit":
            break

    n = int(math.floor(t_end / scenario.sample_dt + 1e-9))
    t = np.arange(n + 1) * scenario.sample_dt
    if t[-1] < t_end - 1e-12:
        t = np.append(t, t_end)
    else:
        t[-1] = t_end
    width = y0.size
    starts = [s.t[0] for s in sols]

    def state(times):
        times = np.clip(np.asarray(times, dtype=float), 0.0, t_end)
        i = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(sols) - 1)
        out = np.empty((times.size, width))
        for j, s in enumerate(sols):
            m = i == j
            if m.any():
                out[m] = s.sol(np.clip(times[m], s.t[0], s.t[-1])).T
        return times, out

    Y = state(t)[1]
    Y[-1] = y  # exact end state (event location)
    if team:
        initial = nearest_target(f.errors(y0)[0], None, f.h)
        traj = _team_trajectory(scenario, f, t, Y, status, by, initial, switched)

        def dense(times):
            tt, Yd = state(times)
            return _team_series(scenario, f, tt, Yd, initial, switched)
    else:
        traj = _to_trajectory(scenario, f, t, Y, status)

        def dense(times):
            """The run's series (as in the Trajectory) at any ``times`` in [0, end] (s), from
            the integrator's dense output (DOP853: its 7th-order interpolant)."""
            tt, Yd = state(times)
            return _series(scenario, f, tt, Yd)

    traj.dense = dense
    return traj


#: A team evasion run ends as a safety breach when a range falls to rho_min (1 + this): the
#: evasion law's gain c / (rho - rho_min) diverges at the margin and, against several pursuers,
#: nothing keeps rho away from it (a pincer drives two ranges to rho_min together, the turn rate
#: to +-infinity), so no integrator reaches rho = rho_min itself; 1e-4 is 0.5 mm at 5 m.
TEAM_BREACH_REL = 1e-4


def breach_level(scenario: Scenario) -> float | None:
    """The range (m) at which a run ends as a safety breach: rho_min, or for a team
    rho_min (1 + :data:`TEAM_BREACH_REL`); None in pursuit."""
    if scenario.role != "evasion":
        return None
    return scenario.rho_min * (1 + TEAM_BREACH_REL) if scenario.n_pursuers > 1 else scenario.rho_min


def _team_events(scenario: Scenario, f: _TeamLoop) -> list:
    """Capture by each pursuer, in evasion a breach by each (:func:`breach_level`), then
    (nearest rule) the evader's target switches: the events of a team run, in that order."""
    levels = [scenario.capture_radius]
    if scenario.role == "evasion":
        levels.append(breach_level(scenario))
    events = []
    for level in levels:
        for i in range(f.n):

            def ev(t, y, i=i, level=level):
                return float(f.errors(y)[0][i]) - level

            ev.terminal = True
            ev.direction = -1
            events.append(ev)
    if f.rule == "nearest":
        events += f.switches()
    return events


def _targets(t, initial: int, switched, rule: str) -> np.ndarray:
    """The evader's target at each time (s): -1 under the weighted rule."""
    if rule == "weighted":
        return np.full(np.shape(t), -1, dtype=int)
    out = np.full(np.shape(t), initial, dtype=int)
    for ts, j in switched:
        out[np.asarray(t) >= ts] = j
    return out


def _team_series(scenario, f: _TeamLoop, t, Y, initial, switched) -> dict[str, np.ndarray]:
    """A team run's series at times t (s) from states Y: pursuer 1's one-on-one series, the
    team's stacked ``team_*`` series and, with a wheel limit, each robot's executed command
    (pe_mujoco.spec.trajectory)."""
    rho, delta, gamma = f.errors(Y)
    target = _targets(t, initial, switched, f.rule)
    (vp, wp), (ve, we) = f.commands(t, Y, target=np.maximum(target, 0))
    bc = np.broadcast_to
    reo = np.stack([
        np.asarray(bc(a.reorientation_error(rho[:, i], delta[:, i], gamma[:, i]), t.shape), float)
        for i, a in enumerate(f.agents)
    ], axis=1)  # fmt: skip
    cmd_p = np.stack([vp, wp], axis=2).astype(float)
    cmd_e = np.stack([bc(ve, t.shape), bc(we, t.shape)], axis=1).astype(float)
    pose = np.stack([Y[:, i : i + 3] for i in f.pose], axis=1)
    out = {"t": t, "rho": rho[:, 0], "delta": delta[:, 0], "gamma": gamma[:, 0],
           "cmd_pursuer": cmd_p[:, 0], "cmd_evader": cmd_e,
           "reorientation_error": reo[:, 0].copy(), "team_pursuer_pose": pose,
           "team_rho": rho, "team_delta": delta, "team_gamma": gamma, "team_cmd_pursuer": cmd_p,
           "team_reorientation_error": reo, "team_target": target}  # fmt: skip
    if f.limit is not None:
        cmds = [(pursuer_key("pursuer", i), cmd_p[:, i]) for i in range(f.n)]
        for role, cmd in [*cmds, ("evader", cmd_e)]:
            v, w, sat = f.executed(cmd[:, 0], cmd[:, 1])
            out[f"{role}_forward_speed_m_s"] = np.asarray(v, float)
            out[f"{role}_yaw_rate_rad_s"] = np.asarray(w, float)
            out[f"{role}_saturated"] = np.asarray(sat, float)
    return out


def _team_trajectory(scenario, f: _TeamLoop, t, Y, status, by, initial, switched) -> Trajectory:
    ser = _team_series(scenario, f, t, Y, initial, switched)
    captured = status == "captured"
    breached = status == "safety_breach"
    breached_by = by if breached else None
    if scenario.role == "evasion" and not breached:
        below = np.any(ser["team_rho"] <= breach_level(scenario), axis=0)
        if below.any():
            breached, breached_by = True, int(np.argmax(below))
    team = {k: v for k, v in ser.items() if k.startswith("team_")}
    extra = {k: v for k, v in ser.items() if k.endswith(("_m_s", "_rad_s", "_saturated"))}
    return Trajectory(
        t=t, pursuer_pose=Y[:, 0:3].copy(), evader_pose=Y[:, 3:6].copy(), rho=ser["rho"],
        delta=ser["delta"], gamma=ser["gamma"], cmd_pursuer=ser["cmd_pursuer"],
        cmd_evader=ser["cmd_evader"], reorientation_error=ser["reorientation_error"],
        role=scenario.role, captured=captured,
        capture_time=float(t[-1]) if captured else None, safety_violated=breached,
        breach_time=float(t[-1]) if status == "safety_breach" else None, status=status,
        extra={**team, **extra},
        meta={
            "model": "kinematic", "scenario": scenario.name,
            "integrator": integrator_for(scenario),
            "wheel_limit": bool(scenario.kinematic.wheel_limit),
            "n_pursuers": scenario.n_pursuers, "captured_by": by if captured else None,
            "breached_by": breached_by, "evader_rule": f.rule,
            "breach_level_m": breach_level(scenario),
            "target_switches": [[float(ts), int(j)] for ts, j in switched],
        },
    )  # fmt: skip


def _series(scenario: Scenario, f: _ClosedLoop, t, Y) -> dict[str, np.ndarray]:
    """The Trajectory's series of states Y (..., 7) at times t (s): errors, the laws'
    commands, the reorientation error and, with a wheel limit, the executed commands."""
    rho, delta, gamma = f.errors(Y)
    (vp, wp), (ve, we) = f.commands(t, Y)
    bc = np.broadcast_to
    cmd_p = np.stack([bc(vp, t.shape), bc(wp, t.shape)], axis=1).astype(float)
    cmd_e = np.stack([bc(ve, t.shape), bc(we, t.shape)], axis=1).astype(float)
    reo = np.asarray(f.agent.reorientation_error(rho, delta, gamma), dtype=float)
    out = {"t": t, "rho": rho, "delta": delta, "gamma": gamma, "cmd_pursuer": cmd_p,
           "cmd_evader": cmd_e, "reorientation_error": bc(reo, t.shape).copy()}  # fmt: skip
    if f.limit is not None:
        for role, cmd in (("pursuer", cmd_p), ("evader", cmd_e)):
            v, w, sat = f.executed(cmd[:, 0], cmd[:, 1])
            out[f"{role}_forward_speed_m_s"] = np.asarray(v, float)
            out[f"{role}_yaw_rate_rad_s"] = np.asarray(w, float)
            out[f"{role}_saturated"] = np.asarray(sat, float)
    return out


def _to_trajectory(scenario: Scenario, f: _ClosedLoop, t, Y, status: str) -> Trajectory:
    ser = _series(scenario, f, t, Y)
    rho, cmd_p, cmd_e = ser["rho"], ser["cmd_pursuer"], ser["cmd_evader"]
    delta, gamma, reo = ser["delta"], ser["gamma"], ser["reorientation_error"]
    bc = np.broadcast_to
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
        extra={k: v for k, v in ser.items() if k.endswith(("_m_s", "_rad_s", "_saturated"))},
        meta={
            "model": "kinematic",
            "scenario": scenario.name,
            "integrator": integrator_for(scenario),
            "wheel_limit": bool(scenario.kinematic.wheel_limit),
        },  # fmt: skip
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
    #: s, NaN unless the state became non-finite: the last time it was finite
    diverged_time: np.ndarray | None = None


def simulate_batch(
    scenario: Scenario,
    pursuer_poses,
    evader_poses,
    dt: float | None = None,
    *,
    max_dt: float = 0.02,
    rk_limit: float = 0.3,
    jump_dt: float = 1e-3,
    min_dt: float = 1e-3,
    observer=None,
    opponent=None,
) -> BatchResult:
    """RK4 of ``scenario``'s closed loop for N initial pose pairs at once.

    ``pursuer_poses`` and ``evader_poses`` are (N, 3) arrays (m, m, rad).

    Step size, per episode (each episode carries its own time):

    - ``dt`` given (s): fixed step ``dt``. It must resolve the c/rho gain near capture
      (dt * c / capture_radius < 2.7 for RK4); 1 ms gives capture times within 0.1% of
      :func:`simulate` on the paper's cases.
    - ``dt=None`` (default): adaptive, h = clip(rk_limit / lambda, min_dt, max_dt), lambda the
      local stiffness of the closed loop: |d omega / d angle| of the agent's law (finite
      difference on gamma in pursuit, delta in evasion: the c/rho, c/(rho - rho_min) and k
      terms and any clipping) plus (v_p + v_e)/rho. RK4 is stable for h lambda < 2.78;
      rk_limit = 0.3 keeps a factor 9 and gives capture times within 1e-5 relative of
      :func:`simulate` (tests/test_kinematic.py, tests/test_sweep.py). The step is cut so
      that no step straddles a switching time of the opponent's strategy, nor t_final.
      Where the agent's law is discontinuous (the half-global law outside its domain,
      where it can chatter) the step is ``rk_limit * jump_dt`` rather than resolving the
      jump. The step never goes below ``min_dt`` (1 ms, RK4-stable up to a stiffness of
      2800 1/s): a stiff loop that does not capture (the half-global law sliding outside
      its domain) then costs no more than the fixed 1 ms step. A smooth loop stiffer than
      that (gains k >~ 2800 1/s) steps below the floor, at h = 2 / lambda, so RK4 stays
      stable; an episode whose state still becomes non-finite ends there
      (``diverged_time``, ``final_errors`` NaN).

    Finished episodes (capture, breach) leave the arrays, so the cost follows the episodes
    still running. Crossings are located by cubic Hermite interpolation of rho.

    Cost: per step, four evaluations of the closed loop; the law's finite differences for
    the stiffness ride along with the one at the step's end (one call on a (3, n) stack:
    laws broadcast), which also gives the observer its commands and the next step its k1.
    The step's end is evaluated at the step's end time except on a step that ends on a
    switching time, where the next step starts from the strategy's right-hand value
    (t + 1e-9) and its k1 is evaluated apart. A time-only opponent (the registry's
    ``time_only``) is evaluated once for both mid-step stages and once for the end. At a
    few thousand episodes numpy's per-call overhead is about half the cost, so the cost
    per episode falls with the batch size (2000 episodes of 100 s pursuit: ~0.5 ms each
    on this 2-core machine); the headings' cos and sin come from tan(theta / 2)
    (:func:`_cos_sin`, within 2.3e-16 of np.cos, np.sin, a third of their cost).

    ``observer(idx, t, rho, delta, gamma, (v_p, w_p), (v_e, w_e))``, if given, sees every
    accepted step of the running episodes (``idx``: their indices in the caller's order;
    arrays over them), including t = 0 and the step that ends each episode: the time series
    for per-sample checks (pe_mujoco.theory.guarantees) without a Trajectory per episode. The
    arrays it gets are not modified afterwards (it may keep them); ``idx`` is the same
    object from call to call until an episode ends.

    ``opponent``: a vectorised strategy with one row per episode and ``take(ix)`` (e.g.
    :class:`controllers.strategies.KnotTurnRateBatch`) replacing the scenario's, so episodes
    with different opponent inputs run together (the falsifier's populations); the
    scenario's breakpoints must cover its switching times.
    """
    if scenario.n_pursuers > 1:
        raise ScenarioError(
            f"{scenario.name}: {scenario.n_pursuers} pursuers: the batched reference integrates "
            "one pair (allowed team.n = 1); a team runs in simulate"
        )
    if scenario.kinematic.wheel_limit:
        raise UserError(
            f"{scenario.name}: kinematic.wheel_limit=true: the batched kinematic kernel has no "
            "wheel limit (allowed: false); run the scenario on its own (pe-mujoco run)"
        )
    if dt is not None and not dt > 0:
        raise ValueError(f"dt={dt!r} is out of range: allowed dt > 0 (s) or None (adaptive)")
    if not max_dt > 0:
        raise ValueError(f"max_dt={max_dt!r} is out of range: allowed max_dt > 0 (s)")
    if not jump_dt > 0:
        raise ValueError(f"jump_dt={jump_dt!r} is out of range: allowed jump_dt > 0 (s)")
    if not 0 < rk_limit <= 2.5:
        raise ValueError(f"rk_limit={rk_limit!r} is out of range: allowed 0 < rk_limit <= 2.5")
    y0, off_d, off_g = _initial_state(pursuer_poses, evader_poses)
    y0 = np.atleast_2d(y0).astype(float)
    N = y0.shape[0]
    OD = np.broadcast_to(np.atleast_1d(off_d), (N,)).astype(float)
    OG = np.broadcast_to(np.atleast_1d(off_g), (N,)).astype(float)
    agent = scenario.make_agent()
    opp_all = opponent
    if opp_all is None:
        opp = scenario.make_opponent()
        # a strategy of time only gives the same command at the two mid-step stages
        time_only = OPPONENTS[scenario.opponent.kind].time_only
    else:
        opp, time_only = opp_all, False
    is_pursuit = scenario.role == "pursuit"
    rc = scenario.capture_radius
    rmin = scenario.rho_min if scenario.role == "evasion" else -np.inf
    r_off = 0.0 if is_pursuit else scenario.rho_min
    t_final = float(scenario.t_final)
    breaks = np.array([*scenario.breakpoints(), t_final, np.inf])
    fixed = dt is not None
    fd = 1e-6
    h_floor = min(min_dt, max_dt)

    # The state of the running episodes is (7, n): rows x_p, y_p, theta_p, x_e, y_e,
    # theta_e, lambda (contiguous per quantity); O (2, n) their delta and gamma offsets.
    # Pairs of rows go through numpy as one (2, n) view: fewer calls, each one's cost is
    # mostly its overhead at a few thousand episodes.
    def errors(Y, O):
        """(dx, dy) (2, n) m, rho^2 m^2, rho m, (delta, gamma) (2, n) rad."""
        D = Y[0:2] - Y[3:5]
        DD = D * D
        r2 = np.add(DD[0], DD[1])
        return D, r2, np.sqrt(r2), (Y[6] + np.pi) - Y[5::-3] + O  # rows 5, 2: delta, gamma

    def derivative(Y, D, r2, vp, wp, ve, we):
        """dY/dt (7, n) from the commands, and the relative velocity (2, n) (m/s)."""
        out = np.empty_like(Y)
        c, s = _cos_sin(Y[2:6:3])  # theta_p, theta_e (rows 2, 5)
        out[1], out[4] = vp, ve
        np.multiply(out[1:5:3], c, out=out[0:4:3])  # v cos theta (rows 0, 3)
        out[1:5:3] *= s  # v sin theta (rows 1, 4)
        out[2], out[5] = wp, we
        dV = out[0:2] - out[3:5]
        P = D * dV[::-1]  # dx ddy, dy ddx
        np.divide(np.subtract(P[0], P[1]), r2, out=out[6])
        return out, dV

    def stage(t, Y, O, opp, o=None):
        """dY/dt at (t, Y); o: the opponent's command if already known (time only)."""
        D, r2, rho, A = errors(Y, O)
        delta, gamma = A
        a = agent.command(t, rho, delta, gamma)
        if o is None:
            o = opp.command(t, rho, delta, gamma)
        (vp, wp), (ve, we) = (a, o) if is_pursuit else (o, a)
        return derivative(Y, D, r2, vp, wp, ve, we)[0], o

    def at_end(tn, Y, O, opp, o=None):
        """The closed loop at the step's end (tn, Y): errors, commands and, adaptive, the
        law's omega at the angle + fd and + 2 fd (rows 1, 2 of the agent's stacked call);
        o: the opponent's command if already known (time only)."""
        D, r2, rho, A = errors(Y, O)
        delta, gamma = A
        w3 = None
        if fixed:
            a = agent.command(tn, rho, delta, gamma)
        else:
            n = rho.shape[0]
            S = np.empty((3, n))
            x = gamma if is_pursuit else delta
            S[0] = x
            np.add(x, fd, out=S[1])
            np.add(x, 2 * fd, out=S[2])
            v3, w3 = agent.command(tn, rho, delta, S) if is_pursuit else agent.command(
                tn, rho, S, gamma)  # fmt: skip
            # a law's omega that does not depend on the stacked angle comes back (n,)
            w3 = np.asarray(w3)
            if w3.ndim < 2:
                w3 = np.broadcast_to(w3, (3, n))
            v3 = np.asarray(v3)
            a = (v3[0] if v3.ndim == 2 else v3, w3[0])
        if o is None:
            o = opp.command(tn, rho, delta, gamma)
        cp, ce = (a, o) if is_pursuit else (o, a)
        return D, r2, rho, delta, gamma, cp, ce, w3

    def stiffness(w3, vp, ve, r):
        """Local stiffness (1/s) from omega at the angle, + fd, + 2 fd; a law discontinuous
        at the state (the two finite differences disagree) is not resolved below
        ``jump_dt``."""
        w0 = w3[0]
        lam1 = np.abs(w3[1] - w0) / fd
        lam2 = np.abs(w3[2] - w0) / (2 * fd)
        big = np.maximum(lam1, lam2)
        jump = np.abs(lam1 - lam2) > 0.25 * big + 1.0
        lam = np.where(jump, 1.0 / jump_dt, big)
        return lam + (np.abs(vp) + np.abs(ve)) / np.maximum(r - r_off, 1e-12), jump

    t_cap = np.full(N, np.nan)
    t_div = np.full(N, np.nan)  # last finite time of a diverged episode
    breached = np.zeros(N, dtype=bool)
    y_end = y0.T.copy()
    rmin_seen = np.empty(N)
    rmax_seen = np.empty(N)
    # Compacted arrays of the running episodes; `idx` maps them to the caller's order.
    idx = np.arange(N)
    y = np.ascontiguousarray(y0.T)
    t = np.zeros(N)
    O = np.stack([OD, OG])
    if opp_all is not None:
        opp = opp_all.take(idx)
    D, r2, rho, delta, gamma, cp, ce, w3 = at_end(t, y, O, opp)
    (vp, wp), (ve, we) = cp, ce
    k1, dV = derivative(y, D, r2, vp, wp, ve, we)
    P = D * dV
    rdot = np.add(P[0], P[1]) / rho
    if not fixed:
        lam, jump = stiffness(w3, vp, ve, rho)
    rmin_run, rmax_run = rho.copy(), rho.copy()
    nb = breaks[np.searchsorted(breaks, t + 1e-12, side="right")]
    if observer is not None:
        observer(idx, t, rho, delta, gamma, cp, ce)
    while idx.size:
        if fixed:
            h = np.full(idx.size, dt)
        else:
            h = np.minimum(np.maximum(rk_limit / lam, h_floor), max_dt)  # np.clip, cheaper
            # the floor must not take a smooth stiff loop (high gains: k >~ 2800 1/s) past
            # RK4's stability limit (h lam < 2.78): there the step follows the stiffness
            h = np.where(jump, h, np.minimum(h, _RK4_STABLE / lam))
        on_break = t + h >= nb - 1e-9  # snap onto a switching time or t_final
        any_break = on_break.any()
        if any_break:
            h = np.where(on_break, nb - t, h)
        h = np.maximum(h, 1e-12)
        tn = np.where(on_break, nb, t + h) if any_break else t + h
        h2 = 0.5 * h
        tm = t + h2
        k2, ok = stage(tm, k1 * h2 + y, O, opp)
        k3 = stage(tm, k2 * h2 + y, O, opp, ok if time_only else None)[0]
        # a step ending on a switching time sees the strategy from the left there
        k4, ok = stage(np.where(on_break, nb - 1e-9, tn) if any_break else tn, k3 * h + y,
                       O, opp)  # fmt: skip
        # y + h / 6 (k1 + 2 k2 + 2 k3 + k4), in that order of operations
        yn = np.multiply(k2, 2.0)
        yn += k1
        k3 *= 2.0
        yn += k3
        yn += k4
        yn *= h / 6.0
        yn += y
        reuse = ok if time_only and not any_break else None  # the same time as k4's
        D, r2, r1, delta, gamma, cp, ce, w3 = at_end(tn, yn, O, opp, reuse)
        if observer is not None:
            observer(idx, tn, r1, delta, gamma, cp, ce)
        if any_break:
            # the next step starts from the strategy's right-hand value at a switching time
            tk = np.where(on_break, nb + 1e-9, tn)
            a = agent.command(tk, r1, delta, gamma)
            ok = opp.command(tk, r1, delta, gamma)
            (vpn, wpn), (ven, wen) = (a, ok) if is_pursuit else (ok, a)
            nb = breaks[np.searchsorted(breaks, tn + 1e-12, side="right")]
        else:
            (vpn, wpn), (ven, wen) = cp, ce
        k1n, dV = derivative(yn, D, r2, vpn, wpn, ven, wen)
        P = D * dV
        rd1 = np.add(P[0], P[1]) / r1
        if not fixed:
            lam, jump = stiffness(w3, vpn, ven, r1)
        np.minimum(rmin_run, r1, out=rmin_run)
        np.maximum(rmax_run, r1, out=rmax_run)
        hit = r1 <= rc
        brk = None if is_pursuit else (r1 <= rmin) & ~hit  # no breach in pursuit
        # a non-finite state (an integrator failure: a NaN step gives a NaN state too) ends
        # the episode: diverged, never an index error on a NaN time
        bad = ~(np.isfinite(yn).all(axis=0) & np.isfinite(r1))
        if bad.any():
            hit &= ~bad
            if brk is not None:
                brk &= ~bad
            t_div[idx[bad]] = t[bad]
        event = hit if brk is None else hit | brk
        out = event | bad | (tn >= t_final - 1e-12)
        if out.any():
            j = np.flatnonzero(event)
            if j.size:
                hj = hit[j]
                level = rc if brk is None else np.where(hj, rc, rmin)
                s = _hermite_roots(rho[j], rdot[j], r1[j], rd1[j], h[j], level)
                jc = j[hj]
                t_cap[idx[jc]] = t[jc] + h[jc] * s[hj]
                rmin_run[jc] = rc
                if brk is not None:
                    breached[idx[j[brk[j]]]] = True
            o = np.flatnonzero(out)
            io = idx[o]
            y_end[:, io] = yn[:, o]
            rmin_seen[io] = rmin_run[o]
            rmax_seen[io] = rmax_run[o]
            keep = np.flatnonzero(~out)
            idx = idx[keep]
            y, k1 = yn.take(keep, axis=1), k1n.take(keep, axis=1)  # 2x faster than [:, keep]
            t, rho, rdot, nb = tn[keep], r1[keep], rd1[keep], nb[keep]
            O = O.take(keep, axis=1)
            if not fixed:
                lam, jump = lam[keep], jump[keep]
            rmin_run, rmax_run = rmin_run[keep], rmax_run[keep]
            if opp_all is not None:
                opp = opp_all.take(idx)
        else:
            y, k1, t, rho, rdot = yn, k1n, tn, r1, rd1
    _, _, rho_f, A = errors(y_end, np.stack([OD, OG]))
    final = np.stack([rho_f, A[0], A[1]], axis=1)
    return BatchResult(
        captured=~np.isnan(t_cap),
        capture_time=t_cap,
        breached=breached,
        min_range=rmin_seen,
        max_range=rmax_seen,
        final_errors=final,
        diverged_time=t_div,
    )


#: RK4's step limit h * lambda on a stiff real mode (the stability boundary is 2.785; 2.0
#: keeps a margin and damps that mode by |R(-2)| = 1/3 per step).
_RK4_STABLE = 2.0


def _cos_sin(theta):
    """(cos, sin) of an array of angles (rad) from u = tan(theta / 2): cos = (1 - u^2) /
    (1 + u^2), sin = 2 u / (1 + u^2). Within 2.3e-16 of np.cos, np.sin (a test checks), at
    a third of their cost: numpy's tan is vectorised, its float64 sin and cos are not."""
    u = np.tan(0.5 * theta)
    u2 = u * u
    q = 1.0 / (1.0 + u2)
    return (1.0 - u2) * q, (u + u) * q


def _hermite_roots(r0, d0, r1, d1, h, level):
    """Fractions s in [0, 1] where the cubic Hermite interpolants of rho (values r0, r1 m,
    rates d0, d1 m/s at the ends of steps of h s) cross ``level`` (m, scalar or per step),
    from above (r0 > level >= r1; 0 where r0 <= level already): Newton's method on the
    cubic, kept inside the bracket where the sign changes (a bisection step when Newton
    would leave it), to machine precision. A few episodes end per step: plain floats."""
    lv = np.broadcast_to(level, np.shape(r0))
    rows = zip(*(np.asarray(a, float).tolist() for a in (r0, d0, r1, d1, h, lv)), strict=True)
    return np.array([_hermite_root(*row) for row in rows], dtype=float)


def _hermite_root(r0, d0, r1, d1, h, level):
    a0, a1 = r0 - level, r1 - level
    if not a0 > 0:
        return 0.0
    m0, m1 = h * d0, h * d1
    # p(s) = a0 + m0 s + c2 s^2 + c3 s^3, p(0) = a0 > 0 >= p(1) = a1
    c2 = 3.0 * (a1 - a0) - 2.0 * m0 - m1
    c3 = 2.0 * (a0 - a1) + m0 + m1
    lo, hi = 0.0, 1.0
    s = min(max(a0 / (a0 - a1), 0.0), 1.0)  # the secant's root (a0 - a1 >= a0 > 0)
    for _ in range(100):
        p = ((c3 * s + c2) * s + m0) * s + a0
        if p == 0:
            return s
        if p > 0:
            lo = s
        else:
            hi = s
        dp = (3.0 * c3 * s + 2.0 * c2) * s + m0
        sn = s - p / dp if dp != 0 else math.nan
        if not lo < sn < hi:
            sn = 0.5 * (lo + hi)
        if abs(sn - s) <= 1e-15:
            return sn
        s = sn
    return s


@dataclass
class TeamBatchResult:
    """Per-episode results of :func:`simulate_team_batch` (E episodes, N pursuers)."""

    captured: np.ndarray  # (E,) bool
    capture_time: np.ndarray  # (E,) s, NaN if not captured
    captured_by: np.ndarray  # (E,) int, 0-based; -1 if not captured
    breached: np.ndarray  # (E,) bool, some rho_i <= the breach level (evasion)
    breached_by: np.ndarray  # (E,) int, 0-based; -1 if not breached
    min_range: np.ndarray  # (E, N) m, each pair's
    max_range: np.ndarray  # (E, N) m
    end_time: np.ndarray  # (E,) s


def simulate_team_batch(
    scenario: Scenario,
    pursuer_poses,
    evader_poses,
    *,
    max_dt: float = 0.02,
    rk_limit: float = 0.3,
    min_dt: float = 1e-3,
) -> TeamBatchResult:
    """RK4 of a team's closed loop (N pursuers, one evader; :class:`_TeamLoop`) for E
    starts at once: Monte Carlo over placements (experiments/studies/team_study.py).

    ``pursuer_poses`` (E, N, 3) and ``evader_poses`` (E, 3) in m, m, rad; the scenario's
    laws, strategies, threat rule and limits. Each episode carries its own time and step,
    h = clip(rk_limit / lambda, min_dt, max_dt) with lambda the largest local stiffness of
    the laws (|d omega / d angle| by a finite difference, plus (v_p + v_e)/(rho - r) per
    pair, r = 0 in pursuit and rho_min in evasion), as :func:`simulate_batch` does for one
    pair; steps end on the strategy's switching times. Capture by any pursuer (rho_i <=
    capture_radius) and, in evasion, a breach (rho_i <= :func:`breach_level`) are located by
    cubic Hermite interpolation of that pair's rho. The ``nearest`` rule's target switches at
    step ends (a resolution of one step, <= ``max_dt``), not at located events as in
    :func:`simulate`: capture times agree with it to about 1e-5 relative where
    the evader's command does not depend on its target, and to about 1 % where a switch
    changes what it does (a tanh-los evader; tests/test_team.py); ranges are the extremes
    over step ends (within a few mm of the 0.01 s samples'). This is a second RK4 beside
    :func:`simulate_batch`, which stays tuned for one pair (its row layout and its reuse of
    evaluations do not carry over to N).
    """
    team = scenario.team
    P0 = np.asarray(pursuer_poses, dtype=float)
    E0 = np.asarray(evader_poses, dtype=float)
    if P0.ndim != 3 or P0.shape[2] != 3 or E0.shape != (P0.shape[0], 3):
        raise ValueError("pursuer_poses: (E, N, 3) and evader_poses: (E, 3) (m, m, rad)")
    n_ep, n = P0.shape[0], P0.shape[1]
    if n != scenario.n_pursuers:
        raise ValueError(f"pursuer_poses has {n} pursuers, the scenario {scenario.n_pursuers}")
    if scenario.kinematic.wheel_limit:
        raise UserError(f"{scenario.name}: kinematic.wheel_limit=true: the batched kernels have "
                        "no wheel limit (allowed: false)")  # fmt: skip
    pairs = scenario.pairs()
    pursuit = scenario.role == "pursuit"
    laws = [pr.make_agent() if pursuit else pr.make_opponent() for pr in pairs]
    evader = scenario.make_opponent() if pursuit else scenario.make_agent()
    # one call for the whole team where every pursuer runs the same law
    same = all(repr(laws[0]) == repr(a) for a in laws)
    y0, od, og = _initial_state(P0, np.broadcast_to(E0[:, None, :], P0.shape))  # (E, N, 7)
    # State rows (contiguous per quantity, episodes along axis 1): x_p (N rows), y_p (N),
    # theta_p (N), x_e, y_e, theta_e, lambda (N); offsets (N, E)
    X = np.concatenate([y0[:, :, 0].T, y0[:, :, 1].T, y0[:, :, 2].T, E0.T, y0[:, :, 6].T])
    X = np.ascontiguousarray(X)
    od, og = np.ascontiguousarray(od.T), np.ascontiguousarray(og.T)
    rc = scenario.capture_radius
    level_b = breach_level(scenario)
    r_off = 0.0 if pursuit else scenario.rho_min
    breaks = np.array([*scenario.breakpoints(), scenario.t_final, np.inf])
    fd = 1e-6
    n3 = 3 * n

    def errors(Y, OD, OG):
        """(dx, dy, rho) (N, E) m and (delta, gamma) (N, E) rad."""
        dx, dy = Y[0:n] - Y[n3], Y[n : 2 * n] - Y[n3 + 1]
        rho = np.sqrt(dx * dx + dy * dy)
        lam = Y[n3 + 3 :] + np.pi
        return dx, dy, rho, lam - Y[n3 + 2] + OD, lam - Y[2 * n : n3] + OG

    def pursuer_cmds(t, rho, delta, gamma, bump=0.0):
        """(v, omega) (N, E) of the pursuers; ``bump`` added to the angle their law steers
        on (gamma for a pursuit law; a strategy ignores it)."""
        if same:
            v, w = laws[0].command(t, rho, delta, gamma + bump)
            return np.broadcast_to(v, rho.shape), np.broadcast_to(w, rho.shape)
        v, w = np.empty_like(rho), np.empty_like(rho)
        for i, a in enumerate(laws):
            v[i], w[i] = a.command(t, rho[i], delta[i], gamma[i] + bump)
        return v, w

    def evader_cmd(t, rho, delta, gamma, target, bump=0.0):
        """(v, omega) (E,) of the evader; ``bump`` added to delta (an evasion law's angle)."""
        if team.evader_rule == "weighted":
            v, w = evader.command(t, rho, delta + bump, gamma)
            v, w = np.broadcast_to(v, rho.shape), np.broadcast_to(w, rho.shape)
            return weighted_command(v.T, w.T, rho.T)
        ix = np.arange(rho.shape[1])
        return evader.command(t, rho[target, ix], delta[target, ix] + bump, gamma[target, ix])

    def deriv(t, Y, OD, OG, target, with_lam=False):
        dx, dy, rho, delta, gamma = errors(Y, OD, OG)
        vp, wp = pursuer_cmds(t, rho, delta, gamma)
        ve, we = evader_cmd(t, rho, delta, gamma, target)
        ve, we = np.broadcast_to(ve, t.shape), np.broadcast_to(we, t.shape)
        out = np.empty_like(Y)
        cp, sp = _cos_sin(Y[2 * n : n3])
        ce, se = _cos_sin(Y[n3 + 2])
        dxp, dyp = vp * cp, vp * sp
        dxe, dye = ve * ce, ve * se
        out[0:n], out[n : 2 * n], out[2 * n : n3] = dxp, dyp, wp
        out[n3], out[n3 + 1], out[n3 + 2] = dxe, dye, we
        rvx, rvy = dxp - dxe, dyp - dye
        r2 = rho * rho
        out[n3 + 3 :] = (dx * rvy - dy * rvx) / r2
        if not with_lam:
            return out
        rdot = (dx * rvx + dy * rvy) / rho
        stiff = (np.abs(vp) + np.abs(ve)) / np.maximum(rho - r_off, 1e-12)
        if pursuit:
            lam_law = np.abs(pursuer_cmds(t, rho, delta, gamma, fd)[1] - wp) / fd
            lam_all = np.max(stiff + lam_law, axis=0)
        else:
            lam_e = np.abs(np.broadcast_to(evader_cmd(t, rho, delta, gamma, target, fd)[1],
                                           t.shape) - we) / fd  # fmt: skip
            lam_all = np.maximum(np.max(stiff, axis=0), lam_e)
        return out, rho, rdot, lam_all

    # the running episodes (compacted, along axis 1), their index in the caller's order
    idx = np.arange(n_ep)
    Y, OD, OG = X, od, og
    t = np.zeros(n_ep)
    target = np.argmin(errors(Y, OD, OG)[2], axis=0)
    k1, rho, rdot, lam = deriv(t, Y, OD, OG, target, True)
    res = TeamBatchResult(
        np.zeros(n_ep, bool), np.full(n_ep, np.nan), np.full(n_ep, -1, int),
        np.zeros(n_ep, bool), np.full(n_ep, -1, int), rho.T.copy(), rho.T.copy(),
        np.zeros(n_ep),
    )  # fmt: skip
    rmin_run, rmax_run = rho.copy(), rho.copy()
    nb = breaks[np.searchsorted(breaks, t + 1e-12, side="right")]
    while idx.size:
        h = np.minimum(np.maximum(rk_limit / lam, min_dt), max_dt)
        h = np.minimum(h, _RK4_STABLE / lam)
        on_break = t + h >= nb - 1e-9
        h = np.maximum(np.where(on_break, nb - t, h), 1e-12)
        tn = np.where(on_break, nb, t + h)
        h2 = 0.5 * h
        tm = t + h2
        k2 = deriv(tm, k1 * h2 + Y, OD, OG, target)
        k3 = deriv(tm, k2 * h2 + Y, OD, OG, target)
        k4 = deriv(np.where(on_break, nb - 1e-9, tn), k3 * h + Y, OD, OG, target)
        k2 *= 2.0
        k3 *= 2.0
        Yn = k1 + k2
        Yn += k3
        Yn += k4
        Yn *= h / 6.0
        Yn += Y
        tk = np.where(on_break, nb + 1e-9, tn)
        if team.evader_rule == "nearest":  # the target switches at the step's end
            r_end = errors(Yn, OD, OG)[2]
            best = np.argmin(r_end, axis=0)
            ix = np.arange(r_end.shape[1])
            target = np.where(r_end[best, ix] < (1.0 - team.hysteresis) * r_end[target, ix],
                              best, target)  # fmt: skip
        k1n, r1, rd1, lam = deriv(tk, Yn, OD, OG, target, True)
        nb = np.where(on_break, breaks[np.searchsorted(breaks, tn + 1e-12, side="right")], nb)
        np.minimum(rmin_run, r1, out=rmin_run)
        np.maximum(rmax_run, r1, out=rmax_run)
        hit = r1 <= rc
        brk = (r1 <= level_b) & ~hit if level_b is not None else np.zeros_like(hit)
        ev = (hit | brk).any(axis=0)
        bad = ~np.isfinite(r1).all(axis=0)
        done = ev | bad | (tn >= scenario.t_final - 1e-12)
        if done.any():
            for e in np.flatnonzero(ev & ~bad):
                js = np.flatnonzero(hit[:, e] | brk[:, e])
                lv = np.where(hit[js, e], rc, level_b if level_b is not None else rc)
                s = _hermite_roots(rho[js, e], rdot[js, e], r1[js, e], rd1[js, e],
                                   np.full(js.size, h[e]), lv)  # fmt: skip
                j = int(js[np.argmin(s)])
                te = t[e] + h[e] * float(np.min(s))
                g = idx[e]
                res.end_time[g] = te
                if hit[j, e]:
                    res.captured[g], res.capture_time[g], res.captured_by[g] = True, te, j
                    rmin_run[j, e] = rc
                else:
                    res.breached[g], res.breached_by[g] = True, j
            for e in np.flatnonzero(done & ~ev):
                res.end_time[idx[e]] = t[e] if bad[e] else tn[e]
            o = np.flatnonzero(done)
            res.min_range[idx[o]] = rmin_run[:, o].T
            res.max_range[idx[o]] = rmax_run[:, o].T
            keep = np.flatnonzero(~done)
            idx, Y, k1, t = idx[keep], Yn.take(keep, axis=1), k1n.take(keep, axis=1), tn[keep]
            rho, rdot, lam, nb = r1.take(keep, axis=1), rd1.take(keep, axis=1), lam[keep], nb[keep]
            OD, OG, target = OD.take(keep, axis=1), OG.take(keep, axis=1), target[keep]
            rmin_run, rmax_run = rmin_run.take(keep, axis=1), rmax_run.take(keep, axis=1)
        else:
            Y, k1, t, rho, rdot = Yn, k1n, tn, r1, rd1
    return res
