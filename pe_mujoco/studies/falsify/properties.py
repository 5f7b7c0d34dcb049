"""The properties a falsification attacks, and their robustness (negative = broken).

Each property is one guarantee of Theorem 2 or 3 (controllers.bounds), measured on a run's
samples (t s, rho m, delta rad, gamma rad). Its *margin* is the margin of the guarantee's
verdict (controllers.verdicts, the same functions pe_mujoco.theory.guarantees calls for
summary.json, so the falsifier and the verdicts never disagree): the signed distance to the
bound at the worst sample, in the bound's unit, >= 0 where the bound is respected. Its
*robustness*, the search's objective, is that margin, normalised where a ratio is asked:

    capture-time    pursuit  margin T2 - T (s)          robustness 1 - T/T2        (eq. T1)
    max-range       pursuit  margin bound - max rho (m) robustness 1 - max rho/bound
                                                                              (eq. bound_rho)
    range-majorant  pursuit  min_t rho_bar(t) - rho(t) for t < T2 (m), robustness = margin
                                                                               (eq. rho_bar)
    safety-lower    evasion  min_t rho(t) - rho_lower(t) (m), robustness = margin (eq. safety)
    rho-min         evasion  min_t rho(t) - rho_min (m), robustness = margin   (Theorem 3)
    stl             either   your own STL formula (spec key ``stl``) over rho, delta, gamma,
                             v, omega, v_opp, omega_opp, t: its rtamt robustness at t = 0
                             (pe_mujoco.spec.stl, the monitor of the scenarios' ``stl`` lists)

A run not captured by its end t_end counts as T = t_end: broken (robustness <= 0) when
t_end >= T2, *undecided* (flagged, robustness 1 - t_end/T2 > 0, an upper bound) when the
run stopped before T2. The falsifier minimises robustness; a negative value with the
theorem's hypotheses holding would be a counterexample to the theorem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.verdicts import capture_verdict, signal_verdict
from pe_mujoco.spec.scenarios import Scenario, ScenarioError


@dataclass(frozen=True)
class Signals:
    """A run's samples up to its end: t (s), rho (m), delta, gamma (rad); its capture time
    (s, or None) and end time t_end (s)."""

    t: np.ndarray
    rho: np.ndarray
    delta: np.ndarray
    gamma: np.ndarray
    capture_time: float | None
    t_end: float
    commands: dict | None = None  # v, omega, v_opp, omega_opp (m/s, rad/s), for STL

    @classmethod
    def from_trajectory(cls, traj) -> Signals:
        from pe_mujoco.spec.stl import signals

        sig = signals(traj, traj.role)
        cmds = {k: sig[k] for k in ("v", "omega", "v_opp", "omega_opp")}
        return cls(traj.t, traj.rho, traj.delta, traj.gamma, traj.capture_time,
                   float(traj.t[-1]), cmds)  # fmt: skip


@dataclass(frozen=True)
class Property:
    """One attackable guarantee: name, role, the verdict it mirrors, units, description."""

    name: str
    role: str
    verdict: str
    margin_unit: str
    robustness_unit: str
    label: str
    formula: str | None = None  # stl only

    @property
    def key(self) -> str:
        """What a job carries to a worker: the name, and the formula for stl."""
        return self.name if self.formula is None else f"stl:{self.formula}"

    def evaluate(self, scenario: Scenario, sig: Signals) -> dict[str, Any]:
        """{robustness, margin, value, bound, worst_time, undecided} for one run."""
        if self.name == "stl":
            return _stl(self.formula, sig)
        return _EVALUATORS[self.name](scenario, sig)


def _bounds(scenario: Scenario):
    from pe_mujoco.theory.summary import theorem_bounds

    return theorem_bounds(scenario)


def _capture_time(sc: Scenario, s: Signals) -> dict[str, Any]:
    T2 = _bounds(sc).T2
    v = capture_verdict(T2, s.capture_time, s.t_end, True)
    if v.margin is None:  # undecided: not captured, the run ended before T2
        return {"robustness": 1.0 - s.t_end / T2, "margin": T2 - s.t_end, "value": s.t_end,
                "bound": T2, "worst_time": s.t_end, "undecided": True}  # fmt: skip
    return _from_verdict(v, v.margin / T2)


def _from_verdict(v, robustness: float) -> dict[str, Any]:
    return {"robustness": float(robustness), "margin": v.margin, "value": v.value,
            "bound": v.bound, "worst_time": v.worst_time, "undecided": False}  # fmt: skip


def _max_range(sc: Scenario, s: Signals) -> dict[str, Any]:
    bound = _bounds(sc).max_range
    i = int(np.argmax(s.rho))
    v = signal_verdict("max_range", "max-range bound", s.t[i : i + 1], s.rho[i : i + 1], bound,
                       "<=", "m", True)  # fmt: skip
    return _from_verdict(v, v.margin / bound)


def _range_majorant(sc: Scenario, s: Signals) -> dict[str, Any]:
    v = signal_verdict("range_majorant", "range majorant", s.t, s.rho, _bounds(sc).rho_bar(s.t),
                       "<=", "m", True)  # fmt: skip
    return _from_verdict(v, v.margin)


def _safety_lower(sc: Scenario, s: Signals) -> dict[str, Any]:
    v = signal_verdict("range_minorant", "safety lower bound", s.t, s.rho,
                       _bounds(sc).rho_lower(s.t), ">=", "m", True)  # fmt: skip
    return _from_verdict(v, v.margin)


def _rho_min(sc: Scenario, s: Signals) -> dict[str, Any]:
    v = signal_verdict("safety_margin", "safety margin", s.t, s.rho, float(sc.rho_min), ">=",
                       "m", True)  # fmt: skip
    return _from_verdict(v, v.margin)


def _stl(formula: str, s: Signals) -> dict[str, Any]:
    from pe_mujoco.spec.stl import robustness

    sig = {"rho": s.rho, "delta": s.delta, "gamma": s.gamma, "t": s.t, **(s.commands or {})}
    r = robustness(formula, s.t, sig)
    return {"robustness": r, "margin": r, "value": None, "bound": None, "worst_time": None,
            "undecided": False}  # fmt: skip


def _team_capture(sc: Scenario, s: Signals) -> dict[str, Any]:
    """The team guarantee (issue 21): the team's capture time T against min_i T2_i over the
    pursuers whose pair's theorem applies (pe_mujoco.studies.sweep.rows.team_bound)."""
    from pe_mujoco.studies.sweep.rows import team_bound

    bound = team_bound(sc)
    v = capture_verdict(bound, s.capture_time, s.t_end, True)
    if v.margin is None:
        return {"robustness": 1.0 - s.t_end / bound, "margin": bound - s.t_end,
                "value": s.t_end, "bound": bound, "worst_time": s.t_end,
                "undecided": True}  # fmt: skip
    return _from_verdict(v, v.margin / bound)


