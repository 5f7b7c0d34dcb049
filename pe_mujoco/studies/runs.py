"""The run service: simulate one scenario in one or both models and write its files.

:func:`run_model` runs 'kinematic' or 'mujoco' and returns (Trajectory, summary dict);
:func:`run_to_dir` writes ``summary.json``, ``trajectory.npz`` (and ``comparison.json``,
figure, recording, video on request) under a folder. The command line (pe_mujoco.cli.main) and
the report (pe_mujoco.studies.reproduce) both call it; it imports neither.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from pe_mujoco.engines.mujoco.episode.rules import DISK_FULL, INTERRUPTED
from pe_mujoco.spec.config import effective_scenario
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.registry import ENGINES, Engine
from pe_mujoco.spec.scenarios import Scenario


def write_json(path: Path, data: dict[str, Any]) -> None:
    """``path`` as indented JSON, written atomically (a kill or a full disk leaves the old
    file or none, never a torn one)."""
    from pe_mujoco.spec.files import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def _print_verdicts(model: str, summary: dict[str, Any]) -> None:
    """The run's guarantee verdicts: one line per broken guarantee (pe_mujoco.theory.guarantees)."""
    from pe_mujoco.spec.stl import stl_lines
    from pe_mujoco.theory.guarantees import verdict_lines
    from pe_mujoco.theory.team import team_lines

    block = summary.get("guarantees") or {}
    lines = verdict_lines(model, block) + stl_lines(model, block.get("stl") or [])
    if summary.get("team"):  # a team: every pair's and the team's (pursuer 1's are in them)
        lines = team_lines(model, summary["team"])
    for line in lines:
        print(line)


def _print_hypotheses(name: str, results: dict[str, Any]) -> None:
    """One plain warning line when the theorem does not apply to the runs (all models)."""
    from pe_mujoco.theory.guarantees import hypothesis_line

    blocks = {m: r.get("guarantees") for m, r in results.items() if m != "comparison"}
    line = hypothesis_line(name, blocks)
    if line is not None:
        print(line, file=sys.stderr)


def _mujoco_sim():
    try:
        from pe_mujoco.engines.mujoco import serial as mujoco_sim
    except ImportError as e:  # pragma: no cover - depends on the install
        raise UserError(f"--model mujoco is unavailable: {e}") from None
    return mujoco_sim


def run_model(
    scenario: Scenario, model: str, seed: int = 0, progress: bool = False, log_dir=None,
    interruptible: bool = False,
):  # fmt: skip
    """Simulate ``scenario`` in 'kinematic' or 'mujoco'; returns (Trajectory, summary dict).
    ``progress``: a MuJoCo run shows a progress bar with an ETA when stderr is a terminal.
    ``log_dir``: where a long MuJoCo run streams its logs (pe_mujoco.engines.mujoco.serial.Episode);
    ``interruptible``: Ctrl-C ends a MuJoCo run with status ``interrupted``, keeping the
    samples computed so far."""
    from pe_mujoco.theory.summary import summarize

    if model == Engine.KINEMATIC:
        from pe_mujoco.engines.kinematic import simulate

        traj = simulate(scenario)
        return traj, summarize(scenario, traj, "kinematic")
    mujoco_sim = _mujoco_sim()
    if scenario.n_pursuers > 1 and not getattr(mujoco_sim, "TEAMS", False):
        raise UserError(
            f"{scenario.name}: {scenario.n_pursuers} pursuers: the MuJoCo engine runs one "
            "pursuer in this version (allowed team.n = 1); teams run in --model kinematic"
        )
    scenario = effective_scenario(scenario)  # the same object when already in effect
    hooks = []
    if progress and sys.stderr.isatty():
        from pe_mujoco.engines.mujoco.progress import ProgressHook

        hooks.append(ProgressHook(f"{scenario.name} [mujoco]"))
    traj = mujoco_sim.simulate_mujoco(
        scenario, seed=seed, hooks=hooks, log_dir=log_dir, interruptible=interruptible
    )
    summary = summarize(scenario, traj, "mujoco")
    summary.update(mujoco_sim.physical_summary(traj))
    summary["warnings"] = traj.meta.get("warnings", {})
    return traj, summary


