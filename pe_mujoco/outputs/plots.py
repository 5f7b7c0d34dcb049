"""Paper-style figures of a run (layout of Figures 2 and 3 of Wang & Krstić).

Top row, four panels: the x-y paths (m), the range rho(t) (m) with rho_min and the theorem's
bounds, and the angles delta(t), gamma(t) (rad, continuous representatives). When a MuJoCo
run and its kinematic reference are both given, a second row shows their differences at
equal times (MuJoCo - kinematic): the distance between the two pursuer paths and between the
two evader paths (m), Delta rho (m), Delta delta and Delta gamma (rad).

How each line is identified (on screen and in grey-scale print):
    model   colour and width: the kinematic reference a wide light-grey band (opaque, so
            that where the models coincide the thin vermilion MuJoCo line drawn over it
            stays vermilion inside a grey band, not one brown line), other keys: further
            colours, thin.
    robot   line style in the x-y and path-difference panels: pursuer solid, evader dashed.
    events  markers at the end of each run: capture (open circle), chassis contact (X),
            safety breach (star), time limit (open square); dots at the starts.
Legends list only what is drawn; those of the x-y and range panels sit below their panel,
so that they hide no marker or line end (the evader's end in evasion-case1). A bound too
large for the axis is not drawn: its value is written in the panel ("off scale"), as are
the theorem's failing conditions (then no bound is a guarantee and T2 is not defined).

The drawing of bounds and guarantee marks lives in separate helpers (``_draw_range_bounds``,
``_mark_bound_times``, ``_bound_note``) so that verdict marks can be added there.

Matplotlib is used through its Agg canvas directly (no pyplot), so importing this module
changes no global backend and figures are not kept alive by pyplot's registry.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import rc_context
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, MultipleLocator

from pe_mujoco.spec.trajectory import Trajectory

#: A bound beyond this multiple of the data's peak is not drawn; its value is written instead.
OFF_SCALE_FACTOR = 3.0
#: An angle whose range spans more than this (rad) is drawn wrapped to (-pi, pi], with its
#: number of turns on a second axis, so that a spin (delta -> -9 pi) does not squash the panel.
ANGLE_SPAN_MAX = 4.0 * math.pi
#: A bound time (T1, T2) later than this multiple of the last sample extends no axis.
TIME_EXTEND_FACTOR = 1.3
DPI = 120

ROBOT_LINESTYLE = {"pursuer": "-", "evader": "--"}
BOUND_COLOR = {"rho_bar": "tab:green", "safety_lower": "tab:purple", "max_range": "tab:orange"}


@dataclass(frozen=True)
class ModelStyle:
    """Line look of one model's trajectory."""

    color: str
    lw: float
    alpha: float
    label: str
    zorder: float


MODEL_STYLES = {
    "kinematic": ModelStyle("0.72", 4.0, 1.0, "kinematic", 2.0),
    "mujoco": ModelStyle("#D55E00", 1.2, 1.0, "MuJoCo", 3.0),
}
_EXTRA_COLORS = ("#0072B2", "#009E73", "#CC79A7", "#E69F00")

#: Event marker (matplotlib marker, label) by trajectory status.
EVENT_MARKERS = {
    "captured": ("o", "capture"),
    "contact": ("X", "chassis contact"),
    "safety_breach": ("*", "safety breach"),
    "time_limit": ("s", "end (time limit)"),
}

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


def _legend_below(ax: Axes, **kw: Any) -> None:
    """The panel's legend under its x axis, in two columns: it covers no data."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, **kw)


def model_style(key: str, index: int = 0) -> ModelStyle:
    """The :class:`ModelStyle` of a trajectory key ("kinematic", "mujoco", or another)."""
    if key in MODEL_STYLES:
        return MODEL_STYLES[key]
    return ModelStyle(_EXTRA_COLORS[index % len(_EXTRA_COLORS)], 1.2, 1.0, key, 3.0)


def _line_kw(style: ModelStyle, **kw: Any) -> dict[str, Any]:
    return {"color": style.color, "lw": style.lw, "alpha": style.alpha, "zorder": style.zorder,
            "solid_capstyle": "butt", **kw}  # fmt: skip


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


def _series(traj: Trajectory, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) up to the capture or final sample; angles unwrapped (rad)."""
    end = _end_index(traj) + 1
    y = np.asarray(getattr(traj, name), dtype=float)[:end]
    if name in ("delta", "gamma"):
        y = np.unwrap(y)
    return np.asarray(traj.t, dtype=float)[:end], y


