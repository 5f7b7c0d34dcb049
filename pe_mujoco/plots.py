"""Paper-style figures of a run (layout of Figures 2 and 3 of Wang & Krstić).

One row of four panels: the x-y paths (m), the range rho(t) (m) with the safety margin and
the theorems' bounds, and the angles delta(t), gamma(t) (rad, continuous representatives).
Several trajectories of one scenario (e.g. the kinematic reference and the MuJoCo model)
overlay: the first solid, the next dashed, then dotted and dash-dotted.

Matplotlib is used through its Agg canvas directly (no pyplot), so importing this module
changes no global backend and figures are not kept alive by pyplot's registry.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, MultipleLocator

from pe_mujoco.trajectory import Trajectory

PURSUER_COLOR = "tab:blue"
EVADER_COLOR = "tab:red"
STATE_COLOR = "k"
#: Line styles of overlaid trajectories, in the order of the mapping's keys.
LINESTYLES = ("-", "--", ":", "-.")
#: A bound beyond this multiple of the data's peak is drawn off scale and named in the legend.
OFF_SCALE_FACTOR = 3.0
DPI = 120

_STYLE = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "mathtext.fontset": "cm",
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.3,
    "legend.framealpha": 0.85,
}


def _pi_label(x: float, _pos: int) -> str:
    """Tick label of x (rad) as a multiple of pi/8 in lowest terms."""
    n = round(8.0 * x / math.pi)
    if n == 0:
        return "0"
    g = math.gcd(abs(n), 8)
    num, den = n // g, 8 // g
    sign = "-" if num < 0 else ""
    coef = "" if abs(num) == 1 else str(abs(num))
    return rf"${sign}{coef}\pi$" if den == 1 else rf"${sign}{coef}\pi/{den}$"


def _angle_axis(ax: Axes, lo: float, hi: float) -> None:
    """Ticks at the finest of pi/8, pi/4, pi/2, pi, 2 pi, ... spanning [lo, hi] in <= 5 steps."""
    span = max(hi - lo, 1e-9)
    step = math.pi / 8.0
    while span / step > 5.0:
        step *= 2.0
    ax.yaxis.set_major_locator(MultipleLocator(step))
    ax.yaxis.set_major_formatter(FuncFormatter(_pi_label))


def _end_index(traj: Trajectory) -> int:
    """Index of the capture sample (first t >= capture_time) or of the last sample."""
    if traj.captured and traj.capture_time is not None:
        return int(min(np.searchsorted(traj.t, traj.capture_time), len(traj.t) - 1))
    return len(traj.t) - 1


def _plot_paths(ax: Axes, trajectories: Mapping[str, Trajectory]) -> None:
    for i, traj in enumerate(trajectories.values()):
        ls = LINESTYLES[i % len(LINESTYLES)]
        end = _end_index(traj)
        for pose, color in ((traj.pursuer_pose, PURSUER_COLOR), (traj.evader_pose, EVADER_COLOR)):
            pose = np.asarray(pose, dtype=float)
            ax.plot(pose[: end + 1, 0], pose[: end + 1, 1], ls=ls, color=color)
            ax.plot(pose[0, 0], pose[0, 1], "o", color=color, ms=4.5, zorder=4)
            ax.plot(pose[end, 0], pose[end, 1], "o", mfc="none", mec=color, ms=8, mew=1.3, zorder=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(r"$x$ (m)")
    ax.set_ylabel(r"$y$ (m)")
    handles = [
        Line2D([], [], color=PURSUER_COLOR, label="pursuer"),
        Line2D([], [], color=EVADER_COLOR, label="evader"),
        Line2D([], [], ls="none", marker="o", color="0.3", ms=4.5, label="start"),
        Line2D(
            [],
            [],
            ls="none",
            marker="o",
            mfc="none",
            mec="0.3",
            ms=8,
            label=_end_label(trajectories),
        ),
    ]
    ax.legend(handles=handles, loc="best")


def _end_label(trajectories: Mapping[str, Trajectory]) -> str:
    captured = [t.captured for t in trajectories.values()]
    if all(captured):
        return "capture"
    return "capture / end" if any(captured) else "end"


def _series(traj: Trajectory, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) up to the capture or final sample; angles unwrapped (rad)."""
    end = _end_index(traj) + 1
    y = np.asarray(getattr(traj, name), dtype=float)[:end]
    if name in ("delta", "gamma"):
        y = np.unwrap(y)
    return np.asarray(traj.t, dtype=float)[:end], y


