"""Verdicts of a team run (issue 21): every pursuer's pair, and the team.

What carries over from the paper, and what does not:

- **Pursuit by N pursuers** (role "pursuit"). Theorem 2 asks nothing of the evader but
  |omega_e| <= omega_M at a constant speed v_e, whatever it reacts to. So every pursuer whose
  pair meets the theorem's hypotheses keeps its own guarantees on its own pair (capture by T2_i,
  the range majorant rho_bar_i(t), the gamma_tilde majorant, the speed bounds), and the team
  captures by min_i T2_i over those pursuers: the **team guarantee**, decided like a capture
  verdict (controllers.verdicts.capture_verdict) and classified against the model hypotheses of
  the pursuer that sets the bound. A pair that ends because a teammate captured first has its
  capture verdict undecided unless that was after its own T2_i (then it is broken: it should
  have captured earlier).
- **Evasion from N pursuers** (role "evasion"). Theorem 3 is for one pursuer; against several
  the evader's law reacts to a target or a weighted mix (controllers.team), which no theorem
  covers. Every pair's Theorem 3 verdicts are therefore comparisons (the hypothesis
  ``one_pursuer`` fails), and the team block states the plain fact of the run: did the evader
  keep rho_i > rho_min against every pursuer (``safety``).

:func:`team_block` is the ``team`` block of a team run's summary.json::

    n_pursuers, evader_rule, captured_by (1-based or null), breached_by (1-based or null)
    pairs        [{pursuer (1-based), start [x, y, theta], min_range_m, captured, T2_s,
                   guarantees (the pair's guarantees block, pe_mujoco.theory.guarantees)}]
    team_guarantee  pursuit: {statement, bound_s, set_by (1-based), applies_to [1-based],
                   verdict (controllers.verdicts.Verdict as a dict, with its outcome)}
    safety       evasion: {statement, theorem null, per_pursuer [{pursuer, min_range_m,
                   kept}], kept}
    teammate_contacts  [{t, pair [1-based, 1-based], impulse_n_s}] (MuJoCo; [] kinematic)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controllers.verdicts import capture_verdict, classify
from pe_mujoco.spec.scenarios import Scenario
from pe_mujoco.spec.trajectory import Trajectory
from pe_mujoco.theory.guarantees import guarantees_block, model_hypotheses, theorem_bounds

TEAM_STATEMENT = (
    "captured by min_i T2_i: each pursuer whose pair meets Theorem 2's hypotheses keeps its "
    "own guarantee, so the team captures no later than the best-placed of them"
)
SAFETY_STATEMENT = (
    "rho_i > rho_min against every pursuer: a fact of the run; no theorem covers an evader "
    "against several pursuers"
)


def _one_based(i: Any) -> int | None:
    return None if i is None else int(i) + 1


def team_block(scenario: Scenario, traj: Trajectory) -> dict[str, Any] | None:
    """The ``team`` block (module docstring) of a run of ``scenario``; None for N = 1."""
    n = scenario.n_pursuers
    if n == 1:
        return None
    pairs, views = [], []
    for i, sc in enumerate(scenario.pairs()):
        tr = traj.pair(i)
        b = theorem_bounds(sc)
        g = guarantees_block(sc, tr, b)
        t2 = getattr(b, "T2", None) if scenario.role == "pursuit" else None
        pairs.append({
            "pursuer": i + 1, "start": list(sc.pursuer.as_tuple()),
            "min_range_m": float(np.min(tr.rho)), "captured": bool(tr.captured),
            "T2_s": None if t2 is None or not math.isfinite(t2) else float(t2),
            "guarantees": g,
        })  # fmt: skip
        views.append((sc, tr))
    out: dict[str, Any] = {
        "n_pursuers": n,
        "evader_rule": scenario.team.evader_rule,
        "captured_by": _one_based(traj.meta.get("captured_by")),
        "breached_by": _one_based(traj.meta.get("breached_by")),
        "pairs": pairs,
        "teammate_contacts": [
            {**c, "pair": [int(j) + 1 for j in c["pair"]]}
            for c in traj.meta.get("teammate_contacts", [])
        ],
    }
    if scenario.role == "pursuit":
        out["team_guarantee"] = _team_guarantee(pairs, views, traj)
    else:
        rho_min = float(scenario.rho_min)
        per = [{"pursuer": p["pursuer"], "min_range_m": p["min_range_m"],
                "kept": p["min_range_m"] > rho_min and out["breached_by"] != p["pursuer"]}
               for p in pairs]  # fmt: skip
        out["safety"] = {"statement": SAFETY_STATEMENT, "theorem": None, "rho_min": rho_min,
                         "per_pursuer": per, "kept": all(p["kept"] for p in per)}  # fmt: skip
    return out


def min_t2(t2s, applies) -> tuple[float | None, int | None]:
    """The team bound: (min_i T2_i s, its 0-based i) over the pursuers whose theorem applies
    (``applies[i]``) and whose T2_i is defined; (None, None) where there is none. The one rule
    of the team's bound, for a run's team block and a sweep row's columns."""
    ok = [(float(t), i) for i, (t, a) in enumerate(zip(t2s, applies, strict=True))
          if a and t is not None and math.isfinite(t)]  # fmt: skip
    return min(ok) if ok else (None, None)