def _event(traj: Trajectory) -> tuple[str, str]:
    """(marker, label) of how the run ended."""
    status = traj.status if traj.status in EVENT_MARKERS else "time_limit"
    if traj.captured and status == "time_limit":
        status = "captured"
    return EVENT_MARKERS[status]


def _t_end(trajectories: Mapping[str, Trajectory]) -> float:
    return max(float(_series(tr, "rho")[0][-1]) for tr in trajectories.values())


# --- top row ------------------------------------------------------------------------------
def _plot_paths(ax: Axes, trajectories: Mapping[str, Trajectory]) -> None:
    events: dict[str, str] = {}
    for i, (key, traj) in enumerate(trajectories.items()):
        st = model_style(key, i)
        end = _end_index(traj)
        marker, label = _event(traj)
        events[label] = marker
        for robot, pose in (("pursuer", traj.pursuer_pose), ("evader", traj.evader_pose)):
            pose = np.asarray(pose, dtype=float)
            ax.plot(pose[: end + 1, 0], pose[: end + 1, 1], **_line_kw(st),
                    ls=ROBOT_LINESTYLE[robot], label=f"{robot}, {st.label}")  # fmt: skip
            ax.plot(pose[0, 0], pose[0, 1], "o", color=st.color, ms=4.5, zorder=5)
            if i == 0:  # name each robot at its start: robots are told apart by style only
                ax.annotate(robot, (pose[0, 0], pose[0, 1]), xytext=(4, -10),
                            textcoords="offset points", fontsize=7, color="0.2")  # fmt: skip
            ax.plot(pose[end, 0], pose[end, 1], marker, mfc="none", mec=st.color,
                    ms=8, mew=1.3, zorder=5)  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(r"$x$ (m)")
    ax.set_ylabel(r"$y$ (m)")
    handles, _ = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], ls="none", marker="o", color="0.3", ms=4.5, label="start"))
    for label, marker in events.items():
        handles.append(Line2D([], [], ls="none", marker=marker, mfc="none", mec="0.3", ms=8,
                              label=label))  # fmt: skip
    _legend_below(ax, handles=handles)


def _plot_rho(ax: Axes, trajectories: Mapping[str, Trajectory], bounds: Mapping) -> None:
    peak = 0.0
    for i, (key, traj) in enumerate(trajectories.items()):
        st = model_style(key, i)
        t, rho = _series(traj, "rho")
        label = r"$\rho$" if len(trajectories) == 1 else rf"$\rho$, {st.label}"
        ax.plot(t, rho, **_line_kw(st), label=label)
        marker, _ = _event(traj)
        # not clipped: an end at the panel's edge (t_final) stays a whole marker
        ax.plot(t[-1], rho[-1], marker, mfc="none", mec=st.color, ms=8, mew=1.3, zorder=5,
                clip_on=False)  # fmt: skip
        peak = max(peak, float(np.nanmax(rho)))
    t_end = _t_end(trajectories)
    ax.set_xlabel(r"$t$ (s)")
    ax.set_ylabel(r"$\rho$ (m)")
    top = _draw_range_bounds(ax, bounds, t_end, peak)
    ax.set_xlim(0.0, t_end)
    ax.set_ylim(0.0, 1.08 * top if top > 0 else 1.0)
    _legend_below(ax)


