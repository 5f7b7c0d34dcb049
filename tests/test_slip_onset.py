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


def _runs(mu, t_final, s_sat=0.1):
    """The ideal demand, the friction-limited ideal robot's lateral slip and MuJoCo's on
    pursuit-case1 at floor friction ``mu``; ``s_sat``: the tyre's saturation slip (m/s)."""
    sc = get_scenario(
        "pursuit-case1",
        {"capture_radius": 0.1, "mujoco.pass_through": True, "mujoco.floor_friction": mu,
         "t_final": t_final, "mujoco.tyre_saturation_slip_m_s": s_sat},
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


def _ramp(mu, jerk=6.0, seconds=1.2, s_sat=0.1):
    """Straight start under an acceleration demand rising at ``jerk`` (m/s^3): wheel set
    points v(t) / r with v = jerk t^2 / 2, torque limit out of the way. Returns t, the
    demand jerk t (m/s^2), the body's forward speed and the wheels' rim speed (m/s), and the
    robot's load-transfer geometry. The tyre (pe_mujoco.engines.mujoco.tyre) is set every
    5 physics steps (10 ms), as in an episode; ``s_sat`` 0: without it."""
    from pe_mujoco.engines.mujoco.plausibility import robot_geometry
    from pe_mujoco.engines.mujoco.serial import build_physics
    from pe_mujoco.engines.mujoco.tyre import TyreHook
    from pe_mujoco.spec import constants as C
    from pe_mujoco.spec.config import MujocoConfig

    _, sp = build_physics(MujocoConfig(floor_friction=mu, pass_through=True, torque_limit_nm=100.0))
    r = sp.robot_spec.rolling_radius_m
    sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0))
    sp.set_planar_state(C.EVADER, (0.0, 50.0, 0.0))
    sp.forward()
    n = int(seconds / sp.timestep)
    t = sp.timestep * np.arange(1, n + 1)
    fwd, rim = np.zeros(n), np.zeros(n)
    tyre = TyreHook()
    tyre.attach(sp, s_sat)
    for k in range(n):
        if k % 5 == 0:
            tyre.control_step(k // 5, sp)
        w = 0.5 * jerk * t[k] ** 2 / r
        sp.set_wheel_command(C.PURSUER, w, w)
        sp.step()
        fwd[k] = sp.velocity_body(C.PURSUER)[0]
        rim[k] = r * float(np.mean(sp.wheel_speed_rad_s(C.PURSUER)))
    return t, jerk * t, fwd, rim, robot_geometry(sp.model, sp.robot_spec)


@pytest.mark.parametrize("mu", [0.3, 0.5])
def test_longitudinal_onset_is_the_load_transfer_limit(mu):
    """Why longitudinal slip starts at 0.84-0.90 mu g: accelerating pitches the chassis onto
    a caster, which takes m a h / L of the normal load off the driven wheels, so traction
    ends at a = mu g / (1 + mu h / L) (0.885 mu g at mu 0.3, 0.822 at 0.5), not at mu g.
    With that limit the onset (0.05 m/s of sliding, creep a / B_f taken off) is predicted
    within one control period."""
    t, demand, fwd, rim, geo = _ramp(mu)
    dt = float(t[1] - t[0])
    a_max = mu * G / (1.0 + mu * geo["com_height_m"] / geo["caster_arm_m"])
    accel = np.convolve(np.gradient(fwd, dt), np.ones(10) / 10, mode="same")
    peak = accel[20:-20].max()
    assert peak == pytest.approx(a_max, rel=0.03)
    assert peak < 0.93 * mu * G  # mu g would be 8-18 % too high
    s = np.cumsum(np.maximum(0.0, demand - a_max)) * dt  # friction-limited robot's sliding
    creep = CREEP_TIME_S * np.minimum(demand, a_max)
    t_pred, t_mj = _crossing(t, s, EPS), _crossing(t, rim - fwd - creep, EPS)
    assert t_pred is not None and t_mj is not None
    assert abs(t_mj - t_pred) <= 0.01  # one control period (100 Hz)
    t_mu_g = _crossing(t, np.cumsum(np.maximum(0.0, demand - mu * G)) * dt, EPS)
    assert t_mu_g - t_mj > 0.03  # the mu g prediction comes tens of ms late