def _team_guarantee(pairs, views, traj: Trajectory) -> dict[str, Any]:
    """Capture by min_i T2_i over the pursuers whose pair's theorem applies."""
    ok = [p for p in pairs if p["guarantees"]["applies"] and p["T2_s"] is not None]
    bound, i = min_t2([p["T2_s"] for p in pairs], [p["guarantees"]["applies"] for p in pairs])
    best = None if i is None else pairs[i]
    cap = traj.capture_time if traj.captured else None
    v = capture_verdict(bound, cap, float(traj.t[-1]), bool(ok))
    if best is not None:
        sc, tr = views[best["pursuer"] - 1]
        v = classify(v, model_hypotheses(sc, tr))
    d = v.as_dict()
    d["label"] = "team capture by min_i T2_i"
    return {
        "statement": TEAM_STATEMENT,
        "bound_s": bound,
        "set_by": None if best is None else best["pursuer"],
        "applies_to": [p["pursuer"] for p in ok],
        "verdict": d,
    }


def team_lines(model: str, block: dict[str, Any] | None) -> list[str]:
    """Console lines of a team block: one per pair, then the team's."""
    if not block:
        return []
    lines = []
    for p in block["pairs"]:
        g = p["guarantees"]
        broken = g["broken"]
        outcomes = g.get("outcomes", {})
        state = ("no theorem" if g["applies"] is None else
                 "theorem applies" if g["applies"] else "theorem does not apply")  # fmt: skip
        tail = ", ".join(f"{k} {outcomes.get(k, 'broken')}" for k in broken) or "nothing broken"
        t2 = "" if p["T2_s"] is None else f", T2 {p['T2_s']:.3f} s"
        lines.append(f"[{model}] pursuer {p['pursuer']}: {state}{t2}, min range "
                     f"{p['min_range_m']:.3f} m; {tail}")  # fmt: skip
    if "team_guarantee" in block:
        tg = block["team_guarantee"]
        v = tg["verdict"]
        if tg["bound_s"] is None:
            lines.append(f"[{model}] team: no pursuer's theorem applies, no team bound")
        else:
            res = {True: "HOLDS", False: "BROKEN", None: "undecided"}[v["holds"]]
            out = f" ({v['outcome']})" if v.get("outcome") not in (None, "held") else ""
            lines.append(
                f"[{model}] team: capture by min_i T2_i = {tg['bound_s']:.3f} s (pursuer "
                f"{tg['set_by']}): {res}{out}; captured by pursuer {block['captured_by']}"
                + (f" at {v['value']:.3f} s" if block["captured_by"] else "")
            )
    else:
        s = block["safety"]
        worst = min(s["per_pursuer"], key=lambda p: p["min_range_m"])
        lines.append(f"[{model}] evader vs {block['n_pursuers']} pursuers (rule "
                     f"{block['evader_rule']}, no theorem): rho > rho_min "
                     f"{'kept' if s['kept'] else 'NOT kept'} (closest: pursuer "
                     f"{worst['pursuer']}, {worst['min_range_m']:.4f} m vs "
                     f"{s['rho_min']:g} m)")  # fmt: skip
    for c in block["teammate_contacts"]:
        lines.append(f"[{model}] teammate contact: pursuers {c['pair'][0]} and {c['pair'][1]} "
                     f"at {c['t']:.3f} s, impulse {c['impulse_n_s']:.3g} N s")  # fmt: skip
    return lines