def _draw_range_bounds(ax: Axes, bounds: Mapping, t_end: float, peak: float) -> float:
    """Draw rho_min, rho_bar(t), the safety lower bound rho_lower(t) and the max-range bound
    on the rho panel; a bound beyond OFF_SCALE_FACTOR * peak is written, not drawn. Returns
    the top of the data and drawn bounds (m)."""
    top = peak
    notes = []
    formula_only = bounds.get("conditions_hold") is False
    suffix = " (formula; conditions fail)" if formula_only else ""
    if bounds.get("rho_min") is not None:
        rmin = float(bounds["rho_min"])
        ax.axhline(rmin, ls="--", color="0.35", lw=1.0, label=rf"$\rho_{{\min}}={rmin:g}$ m")
    curves = (
        ("rho_bar", r"$\bar\rho(t)$ majorant", "-."),
        ("safety_lower", r"$\underline{\rho}(t)$ safety bound", "-."),
    )
    for key, label, ls in curves:
        if bounds.get(key) is None:
            continue
        tb, yb = (np.asarray(a, dtype=float) for a in bounds[key])
        ok = np.isfinite(yb) & (tb <= t_end)
        if not ok.any():
            continue
        bmax = float(yb[ok].max())
        if bmax > OFF_SCALE_FACTOR * max(peak, 1e-9):
            notes.append(f"{label} up to {bmax:.3g} m{suffix}, off scale")
            continue
        ax.plot(tb[ok], yb[ok], ls=ls, color=BOUND_COLOR[key], lw=1.1, label=label + suffix)
        top = max(top, bmax)
    rb = bounds.get("max_range_bound")
    if rb is not None and math.isfinite(rb):
        rb = float(rb)
        if rb > OFF_SCALE_FACTOR * max(peak, 1e-9):
            notes.append(f"max-range bound {rb:.3g} m{suffix}, off scale")
        else:
            ax.axhline(rb, ls=":", color=BOUND_COLOR["max_range"], lw=1.3,
                       label="max-range bound" + suffix)  # fmt: skip
            top = max(top, rb)
    if notes:  # written, not drawn: no legend entry for a line that is not there
        ax.set_title("; ".join(notes), fontsize=7.5)
    return top


def _mark_bound_times(axes: list[Axes], bounds: Mapping, t_end: float) -> float:
    """Vertical marks at T1 and T2 (s) on the time panels, where they are defined; a time
    beyond TIME_EXTEND_FACTOR * t_end is written at the right edge instead. Returns the time
    axis' end (s)."""
    right = t_end
    marks = [(name, float(bounds[name])) for name in ("T1", "T2")
             if bounds.get(name) is not None and math.isfinite(bounds[name])]  # fmt: skip
    for _, value in marks:
        if value <= TIME_EXTEND_FACTOR * t_end:
            right = max(right, value)
    for ax in axes:
        for name, value in marks:
            if value <= right:
                ax.axvline(value, color="tab:green", lw=0.9, ls=(0, (4, 2)), zorder=1)
                ax.annotate(rf"${name[0]}_{name[1]}$", (value, 1.0),
                            xycoords=("data", "axes fraction"), xytext=(2, -2),
                            textcoords="offset points", fontsize=7, color="tab:green",
                            va="top")  # fmt: skip
            else:
                ax.annotate(rf"${name[0]}_{name[1]}$ = {value:.4g} s $\rightarrow$", (1.0, 1.0),
                            xycoords="axes fraction", xytext=(-2, -2), textcoords="offset points",
                            fontsize=7, color="tab:green", ha="right", va="top")  # fmt: skip
        ax.set_xlim(0.0, right)
    return right


def _bound_note(bounds: Mapping) -> str | None:
    """One line on the theorem's conditions: which fail (no guarantee, T2 undefined)."""
    theorem = bounds.get("theorem")
    if theorem is None:
        return None
    failed = list(bounds.get("failed_conditions") or ())
    if not failed:
        return f"{theorem}: sufficient conditions hold, bounds are guarantees"
    what = "T1, T2 and rho_bar(t) undefined" if "pursuit" in theorem else "rho_lower(t) undefined"
    return f"{theorem}: fails {'; '.join(failed)}: no guarantee ({what})"


def _mark_violations(
    ax: Axes, trajectories: Mapping[str, Trajectory], verdicts: Mapping | None
) -> None:
    """Each guarantee's first violation as a marker on rho(t), per run (``verdicts``:
    {model: summary.json's guarantees block}): filled red for a broken guarantee, grey for
    an exceeded comparison (the theorem does not apply)."""
    shapes = ("X", "P", "D", "v", "^", "s")
    for key, block in (verdicts or {}).items():
        traj = trajectories.get(key)
        if traj is None or not block:
            continue
        for j, name in enumerate(block.get("broken", []) + block.get("exceeded", [])):
            v = block["verdicts"][name]
            tv = v.get("first_violation_time")
            if tv is None:
                continue
            guarantee = v["kind"] == "guarantee"
            what = _OUTCOME_WORDS.get(v.get("outcome"), "broken") if guarantee else "exceeded"
            ax.plot(tv, float(np.interp(tv, traj.t, traj.rho)), ls="none",
                    marker=shapes[j % len(shapes)], color="tab:red" if guarantee else "0.6",
                    mec="k", mew=0.6, ms=7, zorder=6,
                    label=f"{v['label']} {what} ({key})")  # fmt: skip