#: Runs of more samples than this (1e5 s at 100 Hz, MuJoCo control or kinematic) need an explicit
#: ``long=True`` (``pe-mujoco run --long``): :func:`long_run_line` says what they cost first.
LONG_RUN_SAMPLES = 10_000_000
#: Disk a MuJoCo run needs per control sample while it writes trajectory.npz: its streamed
#: logs (45 float64 series, 360 B) plus the compressed .npz (276 B measured at 2000 s).
DISK_BYTES_PER_SAMPLE = 640
#: Memory a kinematic run's trajectory takes per sample (256 B measured at 2000 s): it is
#: held in memory, not streamed.
KINEMATIC_BYTES_PER_SAMPLE = 256
#: Simulated seconds per wall-clock second of a serial MuJoCo run (148 measured for
#: evasion-case1 at t_final = 20000 s on a quiet 2-core machine), for the estimate only.
SIM_RATE = 150.0


def long_run_line(scenario: Scenario, model: str, out: Path, long: bool = False) -> str | None:
    """For a run of more than :data:`LONG_RUN_SAMPLES` samples: without ``long``, a
    UserError whose one line gives the samples and what they cost (MuJoCo: the estimated
    wall time and the disk its streamed logs need, and have free under ``out``; kinematic:
    the memory its trajectory needs, which is not streamed); with ``long``, that line as a
    note (None for shorter runs)."""
    import os
    import shutil

    parts, suggest = [], []
    if model in ("kinematic", "both"):
        n = int(scenario.t_final / scenario.sample_dt) + 1
        if n > LONG_RUN_SAMPLES:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
            parts.append(f"{n:,} kinematic samples (sample_dt = {scenario.sample_dt:g} s), held "
                         f"in memory: about {n * KINEMATIC_BYTES_PER_SAMPLE / 1e9:,.0f} GB "
                         f"({avail / 1e9:,.0f} GB available)")  # fmt: skip
            dt = scenario.t_final / LONG_RUN_SAMPLES
            suggest.append(f"--set sample_dt={dt:.3g}")
    if model in ("mujoco", "both"):
        sc = effective_scenario(scenario)
        n = int(sc.t_final * sc.mujoco.control_rate_hz) + 1
        if n > LONG_RUN_SAMPLES:
            need = n * DISK_BYTES_PER_SAMPLE
            probe = next((p for p in (out, *out.parents) if p.exists()), Path("."))
            free = shutil.disk_usage(probe).free
            hours = sc.t_final / SIM_RATE / 3600
            parts.append(f"{n:,} MuJoCo control samples: about {hours:,.1f} h at ~{SIM_RATE:g} "
                         f"simulated s per s, and about {need / 1e9:,.0f} GB of logs on disk "
                         f"({free / 1e9:,.0f} GB free under {str(probe)!r})")  # fmt: skip
            if need > free:
                suggest.append("the MuJoCo run will fail when the disk is full")
    if not parts:
        return None
    line = f"t_final = {scenario.t_final:g} s is " + "; and ".join(parts)
    if not long:
        hint = "".join(f" (or {s})" for s in suggest if s.startswith("--set"))
        how = (" (it shows progress and an ETA, and Ctrl-C keeps what was computed)"
               if model != Engine.KINEMATIC else "")  # fmt: skip
        raise UserError(f"{line}; pass --long to run it anyway{hint}{how}")
    return "; ".join([line, *(s for s in suggest if not s.startswith("--set"))])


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
    models = ENGINES if model == "both" else (model,)
    if model != Engine.KINEMATIC:
        scenario = effective_scenario(scenario)
    results: dict[str, Any] = {}
    trajs = {}
    logs = []  # folders of streamed logs, removed once everything is written
    for m in models:
        d = out / m if model == "both" else out
        logs.append(d / LOG_FOLDER)
        try:
            traj, summary = run_model(scenario, m, seed=scenario.seed, progress=not quiet,
                                      log_dir=logs[-1], interruptible=True)  # fmt: skip
        except UserError as e:  # a full disk before a sample was written: nothing to keep
            if getattr(e, "samples", None) is not None:
                _remove_logs(logs)
                raise UserError(f"{e}; nothing was kept (the partial logs are removed)") from None
            raise
        d.mkdir(parents=True, exist_ok=True)
        if traj.status == DISK_FULL:
            info, end = traj.meta["disk_full"], float(traj.t[-1])
            del traj  # its series are memory maps of the logs: unmapped before they go
            _disk_full(scenario, m, d, logs, info, end, summary)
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
            if m == Engine.MUJOCO:
                from pe_mujoco.engines.mujoco.plausibility import console_line

                line = console_line(summary)
                if line:
                    print(f"{scenario.name} [mujoco]: {line}")
        if traj.status == INTERRUPTED:
            _remove_logs(logs)
            print(f"{scenario.name} [{m}]: interrupted at t = {traj.t[-1]:.2f} s: the "
                  f"{len(traj.t):,} samples computed are in {d}", file=sys.stderr)  # fmt: skip
            raise KeyboardInterrupt
    if not quiet:
        _print_hypotheses(scenario.name, results)
    if model == "both":
        from pe_mujoco.theory.compare import compare

        comp = compare(trajs["kinematic"], trajs["mujoco"])
        write_json(out / "comparison.json", comp)
        results["comparison"] = comp
    # figures, recordings and videos of a long run show at most FIGURE_SAMPLES samples
    trajs = {k: t.decimated(FIGURE_SAMPLES) for k, t in trajs.items()}
    verdicts = {m: results[m].get("guarantees") for m in trajs}  # the figure's and recording's
    if plot:
        from pe_mujoco.outputs.plots import figure_bounds, plot_run

        if scenario.n_pursuers > 1:  # every robot's path and each pair's range and bounds
            from pe_mujoco.outputs.team_plots import plot_team

            png = plot_team(scenario, trajs, {m: results[m] for m in trajs}, out / "figure.png")
        else:
            png = plot_run(trajs, figure_bounds(scenario, trajs), out / "figure.png",
                           title=scenario.name, verdicts=verdicts)  # fmt: skip
        if not quiet:
            print(f"figure -> {png}")
    if rrd is not None:
        from pe_mujoco.outputs.recording import record_run

        record_run(scenario, trajs, rrd, guarantees=verdicts)
        if not quiet:
            print(f"recording -> {rrd}")
    if video is not None:
        from pe_mujoco.outputs.video import render_video

        key = "mujoco" if "mujoco" in trajs else "kinematic"
        name = "MuJoCo" if key == Engine.MUJOCO else "kinematic"
        render_video(scenario, trajs[key], video, model_name=name, **(video_options or {}))
        if not quiet:
            print(f"video -> {video}")
    _remove_logs(logs)
    return results