def _plot_rho(ax: Axes, trajectories: Mapping[str, Trajectory], bounds: Mapping | None) -> None:
    peak = 0.0
    t_end = 0.0
    handles = []
    for i, (key, traj) in enumerate(trajectories.items()):
        t, rho = _series(traj, "rho")
        label = r"$\rho$" if len(trajectories) == 1 else rf"$\rho$, {key}"
        ls = LINESTYLES[i % len(LINESTYLES)]
        handles.extend(ax.plot(t, rho, ls=ls, color=STATE_COLOR, label=label))
        peak = max(peak, float(np.nanmax(rho)))
        t_end = max(t_end, float(t[-1]))
    ax.set_xlabel(r"$t$ (s)")
    ax.set_ylabel(r"$\rho$ (m)")
    bounds = bounds or {}
    top = peak

    def off_scale(label: str, value: float) -> str:
        return f"{label} (peak {value:.3g} m, off scale)"

    if "rho_min" in bounds:
        rmin = float(bounds["rho_min"])
        ax.axhline(rmin, ls="--", color="0.35", lw=1.0)
        handles.append(
            Line2D([], [], ls="--", color="0.35", lw=1.0, label=rf"$\rho_{{\min}}={rmin:g}$ m")
        )
    curves = (
        ("rho_bar", r"$\bar\rho(t)$ majorant", "tab:green", "-."),
        ("safety_lower", r"safety lower bound", "tab:purple", "-."),
    )
    for key, label, color, ls in curves:
        if key not in bounds or bounds[key] is None:
            continue
        tb, yb = (np.asarray(a, dtype=float) for a in bounds[key])
        ok = np.isfinite(yb) & (tb <= t_end)
        if not ok.any():
            continue
        ax.plot(tb[ok], yb[ok], ls=ls, color=color, lw=1.1)
        bmax = float(yb[ok].max())
        if bmax > OFF_SCALE_FACTOR * peak:
            label = off_scale(label, bmax)
        else:
            top = max(top, bmax)
        handles.append(Line2D([], [], ls=ls, color=color, lw=1.1, label=label))
    if bounds.get("max_range_bound") is not None and math.isfinite(bounds["max_range_bound"]):
        rb = float(bounds["max_range_bound"])
        label = r"max-range bound"
        ax.axhline(rb, ls=":", color="tab:orange", lw=1.3)
        if rb > OFF_SCALE_FACTOR * peak:
            label = off_scale(label, rb)
        else:
            top = max(top, rb)
        handles.append(Line2D([], [], ls=":", color="tab:orange", lw=1.3, label=label))
    ax.set_xlim(0.0, t_end)
    ax.set_ylim(0.0, 1.08 * top if top > 0 else 1.0)
    if len(handles) > 1:
        ax.legend(handles=handles, loc="best")


def _plot_angle(ax: Axes, trajectories: Mapping[str, Trajectory], name: str) -> None:
    lo, hi, t_end = math.inf, -math.inf, 0.0
    for i, traj in enumerate(trajectories.values()):
        t, y = _series(traj, name)
        ax.plot(t, y, ls=LINESTYLES[i % len(LINESTYLES)], color=STATE_COLOR)
        lo, hi = min(lo, float(np.nanmin(y))), max(hi, float(np.nanmax(y)))
        t_end = max(t_end, float(t[-1]))
    ax.axhline(0.0, color="0.5", lw=0.6)
    if name == "gamma" and any(t.role == "evasion" for t in trajectories.values()):
        ax.axhline(math.pi, color="0.5", lw=0.6)  # spinaway: gamma -> pi
        hi = max(hi, math.pi)
    ax.set_xlim(0.0, t_end)
    _angle_axis(ax, lo, hi)
    ax.set_xlabel(r"$t$ (s)")
    ax.set_ylabel(rf"$\{name}$ (rad)")


def make_run_figure(
    trajectories: Mapping[str, Trajectory], bounds: Mapping | None = None, title: str = ""
) -> Figure:
    """The four-panel figure (x-y, rho, delta, gamma) of :func:`plot_run`, not saved.

    ``bounds`` may hold ``"rho_min"`` (m), ``"rho_bar"`` and ``"safety_lower"`` as
    ``(t s, values m)`` pairs (NaN where unavailable), and ``"max_range_bound"`` (m).
    """
    if not trajectories:
        raise ValueError("trajectories must hold at least one Trajectory")
    with rc_context(_STYLE):
        fig = Figure(figsize=(15.0, 3.5), layout="constrained")
        FigureCanvasAgg(fig)
        ax_xy, ax_rho, ax_delta, ax_gamma = fig.subplots(
            1, 4, gridspec_kw={"width_ratios": [1.15, 1.0, 1.0, 1.0]}
        )
        _plot_paths(ax_xy, trajectories)
        _plot_rho(ax_rho, trajectories, bounds)
        _plot_angle(ax_delta, trajectories, "delta")
        _plot_angle(ax_gamma, trajectories, "gamma")
        if title:
            fig.suptitle(title)
    return fig


def plot_run(
    trajectories: Mapping[str, Trajectory],
    bounds: Mapping | None,
    out_path: str | Path,
    title: str = "",
) -> Path:
    """Save the paper-style four-panel figure of one or several trajectories as a PNG.

    Panels: x-y paths (pursuer blue, evader red; dots at the starts, circles at capture or
    final positions; equal aspect), rho(t) (m) with ``bounds`` (see
    :func:`make_run_figure`), delta(t) and gamma(t) (rad, unwrapped). Keys of
    ``trajectories`` label the overlaid runs (first solid, next dashed). Returns the path.
    """
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = make_run_figure(trajectories, bounds, title)
    with rc_context(_STYLE):
        fig.savefig(out, dpi=DPI)
    return out
