"""Slip onset, checked independently of MuJoCo (simulation against theory tier).

The ideal closed loop (kinematic reference) gives the pursuer's demand of tyre force per unit
mass, a(t) = |(v omega, dv/dt)| (m/s^2). Coulomb friction delivers at most mu g, so a robot
that follows the ideal path until the demand first exceeds mu g starts to slide sideways
there, its lateral slip speed growing as the unmet demand's integral,
s' = a - mu g while s > 0 (a clipped integrator). The MuJoCo robot's axle must then reach a
lateral slip speed EPS when s does (within one control period), and where the demand never
exceeds mu g its lateral slip must stay at soft-contact creep (millimetres per second).
"""

from __future__ import annotations

import numpy as np
import pytest

from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.engines.mujoco.serial import effective_scenario, simulate_mujoco
from pe_mujoco.spec.scenarios import get_scenario

G = 9.81
EPS = 0.05  # m/s: lateral slip speed taken as "sliding" (creep is < 0.01 m/s here)
CREEP = 0.01  # m/s: bound of soft-contact creep in these turns
#: Soft-contact creep per unit lateral acceleration (s), measured in steady turns
#: (models/README.md: 2.5 mm/s at 1.2 m/s^2, 7.0 mm/s at 3.4 m/s^2); the tyres carry it on
#: top of any sliding, so it is taken off the measured slip before timing the onset.
CREEP_TIME_S = 2.06e-3


def _crossing(t, x, level):
    """First time (s) x crosses ``level`` upward, interpolated between samples; None."""
    i = np.flatnonzero(x >= level)
    if i.size == 0:
        return None
    k = int(i[0])
    if k == 0:
        return float(t[0])
    s = (level - x[k - 1]) / (x[k] - x[k - 1])
    return float(t[k - 1] + s * (t[k] - t[k - 1]))


def _runs(mu, t_final):
    sc = get_scenario(
        "pursuit-case1",
        {"capture_radius": 0.1, "mujoco.pass_through": True, "mujoco.floor_friction": mu,
         "t_final": t_final},
    )  # fmt: skip
    sc = effective_scenario(sc)
    kin, mj = simulate(sc), simulate_mujoco(sc)
    t = mj.t
    dt = float(t[1] - t[0])
    v, w = kin.at(t, "cmd_pursuer").T
    demand = np.hypot(np.abs(v * w), np.gradient(v, dt))
    s = np.zeros_like(t)  # lateral slip speed of a friction-limited ideal robot
    for k in range(1, t.size):
        s[k] = max(0.0, s[k - 1] + (demand[k - 1] - mu * G) * dt)
    lat = np.abs(mj.extra["pursuer_lateral_slip_m_s"])
    return t, dt, demand, s, lat


@pytest.mark.slow
@pytest.mark.parametrize("mu,t_final", [(0.12, 13.5), (0.2, 16.5)])
def test_slip_starts_where_demand_exceeds_mu_g(mu, t_final):
    t, dt, demand, s, lat = _runs(mu, t_final)
    t_star = _crossing(t, demand, mu * G)
    assert t_star is not None and t_star > 5.0  # the demand crosses mu g mid-run
    before = t < t_star - dt
    assert lat[before].max() < CREEP  # no sliding while the demand is within mu g
    sliding = lat - CREEP_TIME_S * np.minimum(demand, mu * G)
    t_pred, t_mj = _crossing(t, s, EPS), _crossing(t, sliding, EPS)
    assert t_pred is not None and t_mj is not None
    assert abs(t_mj - t_pred) <= dt  # within one control period


@pytest.mark.slow
@pytest.mark.parametrize("mu", [0.3, 1.0])
def test_no_slip_where_demand_stays_below_mu_g(mu):
    t, _, demand, s, lat = _runs(mu, 18.0)
    assert demand.max() < mu * G
    assert s.max() == 0.0
    assert lat.max() < CREEP
