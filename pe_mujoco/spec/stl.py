"""Your own specifications: Signal Temporal Logic properties over a run's signals (rtamt).

A scenario may list properties (``stl = ["always (rho >= 5.5)", ...]``), each an STL formula
in rtamt's syntax over the signals

    rho (m), delta, gamma (rad, continuous representatives), v (m/s) and omega (rad/s): the
    agent's commanded speed and turn rate, v_opp and omega_opp: the opponent's, t (s)

with bounded operators in seconds (``eventually[0:20] (rho <= 0.1)``,
``always[0:5] (abs(omega) <= 12.5)``). Each is monitored on the run with rtamt's dense-time
offline monitor (piecewise-linear signals between samples, so non-uniform samples such as an
event-located capture are fine); its robustness at t = 0 is reported beside the built-in
verdicts: > 0 satisfied with that margin, < 0 violated (SI units of the atomic predicates).

rtamt (nickovic/rtamt) is a maintained STL library (discrete and dense time, offline and
online monitors) that installs from PyPI on Python 3.11 with its antlr4 runtime. A formula
that rtamt cannot parse, or that names another signal, raises :class:`SpecificationError`
with one line naming the property.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.trajectory import Trajectory

SIGNALS = ("rho", "delta", "gamma", "v", "omega", "v_opp", "omega_opp", "t")


class SpecificationError(UserError):
    """An STL property that cannot be monitored (syntax, unknown signal)."""


def _spec(formula: str, index: int):
    import rtamt

    spec = rtamt.StlDenseTimeSpecification()
    for s in SIGNALS:
        spec.declare_var(s, "float")
    spec.spec = formula
    try:
        spec.parse()
    except Exception as e:  # rtamt raises several exception types, all a bad formula
        msg = " ".join(str(e).split()) or type(e).__name__
        raise SpecificationError(
            f"stl[{index}] = {formula!r}: not a valid STL property over {', '.join(SIGNALS)}: {msg}"
        ) from None
    return spec


def check_formulas(formulas) -> tuple[str, ...]:
    """Validate a scenario's ``stl`` list (strings); returns it as a tuple."""
    if isinstance(formulas, str) or not all(isinstance(f, str) for f in formulas):
        raise SpecificationError(f"stl={formulas!r}: expected a list of formula strings")
    for i, f in enumerate(formulas):
        _spec(f, i)
    return tuple(formulas)


def signals(traj: Trajectory, role: str) -> dict[str, np.ndarray]:
    """The monitored signals of a run (see module docstring)."""
    agent = traj.cmd_pursuer if role == "pursuit" else traj.cmd_evader
    opp = traj.cmd_evader if role == "pursuit" else traj.cmd_pursuer
    return {
        "rho": traj.rho, "delta": traj.delta, "gamma": traj.gamma,
        "v": agent[:, 0], "omega": agent[:, 1], "v_opp": opp[:, 0], "omega_opp": opp[:, 1],
        "t": traj.t,
    }  # fmt: skip


def robustness(formula: str, t: np.ndarray, sig: dict[str, np.ndarray], index: int = 0) -> float:
    """Robustness at t = 0 of ``formula`` on the signals ``sig`` sampled at ``t`` (s)."""
    spec = _spec(formula, index)
    t = np.asarray(t, dtype=float)
    keep = np.concatenate([[True], np.diff(t) > 0])  # strictly increasing times
    tl = t[keep].tolist()
    args = [[name, [[a, b] for a, b in zip(tl, np.asarray(sig[name], float)[keep].tolist(),
                                              strict=True)]]
            for name in SIGNALS]  # fmt: skip
    out = spec.evaluate(*args)
    return float(out[0][1]) if out else float("nan")


def evaluate(formulas, traj: Trajectory, role: str) -> list[dict[str, Any]]:
    """[{formula, robustness, satisfied}] of each property on the run."""
    sig = signals(traj, role)
    res = []
    for i, f in enumerate(formulas):
        r = robustness(f, traj.t, sig, i)
        res.append({"formula": f, "robustness": r, "satisfied": bool(r > 0) if r == r else None})
    return res


def stl_lines(model: str, results: list[dict[str, Any]]) -> list[str]:
    """One console line per violated property."""
    return [f"{model}: STL property violated: {r['formula']} (robustness {r['robustness']:.4g})"
            for r in results if r["satisfied"] is False]  # fmt: skip
