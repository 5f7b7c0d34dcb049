"""The kinematic batch integrator's shortcuts (pe_mujoco.engines.kinematic.simulate_batch): the
capture-time root finder, the stacked finite-difference call, the commands the observer
sees and the streamed verdicts' compacted state."""

from __future__ import annotations

import numpy as np
import pytest

from pe_mujoco.engines.kinematic import _cos_sin, _hermite_roots, simulate_batch
from pe_mujoco.spec.registry import LAWS
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.theory.guarantees import StreamingVerdicts


def _cubic(r0, d0, r1, d1, h, level, s):
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * r0
        + (s3 - 2 * s2 + s) * h * d0
        + (-2 * s3 + 3 * s2) * r1
        + (s3 - s2) * h * d1
        - level
    )


def _bisect(r0, d0, r1, d1, h, level, n=200):
    lo, hi = np.zeros_like(r0), np.ones_like(r0)
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        pos = _cubic(r0, d0, r1, d1, h, level, mid) > 0
        lo, hi = np.where(pos, mid, lo), np.where(pos, hi, mid)
    return 0.5 * (lo + hi)


def test_hermite_roots_match_bisection_to_machine_precision():
    """Capture inside a step: the root of the Hermite cubic of rho, as 200 halvings find it,
    on crossings with one root in the step (monotone interpolants), steep or grazing; 0
    where the step starts at or below the level."""
    rng = np.random.default_rng(0)
    n = 20000
    level = 0.1
    r0 = level + rng.uniform(1e-9, 0.2, n)
    r1 = level - rng.uniform(0.0, 0.2, n)
    h = rng.uniform(1e-4, 0.02, n)
    slope = (r1 - r0) / h  # rates between 0 and 3x the secant's: monotone cubic
    d0, d1 = slope * rng.uniform(0, 3, n), slope * rng.uniform(0, 3, n)
    s = _hermite_roots(r0, d0, r1, d1, h, level)
    ref = _bisect(r0, d0, r1, d1, h, level)
    assert np.all((s >= 0) & (s <= 1))
    assert np.max(np.abs(s - ref)) < 1e-13
    # a step that starts inside the level is captured at its start
    assert _hermite_roots(np.array([0.05]), np.array([-1.0]), np.array([0.04]),
                          np.array([-1.0]), np.array([0.01]), level)[0] == 0.0  # fmt: skip


def test_hermite_roots_of_non_monotone_cubics_are_roots():
    """Rates of either sign (the range turning inside the step): a root of the cubic,
    inside the step, to rounding."""
    rng = np.random.default_rng(1)
    n = 20000
    level = 0.1
    r0 = level + rng.uniform(1e-6, 0.2, n)
    r1 = level - rng.uniform(0.0, 0.2, n)
    h = rng.uniform(1e-4, 0.02, n)
    d0, d1 = rng.uniform(-50, 50, n), rng.uniform(-50, 50, n)
    s = _hermite_roots(r0, d0, r1, d1, h, level)
    assert np.all((s >= 0) & (s <= 1))
    scale = np.abs(r0) + np.abs(r1) + h * (np.abs(d0) + np.abs(d1))
    assert np.max(np.abs(_cubic(r0, d0, r1, d1, h, level, s)) / scale) < 1e-14


def test_headings_cos_sin_from_the_half_angle_tangent():
    """The headings' cos and sin (from tan(theta / 2)) are within 2.3e-16 of numpy's over
    a million angles up to 1e4 rad, at +-pi and 0 included; non-finite stays non-finite."""
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.uniform(-1e4, 1e4, 500_000), rng.uniform(-4, 4, 500_000),
                        [np.pi, -np.pi, 0.0, np.pi / 2, 2 * np.pi]])  # fmt: skip
    c, s = _cos_sin(x)
    assert np.max(np.abs(c - np.cos(x))) <= 2.3e-16
    assert np.max(np.abs(s - np.sin(x))) <= 2.3e-16
    with np.errstate(invalid="ignore"):  # as np.cos(inf)
        assert not np.isfinite(_cos_sin(np.array([np.nan, np.inf]))).any()


