"""``summary.json`` of a run: outcome, extremes, the theorem's bounds and conditions.

Schema (all SI: m, s, rad, m/s, rad/s; null where not applicable):
    scenario, model, role, law, status ("captured" | "safety_breach" | "time_limit" | ...)
    captured (bool), capture_time (s | null), safety_violated (bool), breach_time (s | null)
    duration (s), min_range, max_range (m), rho_min (m | null)
    initial: {rho, delta, gamma}, final: {rho, delta, gamma} (continuous representatives)
    bounds: {T2, max_range_bound, safety_lower_bound, ...}: the theorem's guarantees where
            its sufficient conditions all hold, else null
    bounds_evaluated: the same formulas evaluated regardless of the conditions where the
            formula is defined (for comparison only: not guarantees when conditions fail)
    conditions: {name: bool} for each sufficient condition of the theorem (null for baselines)
    conditions_all_hold (bool | null)
    max_speed (m/s), max_turn_rate (rad/s): the agent's commands; opponent_max_speed,
    opponent_max_turn_rate likewise
    min_safety_margin (m | null): min over t of rho(t) - rho_lower(t) (evasion, where available)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pe_mujoco.spec.scenarios import Scenario
from pe_mujoco.spec.trajectory import Trajectory
from pe_mujoco.theory.guarantees import guarantees_block, theorem_bounds  # noqa: F401 - re-exported
from pe_mujoco.theory.team import team_block


def _f(x) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def bound_curves(scenario: Scenario, t: np.ndarray) -> dict[str, Any]:
    """Curves for plots and recordings: rho_bar(t), max-range bound, rho_min, rho_lower(t)."""
    b = theorem_bounds(scenario)
    out: dict[str, Any] = {}
    if scenario.rho_min is not None and scenario.role == "evasion":
        out["rho_min"] = scenario.rho_min
    if b is None:
        return out
    if scenario.role == "pursuit":
        rb = b.rho_bar(t)
        if np.isfinite(rb).any():
            out["rho_bar"] = (t, rb)
        if math.isfinite(b.max_range):
            out["max_range_bound"] = b.max_range
    else:
        lo = b.rho_lower(t)
        if np.isfinite(lo).any():
            out["safety_lower"] = (t, lo)
    return out


def summarize(scenario: Scenario, traj: Trajectory, model: str) -> dict[str, Any]:
    """The summary dict (see module docstring) of one run."""
    agent_cmd = traj.cmd_pursuer if scenario.role == "pursuit" else traj.cmd_evader
    opp_cmd = traj.cmd_evader if scenario.role == "pursuit" else traj.cmd_pursuer
    rho0, d0, g0 = scenario.initial_errors
    report = scenario.conditions()
    b = theorem_bounds(scenario)
    holds = bool(report.all_hold) if report is not None else None

    evaluated: dict[str, Any] = {"T1": None, "T2": None, "max_range_bound": None,
                                 "safety_lower_bound": None}  # fmt: skip
    min_margin = None
    if b is not None and scenario.role == "pursuit":
        evaluated.update(
            T1=_f(b.T1),
            T2=_f(b.T2),
            max_range_bound=_f(b.max_range),
            max_gamma_tilde_bound=_f(b.max_gamma_tilde),
            speed_bounds=[b.speed_min, b.speed_max],
        )
    elif b is not None:
        evaluated.update(
            safety_lower_bound=_f(b.safety_floor),
            T_eta=_f(b.T_eta),
            zeta_M=_f(b.zeta_M),
            r_star=_f(b.r_star),
            speed_bounds=[b.speed_min, b.speed_max],
        )
        lo = b.rho_lower(traj.t)
        if np.isfinite(lo).any():
            min_margin = _f(np.nanmin(traj.rho - lo))
    # Speed bounds (bound_vp, bound_ve) hold by construction; the rest need the conditions.
    bounds = {k: (v if holds or k == "speed_bounds" else None) for k, v in evaluated.items()}

    def errs(i: int) -> dict[str, float]:
        return {
            "rho": float(traj.rho[i]),
            "delta": float(traj.delta[i]),
            "gamma": float(traj.gamma[i]),
        }

    out: dict[str, Any] = {
        "scenario": scenario.name,
        "model": model,
        "role": scenario.role,
        "law": scenario.law.kind,
        "status": traj.status,
        "captured": bool(traj.captured),
        "capture_time": _f(traj.capture_time),
        "safety_violated": bool(traj.safety_violated),
        "breach_time": _f(traj.breach_time),
        "duration": float(traj.t[-1]),
        "min_range": float(np.min(traj.rho)),
        "max_range": float(np.max(traj.rho)),
        "rho_min": scenario.rho_min if scenario.role == "evasion" else None,
        "capture_radius": scenario.capture_radius,
        "initial": {"rho": rho0, "delta": d0, "gamma": g0},
        "final": errs(-1),
        "bounds": bounds,
        "bounds_evaluated": evaluated,
        "conditions": report.as_dict() if report is not None else None,
        "conditions_all_hold": holds,
        "max_speed": float(np.max(np.abs(agent_cmd[:, 0]))),
        "max_turn_rate": float(np.max(np.abs(agent_cmd[:, 1]))),
        "opponent_max_speed": float(np.max(np.abs(opp_cmd[:, 0]))),
        "opponent_max_turn_rate": float(np.max(np.abs(opp_cmd[:, 1]))),
        "min_safety_margin": min_margin,
        "seed": scenario.seed,
    }
    # a team run (issue 21): these fields are pursuer 1's pair, status and capture the
    # team's; the "team" block has every pair and the team (pe_mujoco.theory.team)
    out["guarantees"] = guarantees_block(scenario, traj.pair(0), b)
    if scenario.n_pursuers > 1:
        out["team"] = team_block(scenario, traj)
    if scenario.stl:
        from pe_mujoco.spec.stl import evaluate

        out["guarantees"]["stl"] = evaluate(scenario.stl, traj, scenario.role)
    return out
