"""The registries' contract (controllers.policy): every registered law and strategy is
hashable, vectorised (array in = scalars in, elementwise), within its bounds, and a
time-only strategy ignores the errors."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.policy import Law, Strategy
from pe_mujoco.spec.registry import LAWS, OPPONENTS
from pe_mujoco.spec.scenarios import LAW_KINDS, OPPONENT_KINDS, get_scenario

RNG = np.random.default_rng(0)
T = RNG.uniform(0.0, 10.0, 40)
RHO = RNG.uniform(0.05, 30.0, 40)
DELTA = RNG.uniform(-7.0, 7.0, 40)  # continuous representatives: beyond (-pi, pi]
GAMMA = RNG.uniform(-7.0, 7.0, 40)


def _law_cases():
    for kind, entry in LAWS.items():
        for role in entry.roles:
            yield role, kind


def _check_vectorised(obj, t):
    """command on arrays equals command on each scalar (and command_scalar, if any)."""
    va, wa = obj.command(t, RHO, DELTA, GAMMA)
    va, wa = np.broadcast_to(va, RHO.shape), np.broadcast_to(wa, RHO.shape)
    scalar = getattr(obj, "command_scalar", obj.command)
    for i in range(RHO.size):
        ti = float(t[i]) if np.ndim(t) else t
        vs, ws = obj.command(ti, float(RHO[i]), float(DELTA[i]), float(GAMMA[i]))
        assert isinstance(float(vs), float) and np.ndim(vs) == 0 and np.ndim(ws) == 0
        assert (vs, ws) == pytest.approx((va[i], wa[i]), abs=1e-12)
        v2, w2 = scalar(ti, float(RHO[i]), float(DELTA[i]), float(GAMMA[i]))
        assert (v2, w2) == pytest.approx((vs, ws), abs=1e-12)
    return va, wa


def test_kinds_come_from_the_registries():
    assert OPPONENT_KINDS == tuple(OPPONENTS)
    assert all(isinstance(e.example, dict) for e in OPPONENTS.values())
    assert {k for ks in LAW_KINDS.values() for k in ks} == set(LAWS)


@pytest.mark.parametrize(("role", "kind"), list(_law_cases()))
def test_every_law_meets_the_contract(role, kind):
    name = "pursuit-case1" if role == "pursuit" else "evasion-case1"
    sc = get_scenario(name, {"law.kind": kind})
    law = sc.make_agent()
    assert isinstance(law, Law)
    assert hash(law) == hash(sc.make_agent()) and law == sc.make_agent()
    t = 1.5  # laws are time-invariant feedbacks; t is passed through
    v, w = _check_vectorised(law, t)
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(w)) and np.all(v >= 0.0)
    # the measured opponent speed replaces the nominal one
    v1, _ = law.command(t, RHO, DELTA, GAMMA, opponent_speed=sc.opponent.speed)
    assert np.allclose(v1, v)
    reo = np.broadcast_to(law.reorientation_error(RHO, DELTA, GAMMA), RHO.shape)
    domain = getattr(law, "in_domain", lambda *e: np.ones(RHO.shape, bool))(RHO, DELTA, GAMMA)
    assert np.all(np.isfinite(reo[domain]))  # a half-global law is undefined outside


@pytest.mark.parametrize("kind", list(OPPONENTS))
def test_every_strategy_meets_the_contract(kind):
    sc = get_scenario("pursuit-case1", {"opponent.kind": kind, **OPPONENTS[kind].example})
    st = sc.make_opponent()
    assert isinstance(st, Strategy)
    assert hash(st) == hash(sc.make_opponent()) and st == sc.make_opponent()
    v, w = _check_vectorised(st, T)
    assert np.all(np.abs(w) <= st.omega_bound + 1e-12)
    assert np.allclose(v, sc.opponent.speed)
    if OPPONENTS[kind].time_only:  # the episode plan tabulates it on t alone
        v2, w2 = st.command(T, RHO[::-1], -DELTA, GAMMA + 1.0)
        assert np.array_equal(np.broadcast_to(w2, T.shape), w)
    pts = sc.breakpoints()
    assert all(0.0 < p < sc.t_final for p in pts) and pts == sorted(pts)