@pytest.mark.parametrize(
    "base, kind",
    [("pursuit-case2", k) for k in LAWS if "pursuit" in LAWS[k].roles]
    + [("evasion-case1", k) for k in LAWS if "evasion" in LAWS[k].roles],
)
def test_every_law_broadcasts_a_stacked_angle(base, kind):
    """The stiffness' finite differences ride on one call with the angle stacked (3, n)
    against (n,) range and other angle: every registered law gives row by row what three
    separate calls give, bit for bit."""
    law = get_scenario(base, {"law.kind": kind}).make_agent()
    rng = np.random.default_rng(2)
    n = 64
    rho = rng.uniform(0.6, 8.0, n)
    delta, gamma = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    t = rng.uniform(0, 10, n)
    fd = np.array([0.0, 1e-6, 2e-6])[:, None]
    for stack_gamma in (True, False):
        S = (gamma if stack_gamma else delta) + fd
        args = (rho, delta, S) if stack_gamma else (rho, S, gamma)
        v3, w3 = law.command(t, *args)
        v3, w3 = np.asarray(v3), np.broadcast_to(w3, (3, n))  # as simulate_batch reads it
        for i in range(3):
            one = (rho, delta, S[i]) if stack_gamma else (rho, S[i], gamma)
            v, w = law.command(t, *one)
            assert np.array_equal(w3[i], w)
            assert np.array_equal(v3[i] if v3.ndim == 2 else v3, v)


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("pursuit-case1", {"opponent.kind": "bang-bang", "t_final": 12.0}),
        ("evasion-case2", {"t_final": 42.0}),  # the pursuer stops turning at t = 40 s
        ("pursuit-case2", {"law.kind": "half-global", "t_final": 1.0}),
    ],
)
def test_observer_sees_the_commands_at_the_observed_state(name, overrides):
    """The observer's commands come from the step-end evaluation that the next step reuses;
    they are what the agent's law and the opponent's strategy give at the observed time
    and errors, also on steps that end on a switching time (the next step starts from the
    strategy's right-hand value there)."""
    sc = get_scenario(name, overrides)
    assert sc.breakpoints() or overrides.get("law.kind")
    rng = np.random.default_rng(3)
    n = 12
    P = np.stack([rng.uniform(-6, 6, n), rng.uniform(-6, 6, n), rng.uniform(-3, 3, n)], 1)
    E = np.stack([np.zeros(n), np.zeros(n), rng.uniform(-3, 3, n)], 1)
    agent, opp = sc.make_agent(), sc.make_opponent()
    seen = []

    def observer(idx, t, rho, delta, gamma, cp, ce):
        a, o = (cp, ce) if sc.role == "pursuit" else (ce, cp)
        fa, fo = agent.command(t, rho, delta, gamma), opp.command(t, rho, delta, gamma)
        for got, want in ((a, fa), (o, fo)):
            for g, w in zip(got, want, strict=True):
                assert np.array_equal(np.broadcast_to(g, idx.shape), np.broadcast_to(w, idx.shape))
        seen.append(np.asarray(t, float).copy())

    with np.errstate(all="ignore"):
        simulate_batch(sc, P, E, observer=observer)
    times = np.concatenate(seen)
    for b in sc.breakpoints():
        if b < sc.t_final:
            assert np.any(times == b)  # steps end exactly on every switching time


def test_streaming_verdicts_compaction_is_transparent():
    """StreamingVerdicts keeps its running state compacted while simulate_batch passes the
    same ``idx``: the verdicts equal those of an observer handed a fresh copy of ``idx``
    every step (the state written back and gathered again each time), read mid-run too."""
    sc = get_scenario("pursuit-case1", {"capture_radius": 0.1, "t_final": 30.0})
    rng = np.random.default_rng(4)
    n = 40
    P = np.stack([rng.uniform(-8, 8, n), rng.uniform(-8, 8, n), rng.uniform(-3, 3, n)], 1)
    E = np.stack([np.zeros(n), np.zeros(n), rng.uniform(-3, 3, n)], 1)
    a = StreamingVerdicts([sc] * n)
    b = StreamingVerdicts([sc] * n)
    calls = []

    def fresh_idx(idx, *rest):
        b(idx.copy(), *rest)
        calls.append(1)
        if len(calls) % 50 == 0:
            b.results(0)  # read mid-run: written back, then observed further

    simulate_batch(sc, P, E, observer=a)
    simulate_batch(sc, P, E, observer=fresh_idx)
    got = [a.results(i) for i in range(n)]
    assert got == [b.results(i) for i in range(n)]
    assert all(len(r) == 4 for r in got)  # speed, range majorant, max range, gamma_tilde bound
