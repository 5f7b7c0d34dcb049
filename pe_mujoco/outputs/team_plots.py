"""The figure of a team run (issue 21): every robot's path, and each pursuer's range with its
own pair's bounds.

Left: paths in the plane (m), one colour per pursuer (P1..PN), the evader in black; the
kinematic reference solid, MuJoCo dashed; a start marker (triangle) and the end marker of the
run's status. Right: rho_i(t) (m) of every pair in its pursuer's colour, with that pair's
Theorem-2 majorant rho_bar_i(t) dotted (pursuit, where the pair's theorem applies) and its T2_i
as a tick on the time axis; the team bound min_i T2_i is a vertical line; in evasion the
safety margin rho_min is a horizontal line. Titles say the outcome per pair and for the team.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pe_mujoco.outputs.plots import _STYLE, DPI, EVENT_MARKERS
from pe_mujoco.spec.trajectory import Trajectory

#: one colour per pursuer (Okabe-Ito, colour-blind safe), the evader black
PURSUER_COLORS = ("#D55E00", "#0072B2", "#009E73", "#CC79A7", "#E69F00", "#56B4E9",
                  "#F0E442", "#999999")  # fmt: skip
MODEL_DASH = {"kinematic": "-", "mujoco": "--"}


def plot_team(scenario, trajectories: Mapping[str, Trajectory], summaries: Mapping[str, dict],
              out_path: str | Path) -> Path:  # fmt: skip
    """Save the team figure (module docstring) of the runs ``trajectories`` (model -> run)
    with their summaries (``team`` blocks, pe_mujoco.theory.team) as a PNG; returns the path."""
    from pe_mujoco.theory.summary import bound_curves

    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    n = scenario.n_pursuers
    with rc_context(_STYLE):
        fig = Figure(figsize=(10.0, 4.4))
        FigureCanvasAgg(fig)
        ax_p, ax_r = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.25]})
        t_end = max(float(tr.t[-1]) for tr in trajectories.values())
        for model, tr in trajectories.items():
            ls = MODEL_DASH.get(model, ":")
            for i in range(n):
                p = tr.pair(i)
                c = PURSUER_COLORS[i % len(PURSUER_COLORS)]
                lab = f"P{i + 1}" if model == next(iter(trajectories)) else None
                ax_p.plot(p.pursuer_pose[:, 0], p.pursuer_pose[:, 1], ls, color=c, lw=1.2,
                          label=lab)  # fmt: skip
                ax_p.plot(*p.pursuer_pose[0, :2], "^", color=c, ms=6)
                ax_r.plot(p.t, p.rho, ls, color=c, lw=1.2,
                          label=f"rho_{i + 1} ({model})")  # fmt: skip
            ax_p.plot(tr.evader_pose[:, 0], tr.evader_pose[:, 1], ls, color="k", lw=1.2,
                      label="evader" if model == next(iter(trajectories)) else None)  # fmt: skip
            ax_p.plot(*tr.evader_pose[0, :2], "^", color="k", ms=6)
            marker, what = EVENT_MARKERS.get(tr.status, ("s", tr.status))
            ax_p.plot(*tr.evader_pose[-1, :2], marker, color="k", ms=8, mfc="none",
                      label=f"{what} ({model})")  # fmt: skip
        tt = np.linspace(0.0, t_end, 1001)
        team_bound = None
        for i, pr in enumerate(scenario.pairs()):
            c = PURSUER_COLORS[i % len(PURSUER_COLORS)]
            curves = bound_curves(pr, tt)
            if "rho_bar" in curves:
                ax_r.plot(*curves["rho_bar"], ":", color=c, lw=1.0)
        first = next(iter(summaries.values()), {})
        block: dict[str, Any] = (first or {}).get("team") or {}
        tg = block.get("team_guarantee")
        for p in block.get("pairs", []):
            if p.get("T2_s") is not None and p["T2_s"] <= 1.5 * t_end:
                c = PURSUER_COLORS[(p["pursuer"] - 1) % len(PURSUER_COLORS)]
                ax_r.plot([p["T2_s"]], [0.0], "|", color=c, ms=14, mew=2)
        if tg and tg.get("bound_s") is not None:
            team_bound = tg["bound_s"]
            ax_r.axvline(team_bound, color="0.3", lw=1.0, ls="-.",
                         label=f"team bound min T2_i = {team_bound:.2f} s")  # fmt: skip
        if scenario.role == "evasion":
            ax_r.axhline(scenario.rho_min, color="tab:purple", lw=1.0, ls="--",
                         label=f"rho_min = {scenario.rho_min:g} m")  # fmt: skip
        ax_p.set_aspect("equal", adjustable="datalim")
        ax_p.set_xlabel("x (m)")
        ax_p.set_ylabel("y (m)")
        ax_p.set_title(f"{scenario.name}: {n} pursuers, rule {scenario.team.evader_rule}")
        ax_p.legend(loc="best", fontsize=7)
        ax_r.set_xlabel("t (s)")
        ax_r.set_ylabel("range rho_i (m); dotted: rho_bar_i(t)")
        ax_r.set_xlim(0.0, t_end * 1.02 if team_bound is None else max(t_end, team_bound) * 1.05)
        ax_r.set_ylim(bottom=0.0)
        ax_r.set_title(_title(summaries))
        ax_r.legend(loc="upper right", fontsize=6.5, ncol=2)
        fig.tight_layout()
        fig.savefig(out, dpi=DPI)
    return out


def _title(summaries: Mapping[str, dict]) -> str:
    parts = []
    for model, s in summaries.items():
        block = (s or {}).get("team") or {}
        if "team_guarantee" in block:
            v = block["team_guarantee"]["verdict"]
            res = {True: "held", False: "BROKEN", None: "undecided"}[v["holds"]]
            if v.get("outcome") == "assumption_failed":
                res = "broken, assumption failed"
            parts.append(f"{model}: team bound {res}, by P{block.get('captured_by')}")
        elif "safety" in block:
            kept = "kept" if block["safety"]["kept"] else "NOT kept"
            parts.append(f"{model}: rho > rho_min {kept} (no theorem)")
    return "; ".join(parts)
