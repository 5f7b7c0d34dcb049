"""Simulation against theory: with the hypotheses holding, every verdict of Theorems 2 and 3
holds on the ideal closed loop, over seeded random starts on the whole circle, random gains
that satisfy the sufficient conditions and random admissible opponents (issue 9).

Each theorem gets 8 batches x 25 starts = 200 episodes of the batched RK4
(pe_mujoco.engines.kinematic.simulate_batch, its observer giving the time series), judged by the
production path: Trajectory -> pe_mujoco.theory.guarantees.guarantees_block. A failure here is a bug
in our code or a counterexample to the theorem, never a tolerance to widen.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controllers.conditions import c0_star, eta_max
from pe_mujoco.engines.kinematic import simulate_batch
from pe_mujoco.spec.scenarios import OpponentConfig, Pose, get_scenario
from pe_mujoco.spec.trajectory import Trajectory
from pe_mujoco.theory.guarantees import guarantees_block
from pe_mujoco.theory.summary import theorem_bounds

BATCHES, PER_BATCH = 8, 25


def _opponent(rng, kind: str, speed: float, omega_M: float, role: str) -> OpponentConfig:
    """An admissible opponent: |omega| <= omega_M, constant speed."""
    a = omega_M * rng.uniform(0.3, 1.0)
    if kind == "random":
        return OpponentConfig(kind="random", speed=speed, omega_bound=omega_M,
                              n_terms=int(rng.integers(1, 6)),
                              max_frequency=float(rng.uniform(0.2, 3.0)))  # fmt: skip
    if kind == "bang-bang":
        return OpponentConfig(kind="bang-bang", speed=speed, amplitude=omega_M,
                              period=float(rng.uniform(0.5, 5.0)))  # fmt: skip
    if kind == "constant":
        return OpponentConfig(kind="constant", speed=speed, omega0=float(rng.choice([-1, 1]) * a))
    if kind == "tanh-los":
        return OpponentConfig(kind="tanh-los", speed=speed, gain=float(a))
    w1, w2 = rng.uniform(0.1, 2.0, 2)
    f = rng.uniform(0.2, 0.8)
    return OpponentConfig(kind="sinusoids", speed=speed, sin_terms=((f * a, w1),),
                          cos_terms=(((1 - f) * a, w2),))  # fmt: skip


def _random_starts(rng, n: int, rho_lo: float, rho_hi: float):
    """Evader at the origin, pursuer at a random bearing and range, both headings random."""
    rho = rng.uniform(rho_lo, rho_hi, n)
    bearing = rng.uniform(-math.pi, math.pi, n)
    P = np.stack([rho * np.cos(bearing), rho * np.sin(bearing),
                  rng.uniform(-math.pi, math.pi, n)], axis=1)  # fmt: skip
    E = np.stack([np.zeros(n), np.zeros(n), rng.uniform(-math.pi, math.pi, n)], axis=1)
    return P, E


def _run_batch(scenario, P, E):
    """simulate_batch with an observer; one Trajectory per episode (poses not recorded)."""
    n = len(P)
    steps: list[np.ndarray] = []  # per observed step: (len(idx), 9) rows of idx, t, ...

    def observer(idx, t, rho, delta, gamma, cp, ce):
        cols = (idx, t, rho, delta, gamma, *cp, *ce)
        steps.append(np.stack(np.broadcast_arrays(*(np.asarray(c, float) for c in cols)), 1))

    res = simulate_batch(scenario, P, E, observer=observer)
    rows = np.concatenate(steps)
    rows = rows[np.argsort(rows[:, 0], kind="stable")]  # by episode, in time order
    series = np.split(rows[:, 1:], np.flatnonzero(np.diff(rows[:, 0])) + 1)
    assert len(series) == n
    agent = scenario.make_agent()
    out = []
    for i in range(n):
        a = series[i]
        t, rho, delta, gamma = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
        captured = bool(res.captured[i])
        breached = bool(res.breached[i])
        status = "captured" if captured else ("safety_breach" if breached else "time_limit")
        traj = Trajectory(
            t=t, pursuer_pose=np.zeros((len(t), 3)), evader_pose=np.zeros((len(t), 3)),
            rho=rho, delta=delta, gamma=gamma, cmd_pursuer=a[:, 4:6], cmd_evader=a[:, 6:8],
            reorientation_error=np.asarray(agent.reorientation_error(rho, delta, gamma)),
            role=scenario.role, captured=captured,
            capture_time=float(res.capture_time[i]) if captured else None,
            safety_violated=breached, status=status, meta={"model": "kinematic"},
        )  # fmt: skip
        sc = dataclasses.replace(scenario, pursuer=Pose(*P[i]), evader=Pose(*E[i]))
        out.append((sc, traj, res))
    return out


def _judge(cases, expected: set[str]) -> list[str]:
    failures = []
    for sc, traj, _ in cases:
        g = guarantees_block(sc, traj, theorem_bounds(sc))
        assert g["applies"] is True, g["reasons"]
        assert set(g["verdicts"]) == expected
        # the ideal unicycle meets the theorem's model by construction: never "assumption
        # failed", and a counterexample here would be a bug or a real one
        assert g["assumptions_met"] is True and g["model_hypotheses"] == {}
        assert g["counterexamples"] == []
        for name, v in g["verdicts"].items():
            if v["holds"] is not True or v["outcome"] != "held":
                failures.append(f"{sc.initial_errors} {sc.opponent.kind}: {name} {v}")
    return failures


@pytest.mark.slow
def test_theorem2_every_verdict_holds_on_200_random_cases():
    rng = np.random.default_rng(2)
    base = get_scenario("pursuit-case1")
    kinds = ("random", "bang-bang", "constant", "sinusoids")
    failures, n = [], 0
    for b in range(BATCHES):
        eps = float(rng.uniform(0.4, 1.0))
        omega_M = float(rng.uniform(0.5, 1.5))
        v_e = float(rng.uniform(0.8, 1.5))
        c0 = max(1.0, c0_star(eps)) * float(rng.uniform(1.0, 1.5))
        k = c0 * omega_M / eta_max(eps) * float(rng.uniform(1.05, 2.0))
        law = dataclasses.replace(base.law, epsilon=eps, c0=c0, c=eps * v_e * rng.uniform(1.2, 5),
                                  k=k)  # fmt: skip
        P, E = _random_starts(rng, PER_BATCH, 0.5, 4.0)
        sc = dataclasses.replace(
            base, law=law, omega_max=omega_M, capture_radius=0.05, seed=b,
            opponent=_opponent(rng, kinds[b % 4], v_e, omega_M, "pursuit"), t_final=1.0,
        )  # fmt: skip
        # run to the largest T2 of the batch, so that every capture verdict is decided
        T2 = max(theorem_bounds(dataclasses.replace(sc, pursuer=Pose(*p))).T2 for p in P)
        sc = dataclasses.replace(sc, t_final=1.01 * T2)
        cases = _run_batch(sc, P, E)
        assert all(traj.captured for _, traj, _ in cases)
        failures += _judge(cases, {"capture_by_T2", "max_range", "range_majorant",
                                   "gamma_tilde_majorant", "gamma_tilde_bound",
                                   "speed_bounds"})  # fmt: skip
        n += len(cases)
    assert n >= 200
    assert not failures, failures[:5]


@pytest.mark.slow
def test_theorem3_every_verdict_holds_on_200_random_cases():
    rng = np.random.default_rng(3)
    base = get_scenario("evasion-case1")
    kinds = ("tanh-los", "random", "bang-bang", "constant")
    failures, n = [], 0
    for b in range(BATCHES):
        eps = float(rng.uniform(0.2, 1.0))
        omega_M = float(rng.uniform(0.5, 1.5))
        v_p = float(rng.uniform(0.5, 1.5))
        c0 = max(1.0, c0_star(eps)) * float(rng.uniform(1.0, 1.5))
        k = c0 * omega_M / eta_max(eps) * float(rng.uniform(1.05, 2.0))
        c = (3 + 2 * eps) * v_p * float(rng.uniform(1.05, 3.0))
        rho_min = float(rng.uniform(1.0, 5.0))
        law = dataclasses.replace(base.law, epsilon=eps, c0=c0, c=c, k=k)
        P, E = _random_starts(rng, PER_BATCH, rho_min + 0.05, rho_min + 4.0)
        sc = dataclasses.replace(
            base, law=law, omega_max=omega_M, rho_min=rho_min, seed=b, t_final=5.0,
            opponent=_opponent(rng, kinds[b % 4], v_p, omega_M, "evasion"),
        )  # fmt: skip
        cases = _run_batch(sc, P, E)
        assert not any(traj.safety_violated for _, traj, _ in cases)
        failures += _judge(cases, {"range_minorant", "safety_margin", "speed_bounds"})
        n += len(cases)
    assert n >= 200
    assert not failures, failures[:5]