def property_from_key(key: str) -> Property:
    """The Property a job's key names (:attr:`Property.key`)."""
    if key.startswith("stl:"):
        return Property("stl", "either", "stl", "", "STL robustness", "STL property",
                        key[4:])  # fmt: skip
    return PROPERTIES[key]


_EVALUATORS = {
    "capture-time": _capture_time,
    "max-range": _max_range,
    "range-majorant": _range_majorant,
    "safety-lower": _safety_lower,
    "rho-min": _rho_min,
    "team-capture": _team_capture,
}

#: The registry of attackable properties.
PROPERTIES: dict[str, Property] = {
    p.name: p
    for p in (
        Property("capture-time", "pursuit", "capture_by_T2", "s", "1 - T/T2",
                 "capture time T against T2 (Theorem 2)"),
        Property("max-range", "pursuit", "max_range", "m", "1 - max rho/bound",
                 "max range against the max-range bound, eq. (bound_rho)"),
        Property("range-majorant", "pursuit", "range_majorant", "m", "m",
                 "rho(t) against the majorant rho_bar(t), eq. (rho_bar)"),
        Property("safety-lower", "evasion", "range_minorant", "m", "m",
                 "rho(t) against the safety lower bound rho_lower(t), eq. (safety)"),
        Property("rho-min", "evasion", "safety_margin", "m", "m",
                 "rho(t) against rho_min (Theorem 3)"),
        Property("team-capture", "pursuit", "team_capture", "s", "1 - T/min_i T2_i",
                 "a team's capture time T against min_i T2_i (issue 21)"),
    )
}  # fmt: skip


def bound_missing(name: str, scenario: Scenario) -> bool:
    """True where property ``name``'s bound is not defined for ``scenario`` (T2 and rho_bar
    need Theorem 2's eta > c0 omega_M/k; the max-range bound a finite value; rho_lower
    Theorem 3's r_lower and T_eta): the property cannot be evaluated there. STL formulas
    need no bound."""
    if name not in PROPERTIES:
        return False
    if name == "team-capture":
        from pe_mujoco.studies.sweep.rows import team_bound

        return not math.isfinite(team_bound(scenario))
    b = _bounds(scenario)
    if b is None:
        return True
    return bool(
        (name in ("capture-time", "range-majorant") and b.T2 is None)
        or (name == "max-range" and not math.isfinite(b.max_range))
        or (name == "safety-lower" and (b.r_lower is None or b.T_eta is None))
    )


def get_property(name: str, scenario: Scenario, formula: str | None = None) -> Property:
    """The property ``name`` for ``scenario`` (role and bound availability checked); ``stl``
    takes its ``formula`` (checked with rtamt)."""
    if name == "stl":
        if not formula:
            raise ScenarioError("property='stl' needs stl = \"<formula>\" (rtamt syntax)")
        from pe_mujoco.spec.stl import check_formulas

        check_formulas([formula])
        return property_from_key(f"stl:{formula}")
    if name not in PROPERTIES:
        raise ScenarioError(f"property={name!r}: allowed {', '.join([*PROPERTIES, 'stl'])}")
    p = PROPERTIES[name]
    if (name == "team-capture") != (scenario.n_pursuers > 1):
        raise ScenarioError(
            f"property={name!r} with {scenario.n_pursuers} pursuer(s): a team (team.n > 1, "
            "[[pursuers]]) takes property='team-capture' and only it; one pursuer the others"
        )
    if scenario.role != p.role:
        allowed = ", ".join(k for k, v in PROPERTIES.items() if v.role == scenario.role)
        raise ScenarioError(
            f"property={name!r} is a {p.role} guarantee but the base scenario's role is "
            f"{scenario.role!r}: allowed {allowed}"
        )
    if scenario.law.kind != "global":
        raise ScenarioError(
            f"law.kind={scenario.law.kind!r}: the theorems' guarantees need law.kind='global'"
        )
    if bound_missing(name, scenario):
        raise ScenarioError(
            f"property={name!r}: its bound is not defined for the base scenario's gains "
            "(eta <= c0 omega_M/k or nu <= 0): allowed gains that meet the theorem's "
            'conditions, e.g. [set] "gains.preset" = "conservative"'
        )
    return p
