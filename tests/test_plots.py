"""Paper-style run figure (pe_mujoco/outputs/plots.py) on small synthetic trajectories."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.angles import polar_errors_wrapped
from pe_mujoco.outputs.plots import make_run_figure, plot_run
from pe_mujoco.spec.trajectory import Trajectory


def _synthetic(role: str = "pursuit", n: int = 400, wobble: float = 0.0) -> Trajectory:
    """Pursuer on a spiral onto an evader moving on a circle; polar errors from eq. (2)."""
    t = np.linspace(0.0, 20.0, n)
    th_e = 0.1 * t
    evader = np.stack([10.0 + 5.0 * np.sin(th_e), -5.0 * np.cos(th_e) + 5.0, th_e], axis=1)
    shrink = (1.0 - 0.97 * t / t[-1])[:, None]  # ends 0.3 m short of the evader
    offset = np.stack([-10.0 * np.cos(0.3 * t), 10.0 * np.sin(0.3 * t) + wobble], axis=1)
    xy = evader[:, :2] + shrink * offset
    heading = np.unwrap(np.arctan2(*np.gradient(xy, t, axis=0).T[::-1]))
    pursuer = np.column_stack([xy, heading])
    rho, delta, gamma = polar_errors_wrapped(pursuer, evader)
    cmd = np.column_stack([np.ones(n), np.gradient(heading, t)])
    return Trajectory(
        t=t,
        pursuer_pose=pursuer,
        evader_pose=evader,
        rho=rho,
        delta=np.unwrap(delta),
        gamma=np.unwrap(gamma),
        cmd_pursuer=cmd,
        cmd_evader=np.column_stack([np.full(n, 0.5), np.full(n, 0.1)]),
        reorientation_error=np.unwrap(gamma),
        role=role,
        captured=role == "pursuit",
        capture_time=float(t[-1]) if role == "pursuit" else None,
    )


def _bounds(traj: Trajectory) -> dict:
    t = traj.t
    return {
        "rho_min": 1.0,
        "rho_bar": (t, traj.rho[0] + 3.4 * np.minimum(t, 2.0) - 0.1 * np.maximum(t - 2.0, 0)),
        "max_range_bound": 500.0,  # off scale: written in the panel, not drawn
        "safety_lower": (t, np.where(t < 5.0, np.nan, 1.0 + 0.05 * t)),
    }


def test_plot_run_writes_png(tmp_path: Path) -> None:
    traj = _synthetic()
    out = plot_run({"kinematic": traj}, _bounds(traj), tmp_path / "sub" / "run.png", "Case 1")
    assert out == tmp_path / "sub" / "run.png"
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 20_000
    width, height = (int.from_bytes(data[i : i + 4], "big") for i in (16, 20))
    assert width > 3 * height  # one row of panels


def _legend(ax) -> list[str]:
    leg = ax.get_legend()
    return [] if leg is None else [t.get_text() for t in leg.get_texts()]


def test_figure_panels_styles_and_difference_row() -> None:
    runs = {"kinematic": _synthetic(), "mujoco": _synthetic(wobble=0.3)}
    fig = make_run_figure(runs, _bounds(runs["kinematic"]))
    axes = fig.axes
    assert len(axes) == 8  # paper row + difference row
    ax_xy, ax_rho, ax_delta, ax_gamma = axes[:4]
    assert ax_xy.get_aspect() == 1.0
    assert ax_rho.get_ylabel() == r"$\rho$ (m)"
    assert ax_gamma.get_xlabel() == r"$t$ (s)"
    # colour by model, line style by robot: four distinct (colour, style) pairs in x-y
    lines = [ln for ln in ax_xy.get_lines() if len(ln.get_xdata()) > 2]
    looks = {(ln.get_color(), ln.get_linestyle(), ln.get_linewidth()) for ln in lines}
    assert len(looks) == 4
    assert _legend(ax_xy)[:4] == [
        "pursuer, kinematic",
        "evader, kinematic",
        "pursuer, MuJoCo",
        "evader, MuJoCo",
    ]
    assert "capture" in _legend(ax_xy) and "start" in _legend(ax_xy)
    labels = _legend(ax_rho)
    assert any("kinematic" in s for s in labels) and any("MuJoCo" in s for s in labels)
    # an off-scale bound is written in the panel, never a legend entry for an undrawn line
    assert not any("off scale" in s or "max-range" in s for s in labels)
    assert "max-range bound 500 m" in ax_rho.get_title() and "off scale" in ax_rho.get_title()
    assert ax_rho.get_ylim()[1] < 100.0
    # difference row: the wobble of 0.3 m shows as the pursuer path distance
    ax_path = axes[4]
    assert ax_path.get_ylabel() == "path distance (m)"
    pursuer = [s for s in _legend(ax_path) if s.startswith("pursuer")]
    assert len(pursuer) == 1 and float(pursuer[0].split("max ")[1].split(" m")[0]) > 0.1
    assert all("MuJoCo" in s for ax in axes[5:8] for s in _legend(ax))


def test_single_run_has_no_difference_row_and_no_phantom_entries() -> None:
    traj = _synthetic()
    fig = make_run_figure({"kinematic": traj}, {"rho_min": None})
    assert len(fig.axes) == 4
    assert _legend(fig.axes[1]) == [r"$\rho$"]
    assert "MuJoCo" not in " ".join(_legend(fig.axes[0]))


def test_bound_times_and_majorant_over_the_whole_axis() -> None:
    """T1/T2 marked, rho_bar(t) drawn up to the longest run (here the MuJoCo one)."""
    from pe_mujoco.engines.kinematic import simulate
    from pe_mujoco.outputs.plots import figure_bounds
    from pe_mujoco.spec.scenarios import get_scenario

    s = get_scenario("pursuit-case1", {"law.k": 30.0, "capture_radius": 0.1})
    kin = simulate(s)
    longer = simulate(get_scenario("pursuit-case1", {"law.k": 30.0, "capture_radius": 0.05}))
    b = figure_bounds(s, {"kinematic": kin, "mujoco": longer})
    assert b["conditions_hold"] and b["T2"] > b["T1"] > 0
    fig = make_run_figure({"kinematic": kin, "mujoco": longer}, b)
    ax_rho = fig.axes[1]
    bar = [ln for ln in ax_rho.get_lines() if ln.get_label().startswith(r"$\bar\rho")]
    assert len(bar) == 1
    assert bar[0].get_xdata()[-1] == pytest.approx(longer.capture_time, abs=0.02)
    # T2 (~156 s) is far beyond the capture: written at the edge, T1 drawn as a line
    texts = " ".join(t.get_text() for t in ax_rho.texts)
    assert "$T_2$ = 155.6 s" in texts and "$T_1$" in texts
    assert "hold" in fig.get_suptitle()


def test_breach_is_labelled_and_a_spinning_angle_is_wrapped() -> None:
    traj = _synthetic("evasion")
    traj.status, traj.safety_violated, traj.breach_time = "safety_breach", True, 20.0
    traj.delta = np.linspace(0.0, -9.0 * np.pi, len(traj.t))
    fig = make_run_figure({"kinematic": traj}, {"rho_min": 1.0})
    assert "safety breach" in _legend(fig.axes[0])
    ax_delta = fig.axes[2]
    lo, hi = ax_delta.get_ylim()
    assert -3.5 < lo and hi < 3.5  # wrapped to (-pi, pi], not squashed onto [-9 pi, 0]
    assert "wrapped" in ax_delta.get_title()
    twin = [ax for ax in fig.axes if ax is not ax_delta and ax.bbox.bounds == ax_delta.bbox.bounds]
    assert twin and twin[0].get_ylim()[0] <= -4.0  # turns n down to -4.5


def test_bound_note_names_the_failing_condition() -> None:
    from pe_mujoco.engines.kinematic import simulate
    from pe_mujoco.outputs.plots import figure_bounds
    from pe_mujoco.spec.scenarios import get_scenario

    s = get_scenario("pursuit-case1", {"t_final": 2.0})
    b = figure_bounds(s, {"kinematic": simulate(s)})
    assert b["conditions_hold"] is False and b["T2"] is None
    fig = make_run_figure({"kinematic": simulate(s)}, b)
    assert "k > c0*omega_M/eta" in fig.get_suptitle() and "T2" in fig.get_suptitle()


def test_evasion_without_bounds(tmp_path: Path) -> None:
    out = plot_run({"mujoco": _synthetic("evasion")}, None, tmp_path / "e.png")
    assert out.stat().st_size > 20_000


def test_empty_input_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="trajectories"):
        plot_run({}, None, tmp_path / "x.png")
