"""Simulation tier (ideal): the paper's claims on its four cases and the theorems' guarantees."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.bounds import evasion_bounds, pursuit_bounds
from controllers.conditions import conservative_evasion_gains, conservative_pursuit_gains
from pe_mujoco.engines.kinematic import simulate, simulate_batch
from pe_mujoco.spec.scenarios import get_scenario


@pytest.mark.parametrize("name", ["pursuit-case1", "pursuit-case2"])
def test_paper_pursuit_cases(name):
    """Nonmonotone range, capture, and delta, gamma near 0 at capture (Fig. 2)."""
    tr = simulate(get_scenario(name))
    assert tr.captured and tr.status == "captured"
    assert tr.rho[-1] == pytest.approx(0.01, abs=1e-9)
    drho = np.diff(tr.rho)
    assert np.any(drho > 0) and np.any(drho < 0)  # nonmonotone
    assert tr.rho.max() > tr.rho[0]  # range overshoot during reorientation
    assert abs(tr.delta[-1]) < 0.02 and abs(tr.gamma[-1]) < 0.02


@pytest.mark.parametrize("name", ["evasion-case1", "evasion-case2"])
def test_paper_evasion_cases_keep_margin(name):
    s = get_scenario(name)
    tr = simulate(s)
    assert tr.status == "time_limit" and not tr.safety_violated
    assert np.all(tr.rho > s.rho_min)
    assert tr.t[-1] == pytest.approx(s.t_final)


def test_evasion_case2_spinaway():
    """After the pursuer stops turning (t > 40 s), delta -> 0 and gamma -> pi."""
    s = get_scenario("evasion-case2")
    tr = simulate(s)
    late = tr.t > 60
    err = np.hypot(tr.delta, tr.gamma - np.pi)[late]
    assert np.all(np.diff(err) < 1e-9)  # monotone decay
    assert err[-1] < 0.25 and err[-1] < 0.3 * err[0]
    # Case 1 keeps turning: no such convergence is claimed; the range grows.
    tr1 = simulate(get_scenario("evasion-case1"))
    assert tr1.rho[-1] > 3 * tr1.rho[0]


def test_capture_radius_override_changes_capture():
    a = simulate(get_scenario("pursuit-case1"))
    b = simulate(get_scenario("pursuit-case1", {"capture_radius": 0.05}))
    assert b.rho[-1] == pytest.approx(0.05, abs=1e-9)
    assert b.capture_time < a.capture_time


def test_event_location_accuracy():
    """The adaptive capture time agrees with fine-step RK4 to 1e-6 relative."""
    s = get_scenario("pursuit-case1")
    tr = simulate(s)
    b = simulate_batch(s, [s.pursuer.as_tuple()], [s.evader.as_tuple()], dt=5e-4)
    assert b.capture_time[0] == pytest.approx(tr.capture_time, rel=1e-6)


def _random_poses(rng, n, rho_range):
    rho0 = rng.uniform(*rho_range, n)
    lam = rng.uniform(-np.pi, np.pi, n)
    evader = np.stack([np.zeros(n), np.zeros(n), rng.uniform(-np.pi, np.pi, n)], axis=1)
    pursuer = np.stack(
        [rho0 * np.cos(lam), rho0 * np.sin(lam), rng.uniform(-np.pi, np.pi, n)], axis=1
    )
    return pursuer, evader


def test_batch_agrees_with_adaptive():
    s = get_scenario("pursuit-case2")
    rng = np.random.default_rng(1)
    P, E = _random_poses(rng, 6, (5, 15))
    b = simulate_batch(s, P, E, dt=1e-3)
    for i in range(6):
        ov = {"pursuer.x": P[i, 0], "pursuer.y": P[i, 1], "pursuer.theta": P[i, 2],
              "evader.x": E[i, 0], "evader.y": E[i, 1], "evader.theta": E[i, 2]}  # fmt: skip
        tr = simulate(get_scenario("pursuit-case2", ov))
        assert b.captured[i] and tr.captured
        assert b.capture_time[i] == pytest.approx(tr.capture_time, rel=1e-3)
        assert b.max_range[i] == pytest.approx(tr.rho.max(), rel=1e-3)


def test_theorem2_guarantees_over_the_whole_circle():
    """Gains satisfying Theorem 2: capture, T <= T2 and max rho <= bound, from 40 seeded
    initial conditions with delta0, gamma0 anywhere on the circle."""
    g = conservative_pursuit_gains(epsilon=0.5, evader_speed=1.0, omega_max=1.0)
    base = {"law.epsilon": g.epsilon, "law.c0": g.c0, "law.c": g.c, "law.k": g.k,
            "omega_max": 1.0, "opponent.kind": "random", "opponent.max_frequency": 1.0,
            "t_final": 80.0}  # fmt: skip
    s = get_scenario("pursuit-case1", base)
    rng = np.random.default_rng(2026)
    P, E = _random_poses(rng, 40, (1.0, 10.0))
    b = simulate_batch(s, P, E, dt=1e-3)
    assert b.captured.all()
    for i in range(40):
        ov = dict(base, **{"pursuer.x": P[i, 0], "pursuer.y": P[i, 1], "pursuer.theta": P[i, 2],
                          "evader.x": 0.0, "evader.y": 0.0, "evader.theta": E[i, 2]})  # fmt: skip
        si = get_scenario("pursuit-case1", ov)
        assert si.conditions().all_hold
        rho0, d0, g0 = si.initial_errors
        bd = pursuit_bounds(rho0, d0, g0, si.pursuit_gains(), 1.0, 1.0)
        assert b.capture_time[i] <= bd.T2
        assert b.max_range[i] <= bd.max_range + 1e-9


def test_theorem3_safety_bound_over_the_whole_circle():
    """Gains satisfying Theorem 3: rho(t) >= rho_lower(t) from 12 seeded starts, against a
    random pursuer and a tanh(gamma) pursuer."""
    ge = conservative_evasion_gains(0.2, 1.0, 1.0, rho_min=2.0)
    rng = np.random.default_rng(7)
    P, E = _random_poses(rng, 12, (2.5, 6.0))
    for i in range(12):
        for opp in ({"opponent.kind": "random"}, {"opponent.kind": "tanh-los"}):
            ov = {"law.c0": ge.c0, "law.c": ge.c, "law.k": ge.k, "rho_min": 2.0,
                  "t_final": 20.0, "seed": i, "pursuer.x": P[i, 0], "pursuer.y": P[i, 1],
                  "pursuer.theta": P[i, 2], "evader.x": 0.0, "evader.y": 0.0,
                  "evader.theta": E[i, 2], **opp}  # fmt: skip
            s = get_scenario("evasion-case1", ov)
            assert s.conditions().all_hold
            tr = simulate(s)
            rho0, d0, g0 = s.initial_errors
            lo = evasion_bounds(rho0, d0, g0, s.evasion_gains(), 1.0, 1.0).rho_lower(tr.t)
            assert np.all(tr.rho >= lo - 1e-6)
            assert not tr.safety_violated


@pytest.mark.parametrize("name", ["pursuit-case1", "pursuit-case2"])
def test_half_global_baseline_fails_or_leaves_domain(name):
    """From the paper's unfavourable starts the half-global law is outside (or on the edge of)
    its domain cos(gamma) > 0, and in case 2 it does not capture, while the global law does."""
    glob = simulate(get_scenario(name))
    half = simulate(get_scenario(name, {"law.kind": "half-global"}))
    assert glob.captured
    assert np.cos(half.gamma[0]) < 1e-9  # starts outside or on the boundary
    if name == "pursuit-case2":
        assert not half.captured
        assert np.mean(np.cos(half.gamma) <= 0) > 0.5


def test_pure_pursuit_baseline_runs():
    tr = simulate(get_scenario("pursuit-case1", {"law.kind": "pure-pursuit", "law.gain": 2.0}))
    assert np.allclose(tr.cmd_pursuer[:, 0], 1.2)


def test_same_seed_same_numbers():
    ov = {"opponent.kind": "random", "seed": 5}
    a = simulate(get_scenario("pursuit-case1", ov))
    b = simulate(get_scenario("pursuit-case1", ov))
    c = simulate(get_scenario("pursuit-case1", dict(ov, seed=6)))
    assert np.array_equal(a.rho, b.rho) and a.capture_time == b.capture_time
    assert a.capture_time != c.capture_time


@pytest.mark.parametrize(
    "name", ["pursuit-case1", "pursuit-case2", "evasion-case1", "evasion-case2"]
)
def test_pose_integration_matches_polar_error_dynamics(name):
    """Independent check: integrating the error dynamics eq. (3) in (rho, delta, gamma)
    directly gives the same run as the two-unicycle pose integration."""
    from scipy.integrate import solve_ivp

    s = get_scenario(name)
    tr = simulate(s)
    agent, opp = s.make_agent(), s.make_opponent()

    def rhs(t, x):
        rho, d, g = x
        a, o = agent.command(t, rho, d, g), opp.command(t, rho, d, g)
        (vp, wp), (ve, we) = (a, o) if s.role == "pursuit" else (o, a)
        common = (vp * np.sin(g) - ve * np.sin(d)) / rho
        return [ve * np.cos(d) - vp * np.cos(g), common - we, common - wp]

    def cap(t, x):
        return x[0] - s.capture_radius

    cap.terminal, cap.direction = True, -1
    edges = [0.0, *s.breakpoints(), s.t_final]
    x, sols = list(s.initial_errors), []
    for t0, t1 in zip(edges[:-1], edges[1:], strict=True):
        sol = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=1e-10, atol=1e-10,
                        events=cap, dense_output=True)  # fmt: skip
        sols.append(sol)
        x = sol.y[:, -1]
        if sol.status == 1:
            break
    if s.role == "pursuit":
        assert sol.status == 1
        assert sol.t[-1] == pytest.approx(tr.capture_time, rel=1e-7)
    else:
        for sol in sols:
            m = (tr.t >= sol.t[0]) & (tr.t <= sol.t[-1])
            ref = sol.sol(tr.t[m])
            assert ref[0] == pytest.approx(tr.rho[m], rel=1e-6)
            assert ref[1] == pytest.approx(tr.delta[m], abs=1e-6)
            assert ref[2] == pytest.approx(tr.gamma[m], abs=1e-6)


def test_gamma_tilde_stays_under_its_majorant():
    """Theorem 2's Step-1 majorant e^{-kt}|gt0| + c0 omega_M/k (1 - e^{-kt}) bounds |gamma_tilde|
    (eq. tilde_gamma_bound) along a run with gains satisfying the theorem."""
    g = conservative_pursuit_gains(epsilon=0.5, evader_speed=1.0, omega_max=1.0)
    s = get_scenario("pursuit-case2", {"law.epsilon": g.epsilon, "law.c0": g.c0, "law.c": g.c,
                                       "law.k": g.k, "omega_max": 1.0})  # fmt: skip
    tr = simulate(s)
    rho0, d0, g0 = s.initial_errors
    b = pursuit_bounds(rho0, d0, g0, s.pursuit_gains(), 1.0, 1.0)
    assert np.all(np.abs(tr.reorientation_error) <= b.gamma_tilde_majorant(tr.t) + 1e-9)
    assert np.max(np.abs(tr.reorientation_error)) <= b.max_gamma_tilde + 1e-9
