"""Paper-style run figure (pe_mujoco/plots.py) on small synthetic trajectories."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.angles import polar_errors_wrapped
from pe_mujoco.plots import make_run_figure, plot_run
from pe_mujoco.trajectory import Trajectory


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
        "max_range_bound": 500.0,  # off scale: named in the legend, not drawn to scale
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


def test_figure_has_four_panels_and_overlays() -> None:
    runs = {"kinematic": _synthetic(), "mujoco": _synthetic(wobble=0.3)}
    fig = make_run_figure(runs, _bounds(runs["kinematic"]))
    axes = fig.axes
    assert len(axes) == 4
    ax_xy, ax_rho, ax_delta, ax_gamma = axes
    assert ax_xy.get_aspect() == 1.0
    assert ax_rho.get_ylabel() == r"$\rho$ (m)"
    assert ax_gamma.get_xlabel() == r"$t$ (s)"
    styles = [ln.get_linestyle() for ln in ax_delta.get_lines() if len(ln.get_xdata()) > 2]
    assert styles == ["-", "--"]
    labels = [text.get_text() for text in ax_rho.get_legend().get_texts()]
    assert any("kinematic" in s for s in labels) and any("mujoco" in s for s in labels)
    assert any("off scale" in s for s in labels)
    # The off-scale bound does not squash rho: the axis stays near the data's range.
    assert ax_rho.get_ylim()[1] < 100.0


def test_evasion_without_bounds(tmp_path: Path) -> None:
    out = plot_run({"mujoco": _synthetic("evasion")}, None, tmp_path / "e.png")
    assert out.stat().st_size > 20_000


def test_empty_input_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="trajectories"):
        plot_run({}, None, tmp_path / "x.png")
