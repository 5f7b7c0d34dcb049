"""The run service: simulate one scenario in one or both models and write its files.

:func:`run_model` runs 'kinematic' or 'mujoco' and returns (Trajectory, summary dict);
:func:`run_to_dir` writes ``summary.json``, ``trajectory.npz`` (and ``comparison.json``,
figure, recording, video on request) under a folder. The command line (pe_mujoco.cli) and
the report (pe_mujoco.reproduce) both call it; it imports neither.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from pe_mujoco.config import effective_scenario
from pe_mujoco.errors import UserError
from pe_mujoco.scenarios import Scenario


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")


def _print_verdicts(model: str, summary: dict[str, Any]) -> None:
    """The run's guarantee verdicts: one line per broken guarantee (pe_mujoco.guarantees)."""
    from pe_mujoco.guarantees import verdict_lines
    from pe_mujoco.stl import stl_lines

    block = summary.get("guarantees") or {}
    for line in verdict_lines(model, block) + stl_lines(model, block.get("stl") or []):
        print(line)


def _print_hypotheses(name: str, results: dict[str, Any]) -> None:
    """One plain warning line when the theorem does not apply to the runs (all models)."""
    from pe_mujoco.guarantees import hypothesis_line

    blocks = {m: r.get("guarantees") for m, r in results.items() if m != "comparison"}
    line = hypothesis_line(name, blocks)
    if line is not None:
        print(line, file=sys.stderr)


def _mujoco_sim():
    try:
        from pe_mujoco import mujoco_sim
    except ImportError as e:  # pragma: no cover - depends on the install
        raise UserError(f"--model mujoco is unavailable: {e}") from None
    return mujoco_sim


def run_model(scenario: Scenario, model: str, seed: int = 0, progress: bool = False):
    """Simulate ``scenario`` in 'kinematic' or 'mujoco'; returns (Trajectory, summary dict).
    ``progress``: a MuJoCo run shows a progress bar with an ETA when stderr is a terminal."""
    from pe_mujoco.summary import summarize

    if model == "kinematic":
        from pe_mujoco.kinematic import simulate

        traj = simulate(scenario)
        return traj, summarize(scenario, traj, "kinematic")
    mujoco_sim = _mujoco_sim()
    scenario = effective_scenario(scenario)  # the same object when already in effect
    hooks = []
    if progress and sys.stderr.isatty():
        from pe_mujoco.progress import ProgressHook

        hooks.append(ProgressHook(f"{scenario.name} [mujoco]"))
    traj = mujoco_sim.simulate_mujoco(scenario, seed=seed, hooks=hooks)
    summary = summarize(scenario, traj, "mujoco")
    summary.update(mujoco_sim.physical_summary(traj))
    summary["warnings"] = traj.meta.get("warnings", {})
    return traj, summary


def run_to_dir(
    scenario: Scenario,
    model: str,
    out: Path,
    plot: bool = False,
    rrd: Path | None = None,
    video: Path | None = None,
    quiet: bool = False,
    video_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run one scenario and write summary.json, trajectory.npz (and comparison.json for
    ``both``) under ``out``. Returns {model: summary} (+ 'comparison').

    MuJoCo runs capture at max(capture_radius, mujoco.min_capture_radius); with ``both`` the
    kinematic reference uses that same radius so the two are compared like for like.
    """
    models = ("kinematic", "mujoco") if model == "both" else (model,)
    if model != "kinematic":
        scenario = effective_scenario(scenario)
    results: dict[str, Any] = {}
    trajs = {}
    for m in models:
        d = out / m if model == "both" else out
        traj, summary = run_model(scenario, m, seed=scenario.seed, progress=not quiet)
        d.mkdir(parents=True, exist_ok=True)
        traj.save(d / "trajectory.npz")
        write_json(d / "summary.json", summary)
        results[m], trajs[m] = summary, traj
        if not quiet:
            ct = summary["capture_time"]
            print(
                f"{scenario.name} [{m}]: {summary['status']}"
                + (f" at {ct:.4f} s" if ct is not None else "")
                + f", range {summary['min_range']:.4f}..{summary['max_range']:.4f} m"
                + f" -> {d / 'summary.json'}"
            )
            _print_verdicts(m, summary)
            if m == "mujoco":
                from pe_mujoco.plausibility import console_line

                line = console_line(summary)
                if line:
                    print(f"{scenario.name} [mujoco]: {line}")
    if not quiet:
        _print_hypotheses(scenario.name, results)
    if model == "both":
        from pe_mujoco.compare import compare

        comp = compare(trajs["kinematic"], trajs["mujoco"])
        write_json(out / "comparison.json", comp)
        results["comparison"] = comp
    if plot:
        from pe_mujoco.plots import figure_bounds, plot_run

        verdicts = {m: results[m].get("guarantees") for m in trajs}
        png = plot_run(trajs, figure_bounds(scenario, trajs), out / "figure.png",
                       title=scenario.name, verdicts=verdicts)  # fmt: skip
        if not quiet:
            print(f"figure -> {png}")
    if rrd is not None:
        from pe_mujoco.recording import record_run

        record_run(scenario, trajs, rrd)
        if not quiet:
            print(f"recording -> {rrd}")
    if video is not None:
        from pe_mujoco.video import render_video

        key = "mujoco" if "mujoco" in trajs else "kinematic"
        name = "MuJoCo" if key == "mujoco" else "kinematic"
        render_video(scenario, trajs[key], video, model_name=name, **(video_options or {}))
        if not quiet:
            print(f"video -> {video}")
    return results
