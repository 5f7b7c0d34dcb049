"""Math tier: the laws against the paper's closed forms, identities and lemmas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import angles
from controllers.bounds import evasion_bounds, pursuit_bounds
from controllers.conditions import (
    TheoremConditionWarning,
    c0_star,
    check_evasion,
    check_pursuit,
    conservative_evasion_gains,
    conservative_pursuit_gains,
    eta_condition_holds,
    eta_conservative,
    eta_max,
)
from controllers.evasion import Delta_rho, EvasionGains, Psi_rho, delta_tilde, evasion_law
from controllers.pursuit import (
    K1,
    K2,
    PursuitGains,
    a_gain,
    f_delta,
    f_rho,
    gamma_star,
    gamma_tilde,
    lemma1_g,
    pursuit_law,
)
from controllers.strategies import RandomSmooth, Sinusoids
from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.spec.scenarios import get_scenario


# --- angles ------------------------------------------------------------------------------
def test_wrap_to_pi_range_and_snap():
    x = np.linspace(-20, 20, 2001)
    w = angles.wrap_to_pi(x)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    assert np.allclose(np.mod(w - x, 2 * np.pi) * np.mod(x - w, 2 * np.pi), 0, atol=1e-9)
    # -pi and values a rounding error away from it map to +pi (paper's gamma0 = pi).
    for v in (-np.pi, -np.pi + 1e-15, -np.pi - 1e-15, 3 * np.pi):
        assert angles.wrap_to_pi(v) == pytest.approx(np.pi, abs=1e-12)


@pytest.mark.parametrize(
    "name, delta0, gamma0",
    [
        ("pursuit-case1", 0.0, -np.pi / 2),
        ("pursuit-case2", 0.0, np.pi),
        ("evasion-case1", np.pi, 0.0),
        ("evasion-case2", 0.0, 0.0),
    ],
)
def test_paper_initial_errors(name, delta0, gamma0):
    s = get_scenario(name)
    rho0, d0, g0 = s.initial_errors
    assert d0 == pytest.approx(delta0, abs=1e-12)
    assert g0 == pytest.approx(gamma0, abs=1e-12)


def test_tracker_unwraps_a_circling_pursuer():
    """A pursuer circling a fixed evader three times: delta winds by 6 pi, continuously."""
    tracker = angles.PolarTracker()
    psi = np.linspace(0, 6 * np.pi, 3001)
    deltas, gammas = [], []
    for p in psi:
        out = tracker((5 * np.cos(p), 5 * np.sin(p), p + np.pi / 2), (0.0, 0.0, 0.0))
        deltas.append(out.delta)
        gammas.append(out.gamma)
    deltas, gammas = np.array(deltas), np.array(gammas)
    assert np.max(np.abs(np.diff(deltas))) < 0.01
    assert deltas[-1] - deltas[0] == pytest.approx(6 * np.pi, abs=1e-9)
    assert np.allclose(gammas, np.pi / 2, atol=1e-9)


def test_kinematic_errors_continuous_when_opponent_circles():
    """The evader circles a slow pursuer for 30 s: delta winds by more than two turns, gamma by
    more than one, continuously, and both equal the tracker's unwrapping of the poses."""
    s = get_scenario(
        "pursuit-case1",
        {
            "law.kind": "pure-pursuit", "law.speed": 0.1, "law.gain": 0.01,
            "opponent.kind": "constant", "opponent.omega0": 1.0,
            "pursuer.x": 0.0, "pursuer.y": 1.0, "evader.x": 0.0, "evader.y": 0.0,
            "t_final": 30.0,
        },
    )  # fmt: skip
    tr = simulate(s)
    assert abs(tr.delta[-1] - tr.delta[0]) > 4 * np.pi
    assert abs(tr.gamma[-1] - tr.gamma[0]) > 2 * np.pi
    assert np.max(np.abs(np.diff(tr.gamma))) < 0.3
    assert np.max(np.abs(np.diff(tr.delta))) < 0.3
    tracker = angles.PolarTracker()
    errs = [tracker(p, e) for p, e in zip(tr.pursuer_pose, tr.evader_pose, strict=True)]
    out = np.array([[e.rho, e.delta, e.gamma] for e in errs])
    assert np.allclose(out[:, 1], tr.delta, atol=1e-7)
    assert np.allclose(out[:, 2], tr.gamma, atol=1e-7)


# --- pursuit law -----------------------------------------------------------------------
def test_gamma_star_derivative_is_minus_a():
    g = PursuitGains(c0=1.7)
    d = np.linspace(-4, 4, 81)
    h = 1e-6
    fd = (gamma_star(d + h, g.c0) - gamma_star(d - h, g.c0)) / (2 * h)
    assert np.allclose(fd, -a_gain(d, g.c0), atol=1e-8)
    assert np.all(a_gain(d, g.c0) > 0) and np.all(a_gain(d, g.c0) <= g.c0 + 1e-15)