#: The folder (inside a run's folder) a long MuJoCo run streams its logs to until
#: ``trajectory.npz`` is written (pe_mujoco.engines.mujoco.serial.LogSpill).
LOG_FOLDER = ".trajectory-log"
#: Samples a figure, recording or video shows at most (a longer run is decimated for them;
#: trajectory.npz and summary.json keep every sample).
FIGURE_SAMPLES = 200_000


def _disk_full(scenario, model, d: Path, logs, info, end: float, summary) -> None:
    """A run that filled the disk while streaming its logs (status disk_full, the samples
    already written kept): the partial logs removed, so the disk is not left full, then its
    summary.json (of those samples) written if it fits; one line saying so (a UserError)."""
    import gc

    gc.collect()  # no map of the logs left: removing them frees the space
    _remove_logs(logs)
    summary["disk_full"] = {
        "samples": int(info["samples"]),
        "end_time": end,
        "error": info["error"],
        "note": "the run stopped when the disk filled: its figures are those of the samples "
        "written, up to end_time (the contact plausibility figures: of the samples simulated, "
        "up to one log chunk more); trajectory.npz was not written",
    }
    path = d / "summary.json"
    try:
        write_json(path, summary)
        kept = f"kept {str(path)!r} of those samples (status disk_full)"
    except OSError as e:
        kept = f"could not write {str(path)!r} either ({e.strerror or e})"
    raise UserError(
        f"{scenario.name} [{model}]: the disk filled ({info['error']}) while the run streamed "
        f"its logs to {info['folder']!r}, after {int(info['samples']):,} control samples "
        f"(t = {end:.2f} of {scenario.t_final:g} s): {kept}; the partial logs are removed and "
        "no trajectory.npz was written: free disk space and run again, or shorten t_final"
    )


def _remove_logs(folders) -> None:
    import shutil

    for f in folders:
        shutil.rmtree(f, ignore_errors=True)