#: How a broken guarantee's mark is labelled, by its outcome (summary.json's guarantees).
_OUTCOME_WORDS = {"assumption_failed": "broken (assumption failed)",
                  "counterexample": "broken: COUNTEREXAMPLE"}  # fmt: skip


def _verdict_note(bounds: Mapping, verdicts: Mapping | None) -> str | None:
    """The conditions hold on the gains but a run breaks a hypothesis: say so."""
    if not verdicts or not bounds.get("conditions_hold"):
        return None
    bad = {m: b for m, b in verdicts.items() if b and b.get("applies") is False}
    if not bad:
        return None
    names = sorted({n for b in bad.values() for n, h in b["hypotheses"].items() if not h["holds"]})
    return (f"{bounds.get('theorem')}: the run ({', '.join(bad)}) breaks "
            f"{', '.join(names)}: no guarantee")  # fmt: skip


def _wrap(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(y wrapped to (-pi, pi] with NaN at the jumps, turns n with y = wrapped + 2 pi n)."""
    turns = np.round(y / (2.0 * math.pi))
    w = y - 2.0 * math.pi * turns
    jump = np.flatnonzero(np.diff(turns) != 0)
    return np.insert(w, jump + 1, np.nan), np.insert(turns, jump + 1, np.nan)


def _plot_angle(ax: Axes, trajectories: Mapping[str, Trajectory], name: str) -> None:
    series = {key: _series(tr, name) for key, tr in trajectories.items()}
    lo = min(float(np.nanmin(y)) for _, y in series.values())
    hi = max(float(np.nanmax(y)) for _, y in series.values())
    wrapped = hi - lo > ANGLE_SPAN_MAX
    twin = ax.twinx() if wrapped else None
    for i, (key, (t, y)) in enumerate(series.items()):
        st = model_style(key, i)
        if wrapped:
            w, turns = _wrap(y)
            tt = np.insert(t, np.flatnonzero(np.diff(np.round(y / (2 * math.pi))) != 0) + 1,
                           np.nan)  # fmt: skip
            ax.plot(tt, w, **_line_kw(st))
            twin.plot(tt, turns, color=st.color, lw=0.8, ls=":", alpha=0.9)
        else:
            ax.plot(t, y, **_line_kw(st))
    ax.axhline(0.0, color="0.5", lw=0.6)
    evasion = any(t.role == "evasion" for t in trajectories.values())
    sym = rf"\{name}"
    if wrapped:
        lo, hi = -math.pi, math.pi
        ax.set_ylim(-1.05 * math.pi, 1.05 * math.pi)
        twin.set_ylabel(rf"turns $n$ (dotted): ${sym} = {sym}_w + 2\pi n$", fontsize=7)
        twin.grid(False)
        twin.yaxis.get_major_locator().set_params(integer=True)
        ax.set_title(rf"${sym}$ spans {lo_hi_text(series)}: drawn wrapped", fontsize=7.5)
        ax.set_ylabel(rf"${sym}_w$ (rad), wrapped")
    else:
        if name == "gamma" and evasion:
            ax.axhline(math.pi, color="0.5", lw=0.6)  # spinaway: gamma -> pi
            hi = max(hi, math.pi)
        ax.set_ylabel(rf"${sym}$ (rad)")
    ax.set_xlim(0.0, _t_end(trajectories))
    _angle_axis(ax, lo, hi)
    ax.set_xlabel(r"$t$ (s)")


def lo_hi_text(series: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> str:
    """'[-9.0pi, 0.3pi]': the range of the series in multiples of pi."""
    lo = min(float(np.nanmin(y)) for _, y in series.values()) / math.pi
    hi = max(float(np.nanmax(y)) for _, y in series.values()) / math.pi
    return rf"[{lo:.1f}$\pi$, {hi:.1f}$\pi$]"


# --- bottom row: MuJoCo - kinematic -------------------------------------------------------
def difference_pairs(trajectories: Mapping[str, Trajectory]) -> list[tuple[str, str]]:
    """(reference, other) key pairs drawn in the difference row: each non-reference run
    against the kinematic one (else against the first)."""
    keys = list(trajectories)
    if len(keys) < 2:
        return []
    ref = "kinematic" if "kinematic" in trajectories else keys[0]
    return [(ref, k) for k in keys if k != ref]


def _common(ref: Trajectory, other: Trajectory) -> np.ndarray:
    """The other's sample times within both runs' spans (s)."""
    end = min(float(_series(ref, "rho")[0][-1]), float(_series(other, "rho")[0][-1]))
    t = np.asarray(other.t, dtype=float)
    return t[t <= end + 1e-12]


def _plot_differences(
    axes: list[Axes], trajectories: Mapping[str, Trajectory], t_right: float
) -> None:
    ax_path, ax_rho, ax_delta, ax_gamma = axes
    keys = list(trajectories)
    for ref_key, key in difference_pairs(trajectories):
        ref, other = trajectories[ref_key], trajectories[key]
        st = model_style(key, keys.index(key))
        t = _common(ref, other)
        lbl = f"{st.label} $-$ {model_style(ref_key).label}"
        for robot, name in (("pursuer", "pursuer_pose"), ("evader", "evader_pose")):
            d = np.hypot(*(other.at(t, name)[:, :2] - ref.at(t, name)[:, :2]).T)
            ax_path.plot(t, d, color=st.color, lw=1.1, ls=ROBOT_LINESTYLE[robot],
                         label=f"{robot}, max {d.max():.3g} m")  # fmt: skip
        for ax, name in ((ax_rho, "rho"), (ax_delta, "delta"), (ax_gamma, "gamma")):
            a, b = other.at(t, name), ref.at(t, name)
            if name != "rho":
                a, b = np.unwrap(a), np.unwrap(b)
            d = a - b
            sym = {"rho": r"\rho", "delta": r"\delta", "gamma": r"\gamma"}[name]
            unit = "m" if name == "rho" else "rad"
            ax.plot(t, d, color=st.color, lw=1.1,
                    label=rf"{lbl}, max $|\Delta{sym}|$ {np.abs(d).max():.3g} {unit}")  # fmt: skip
        for ax in axes:
            ax.axhline(0.0, color="0.5", lw=0.6)
    ax_path.set_ylabel("path distance (m)")
    ax_path.set_title("distance between the runs' robots at equal $t$", fontsize=8)
    ax_rho.set_ylabel(r"$\Delta\rho$ (m)")
    ax_delta.set_ylabel(r"$\Delta\delta$ (rad)")
    ax_gamma.set_ylabel(r"$\Delta\gamma$ (rad)")
    name = "MuJoCo $-$ kinematic" if "mujoco" in keys else "difference"
    for ax in (ax_rho, ax_delta, ax_gamma):
        ax.set_title(name + " at equal $t$", fontsize=8)
    for ax in axes:
        ax.set_xlim(0.0, t_right)
        ax.set_xlabel(r"$t$ (s)")
        ax.legend(loc="best")


#: The run figure's fixed layout (inches): width; margins left, right, above the top row
#: (the suptitle), below the bottom row (its x label, and with one row the legends under
#: the panels); the gap between columns (tick and axis labels) and between rows (the top
#: row's x labels and legends, the bottom row's titles). Fixed rather than matplotlib's
#: constrained layout, which measures every text on an extra pass before the drawing;
#: sized for the widest labels of the reproduce cases.
FIGURE_WIDTH_IN = 15.0
LAYOUT_IN = {"left": 0.62, "right": 0.12, "top": 0.5, "bottom": 0.45, "bottom_legend": 1.2,
             "col_gap": 0.85, "row_gap": 1.36}  # fmt: skip
WIDTH_RATIOS = (1.15, 1.0, 1.0, 1.0)


def _fixed_layout(rows: int) -> dict[str, Any]:
    """``gridspec_kw`` of the run figure with ``rows`` rows (1 or 2): LAYOUT_IN in figure
    fractions, the panels' widths in WIDTH_RATIOS."""
    L = LAYOUT_IN
    width, height = FIGURE_WIDTH_IN, 3.6 * rows + 0.3
    bottom = L["bottom"] if rows == 2 else L["bottom_legend"]
    axes_w = (width - L["left"] - L["right"] - 3 * L["col_gap"]) / 4  # mean panel width
    axes_h = (height - L["top"] - bottom - (rows - 1) * L["row_gap"]) / rows
    return {
        "width_ratios": list(WIDTH_RATIOS),
        "left": L["left"] / width,
        "right": 1.0 - L["right"] / width,
        "top": 1.0 - L["top"] / height,
        "bottom": bottom / height,
        "wspace": L["col_gap"] / axes_w,
        "hspace": L["row_gap"] / axes_h,
    }


def make_run_figure(
    trajectories: Mapping[str, Trajectory],
    bounds: Mapping | None = None,
    title: str = "",
    verdicts: Mapping | None = None,
) -> Figure:
    """The figure of :func:`plot_run`, not saved.

    ``bounds`` (see :func:`figure_bounds`) may hold ``"rho_min"`` (m), ``"rho_bar"`` and
    ``"safety_lower"`` as ``(t s, values m)`` pairs (NaN where unavailable),
    ``"max_range_bound"`` (m), ``"T1"``, ``"T2"`` (s), ``"theorem"`` (str),
    ``"conditions_hold"`` (bool) and ``"failed_conditions"`` (list of str). ``verdicts``
    ({model: guarantees block of summary.json}) marks each guarantee's first violation on
    rho(t) and names a hypothesis the run breaks.
    """
    if not trajectories:
        raise ValueError("trajectories must hold at least one Trajectory")
    bounds = bounds or {}
    pairs = difference_pairs(trajectories)
    with rc_context(_STYLE):
        rows = 2 if pairs else 1
        fig = Figure(figsize=(FIGURE_WIDTH_IN, 3.6 * rows + 0.3))
        FigureCanvasAgg(fig)
        grid = fig.subplots(rows, 4, gridspec_kw=_fixed_layout(rows), squeeze=False)
        ax_xy, ax_rho, ax_delta, ax_gamma = grid[0]
        _plot_paths(ax_xy, trajectories)
        _plot_rho(ax_rho, trajectories, bounds)
        if verdicts:
            _mark_violations(ax_rho, trajectories, verdicts)
            _legend_below(ax_rho)
        _plot_angle(ax_delta, trajectories, "delta")
        _plot_angle(ax_gamma, trajectories, "gamma")
        t_right = _mark_bound_times([ax_rho, ax_delta, ax_gamma], bounds, _t_end(trajectories))
        if pairs:
            _plot_differences(list(grid[1]), trajectories, t_right)
        note = _verdict_note(bounds, verdicts) or _bound_note(bounds)
        heading = " \u2014 ".join(x for x in (title, note) if x)
        if heading:
            fig.suptitle(heading, fontsize=9 if note else 10)
    return fig


def figure_bounds(scenario, trajectories: Mapping[str, Trajectory]) -> dict[str, Any]:
    """The ``bounds`` of :func:`make_run_figure` for a scenario: the curves of
    :func:`pe_mujoco.theory.summary.bound_curves` on a grid over the longest run (so rho_bar(t)
    spans the whole axis), T1 and T2 where defined, and the theorem's conditions."""
    from pe_mujoco.theory.summary import bound_curves, theorem_bounds

    t_end = max(float(tr.t[-1]) for tr in trajectories.values())
    t = np.linspace(0.0, t_end, 2001)
    out: dict[str, Any] = dict(bound_curves(scenario, t))
    b = theorem_bounds(scenario)
    if b is not None and scenario.role == "pursuit":
        out["T1"], out["T2"] = b.T1, b.T2
    report = scenario.conditions()
    if report is not None:
        out["theorem"] = report.theorem
        out["conditions_hold"] = bool(report.all_hold)
        out["failed_conditions"] = [c.name for c in report.violated()]
    return out


def plot_run(
    trajectories: Mapping[str, Trajectory],
    bounds: Mapping | None,
    out_path: str | Path,
    title: str = "",
    verdicts: Mapping | None = None,
) -> Path:
    """Save the paper-style figure of one or several trajectories as a PNG; returns the path.

    Keys of ``trajectories`` name the models ("kinematic", "mujoco"); see the module
    docstring for the panels and styles and :func:`make_run_figure` for ``bounds``.
    """
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = make_run_figure(trajectories, bounds, title, verdicts)
    with rc_context(_STYLE):
        fig.savefig(out, dpi=DPI)
    return out