def test_projection_identity():
    """v_p cos gamma* = (1+eps) v_e and v_p sin gamma* = -(1+eps) v_e tanh(c0 delta)."""
    g = PursuitGains(epsilon=0.3, c0=2.0)
    d = np.linspace(-3, 3, 61)
    vp, _ = pursuit_law(np.ones_like(d), d, gamma_star(d, g.c0), 1.5, g)
    gs = gamma_star(d, g.c0)
    assert np.allclose(vp * np.cos(gs), 1.3 * 1.5)
    assert np.allclose(vp * np.sin(gs), -1.3 * 1.5 * np.tanh(2.0 * d))


def _fd(t, y):
    """Central differences of a sampled series, on the interior samples."""
    return (y[2:] - y[:-2]) / (t[2:] - t[:-2])


@pytest.mark.parametrize("name", ["pursuit-case1", "pursuit-case2"])
def test_closed_loop_identities_pursuit(name):
    """(26a)-(26c) along a simulated trajectory, by finite differences (rho > 0.5 m)."""
    s = get_scenario(name, {"sample_dt": 0.001})
    tr = simulate(s)
    g, ve = s.pursuit_gains(), s.opponent.speed
    t, rho, d, gam = tr.t, tr.rho, tr.delta, tr.gamma
    we = tr.cmd_evader[:, 1]
    gt = gamma_tilde(d, gam, g.c0)
    m = (rho[1:-1] > 0.5) & (np.diff(t)[1:] > 0.5e-3)
    rhs_gt = -(g.k + g.c / rho) * gt - a_gain(d, g.c0) * we
    rhs_rho = f_rho(d, ve, g) + K1(d, gt, ve, g)
    rhs_d = (f_delta(d, ve, g) + K2(d, gt, ve, g)) / rho - we
    for series, rhs in ((gt, rhs_gt), (rho, rhs_rho), (d, rhs_d)):
        err = np.abs(_fd(t, series) - rhs[1:-1])[m]
        assert err.max() < 2e-3 * (1 + np.abs(rhs[1:-1][m]).max())


@pytest.mark.parametrize("name", ["evasion-case1", "evasion-case2"])
def test_closed_loop_identities_evasion(name):
    """delta_tilde_dot = -(k + c/(rho - rho_min)) delta_tilde + a(phi) omega_p and
    rho_dot = Psi_rho + Delta_rho, by finite differences."""
    s = get_scenario(name, {"sample_dt": 0.001, "t_final": 60.0})
    tr = simulate(s)
    g, vp = s.evasion_gains(), s.opponent.speed
    t, rho, d, phi = tr.t, tr.rho, tr.delta, tr.gamma - np.pi
    wp = tr.cmd_pursuer[:, 1]
    dt_ = delta_tilde(d, phi, g.c0)
    rhs = -(g.k + g.c / (rho - g.rho_min)) * dt_ + a_gain(phi, g.c0) * wp
    # omega_p switches at 40 s in case 2: skip the samples next to it.
    m = np.abs(t[1:-1] - 40.0) > 0.01
    assert np.abs(_fd(t, dt_) - rhs[1:-1])[m].max() < 2e-3
    rhs_rho = Psi_rho(phi, vp, g) + Delta_rho(phi, dt_, vp, g)
    assert np.abs(_fd(t, rho) - rhs_rho[1:-1])[m].max() < 2e-3


@pytest.mark.parametrize(
    "name", ["pursuit-case1", "pursuit-case2", "evasion-case1", "evasion-case2"]
)
def test_speed_bounds(name):
    """(1+eps) v_opp <= v < sqrt(2)(1+eps) v_opp, eqs. (bound_vp), (bound_ve)."""
    s = get_scenario(name)
    tr = simulate(s)
    v = (tr.cmd_pursuer if s.role == "pursuit" else tr.cmd_evader)[:, 0]
    lo = (1 + s.law.epsilon) * s.opponent.speed
    assert np.all(v >= lo - 1e-12)
    assert np.all(v < math.sqrt(2) * lo)


@pytest.mark.parametrize("eps", [0.01, 0.05, 0.2, 1.0, 3.0])
def test_lemma1_no_zero_but_origin(eps):
    c0 = c0_star(eps)
    x = np.linspace(-60, 60, 240001)
    g = lemma1_g(x, eps, c0)
    nz = np.abs(x) > 1e-9
    assert np.all(np.sign(g[nz]) == np.sign(x[nz]))
    # liminf |g| = eps at infinity
    big = np.abs(x) > 40
    assert np.min(np.abs(g[big])) == pytest.approx(eps, rel=0.05)


def test_lemma1_fails_below_threshold():
    """Below c0* g has spurious zeros: the lemma's condition is not vacuous."""
    eps = 0.2
    x = np.linspace(0.01, 30, 30000)
    g = lemma1_g(x, eps, 0.1 * c0_star(eps))
    assert np.any(g < 0)


# --- conditions and bounds -------------------------------------------------------------
def test_eta_max_is_the_boundary_of_eq_eta():
    for eps in (0.05, 0.2, 2.0):
        e = eta_max(eps)
        assert eta_condition_holds(e, eps)
        assert not eta_condition_holds(e * 1.001, eps)
        assert eta_condition_holds(eta_conservative(eps), eps)


def test_paper_gains_violate_k_condition_but_run():
    s = get_scenario("pursuit-case1")
    rep = s.conditions()
    assert rep.as_dict() == {
        "c0 >= max(1, c0*)": True,
        "c > eps*v_e": True,
        "eta": True,
        "k > c0*omega_M/eta": False,
    }
    with pytest.warns(TheoremConditionWarning, match="k > c0"):
        rep.warn()
    rep3 = get_scenario("evasion-case1").conditions()
    assert rep3.as_dict()["c > (3+2eps)*v_p"] is False


def test_conservative_gains_satisfy_theorems():
    g = conservative_pursuit_gains(0.2, 1.0, 2.0)
    assert check_pursuit(g, 1.0, 2.0).all_hold
    # The remark's k = 4 c0 (1+eps) omega_M/eps, times the margin.
    assert g.k == pytest.approx(1.5 * 4 * 1.2 * 2.0 / 0.2)
    ge = conservative_evasion_gains(0.2, 1.0, 1.0, rho_min=5.0)
    assert check_evasion(ge, 1.0, 1.0, rho0=6.0).all_hold


def test_T2_closed_form():
    g = PursuitGains(epsilon=0.5, c0=1.0, c=1.0, k=20.0)
    b = pursuit_bounds(10.0, 0.3, 2.0, g, 1.0, 1.0)
    eta = eta_max(0.5)
    gt0 = abs(2.0 + math.atan(math.tanh(0.3)))
    T1 = math.log(gt0 / (eta - 1.0 / 20.0)) / 20.0
    assert b.T1 == pytest.approx(T1)
    assert b.T2 == pytest.approx(2 * 10.0 / 0.5 + (6 + 2.5) / 0.5 * T1)
    assert b.rho_bar(np.array([b.T2]))[0] == pytest.approx(0.0, abs=1e-9)
    # Not available when eta <= c0 omega_M / k.
    assert pursuit_bounds(10.0, 0.3, 2.0, PursuitGains(k=0.1), 1.0, 2.0).T2 is None


def test_safety_bound_closed_form():
    g = EvasionGains(epsilon=0.2, c0=1.0, c=6.0, k=30.0, rho_min=5.0)
    b = evasion_bounds(8.0, 1.0, 0.5, g, 1.0, 1.0)
    dt0 = abs(1.0 - math.atan(math.tanh(0.5 - math.pi)))
    zeta = max(dt0 / 3.0, 1.0 / (6.0 - 3.4))
    rstar = (math.sqrt(1 + 0.2 / 1.2) - 1) / zeta
    assert b.zeta_M == pytest.approx(zeta)
    assert b.safety_floor == pytest.approx(5.0 + min(3.0, rstar))


# --- bad input -------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: PursuitGains(epsilon=0.0), "epsilon"),
        (lambda: EvasionGains(epsilon=-1.0), "epsilon"),
        (lambda: EvasionGains(rho_min=0.0), "rho_min"),
        (lambda: check_pursuit(PursuitGains(), 0.0, 2.0), "evader_speed"),
        (lambda: check_pursuit(PursuitGains(), 1.0, 0.0), "omega_max"),
        (lambda: check_evasion(EvasionGains(), -1.0, 1.0, 6.0), "pursuer_speed"),
        (lambda: check_evasion(EvasionGains(rho_min=5.0), 1.0, 1.0, 4.0), "rho0"),
        (lambda: check_evasion(EvasionGains(rho_min=5.0), 1.0, 1.0, 0.0), "rho0"),
        (lambda: Sinusoids(speed=0.0), "speed"),
        (lambda: RandomSmooth(speed=1.0, omega_max=-1.0), "omega_max"),
        (lambda: check_pursuit(PursuitGains(), 1.0, 2.0, eta=1.0), "eta"),
    ],
)
def test_impossible_values_raise(call, field):
    with pytest.raises(ValueError, match=field):
        call()


def test_evasion_law_matches_equations_at_a_point():
    g = EvasionGains()
    rho, d, phi, vp = 7.0, 0.4, -1.1, 1.0
    ve, we = evasion_law(rho, d, phi, vp, g)
    th = math.tanh(phi)
    a = (1 - th**2) / (1 + th**2)
    assert ve == pytest.approx(1.2 * math.sqrt(1 + th**2))
    dstar = math.atan(th)
    expect = (a - 1) * (vp * math.sin(phi) + ve * math.sin(d)) / rho + (0.1 + 1.0 / 2.0) * (
        d - dstar
    )
    assert we == pytest.approx(expect)


def test_random_strategy_is_seeded_and_bounded():
    a, b = RandomSmooth(1.0, 2.0, seed=3), RandomSmooth(1.0, 2.0, seed=3)
    t = np.linspace(0, 100, 1001)
    assert np.array_equal(a.omega(t), b.omega(t))
    assert not np.array_equal(a.omega(t), RandomSmooth(1.0, 2.0, seed=4).omega(t))
    assert np.max(np.abs(a.omega(t))) <= 2.0 + 1e-12


def test_scalar_fast_paths_equal_array_laws():
    """The plain-float versions used in the MuJoCo loop equal the numpy laws."""
    from controllers.evasion import EvasionLaw
    from controllers.pursuit import PursuitLaw
    from controllers.strategies import TanhLOS

    rng = np.random.default_rng(0)
    pl = PursuitLaw(PursuitGains(epsilon=0.3, c0=1.5, c=4.0, k=2.0), 1.1)
    el = EvasionLaw(EvasionGains(c=4.0, k=2.0, rho_min=1.0), 0.9)
    tl = TanhLOS(1.0, 0.8, switch_off_time=5.0)
    for _ in range(200):
        t = float(rng.uniform(0, 10))
        rho, d, g = float(rng.uniform(1.5, 20)), *rng.uniform(-12, 12, 2).tolist()
        for law in (pl, el, tl):
            assert law.command_scalar(t, rho, d, g) == pytest.approx(
                tuple(float(x) for x in law.command(t, rho, d, g)), rel=1e-12, abs=1e-12
            )


def test_half_global_scalar_path_is_libm_and_its_command_to_an_ulp():
    """HalfGlobalPursuit.command_scalar (the MuJoCo loops' form, compiled by their control
    step) is half_global_scalar_core on the math module's cos and tan: bit for bit the
    formula on libm's functions, and numpy's ``command`` to an ulp (numpy's tan is SVML's
    where the CPU has AVX-512), inside and outside the domain, at its edge cos(gamma) = 0,
    with a measured opponent speed and at rho = 0 (numpy's inf, clipped to omega_cap)."""
    from controllers.baselines import HalfGlobalPursuit

    rng = np.random.default_rng(5)
    for law in (HalfGlobalPursuit(), HalfGlobalPursuit(1.3, 0.4, 0.7, 2.0, 4.0, 3.0)):
        g = rng.uniform(-9.0, 9.0, 3000)
        g[:500] = np.pi / 2 + rng.normal(0.0, 1e-9, 500) * rng.integers(-3, 4, 500)
        for rho, d, gi, sp in zip(rng.uniform(1e-3, 30, 3000), rng.uniform(-9, 9, 3000), g,
                                  rng.uniform(0.5, 2.0, 3000), strict=True):  # fmt: skip
            rho, d, gi, sp = float(rho), float(d), float(gi), float(sp)
            for v_e, speed in ((law.evader_speed, None), (sp, sp)):
                got = law.command_scalar(0.0, rho, d, gi, speed)
                cg, gt = math.cos(gi), math.tan(gi) + law.c0 * d
                if cg > 0.0:
                    v, w = min((1 + law.epsilon) * v_e / cg, law.v_max), law.c * gt / (cg * cg)
                else:
                    v, w = law.v_max, law.c * gt / (cg * cg + 1e-12)
                assert got == (v, max(-law.omega_cap, min(law.omega_cap, w / rho)))
                want = law.command(0.0, rho, d, gi, speed)
                assert got == pytest.approx(want, rel=4e-15, abs=1e-300)
    for args in ((0.0, 0.0, 0.1, 0.2), (0.0, 0.0, 0.1, -2.0), (0.0, 0.0, 0.0, 0.0)):
        with np.errstate(divide="ignore", invalid="ignore"):
            want = HalfGlobalPursuit().command(*args)
        got = HalfGlobalPursuit().command_scalar(*args)
        assert got[0] == want[0]
        assert got[1] == want[1] or (math.isnan(got[1]) and math.isnan(want[1]))
