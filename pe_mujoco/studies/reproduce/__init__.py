"""``pe-mujoco reproduce``: the paper's cases, ideal and physical, in one report folder.

:func:`reproduce` runs each case with :func:`pe_mujoco.studies.runs.run_to_dir` (kinematic reference
and MuJoCo robots, or one of them) and writes, under ``out``::

    summary.md, summary.csv          the tables below, one row per case
    index.html                       the same tables with the figures and videos embedded
    <case>/figure.png                paper-style figure, the runs overlaid
    <case>/kinematic/, <case>/mujoco/    summary.json and trajectory.npz of each model
    <case>/comparison.json           fidelity of the MuJoCo run against the ideal one (both)
    <case>/recording.rrd             rerun recording of the runs (``pe-mujoco view``)
    <case>/mujoco.mp4                video of the MuJoCo run (kinematic.mp4 without one)
    <case>/mujoco.jpg                its poster frame, the end state (the page's <video poster>)

Table (SI units; empty / "n/a" where not applicable), per case: the role and whether the
theorem's sufficient conditions hold; status and capture time of each model and the bound
T2; min and max range of each model against the max-range bound, rho_min and the safety
lower bound; delta and gamma at the end of each run; fidelity from comparison.json
(capture-time ratio mujoco / kinematic, largest distance between the two runs' pursuer or
evader paths at equal times, largest range difference); physical figures of the MuJoCo run
(peak lateral slip, fraction of saturated control steps, peak wheel torque). A theorem's bound
is a guarantee only where its conditions hold; elsewhere the formula's value, when defined,
is shown in parentheses (markdown) or in the ``*_evaluated`` columns (csv).

When the MuJoCo model cannot be imported or a MuJoCo run fails, the case is reported from the
kinematic reference alone (with a note); a failed video or recording is noted and skipped.

Cases run side by side in forked worker processes (``workers``, default one per core), each
writing only its own folder; the table is built in the cases' order, so the files are the
same bytes as in one process (the .rrd recordings aside: each has its own id and time).
Within a case the recording is written on a thread while the video renders.
"""

from __future__ import annotations

import csv
import math
import os
import re
import shutil
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pe_mujoco.spec.config import effective_scenario
from pe_mujoco.spec.metrics import PHYSICAL_METRICS
from pe_mujoco.spec.registry import ENGINES, Engine
from pe_mujoco.spec.scenarios import REPRODUCE_CASES, Scenario, get_scenario
from pe_mujoco.spec.trajectory import Trajectory
from pe_mujoco.studies.runs import run_to_dir
from pe_mujoco.theory.guarantees import assumption_text, resolution_text

MODELS = (*ENGINES, "both")

#: CSV columns, in order (units in the names).
CSV_COLUMNS = (
    "case", "role", "conditions_hold", "capture_radius_m",
    "status_kinematic", "status_mujoco",
    "capture_time_kinematic_s", "capture_time_mujoco_s", "T2_s", "T2_evaluated_s",
    "min_range_kinematic_m", "min_range_mujoco_m", "max_range_kinematic_m", "max_range_mujoco_m",
    "max_range_bound_m", "max_range_bound_evaluated_m", "rho_min_m",
    "safety_lower_bound_m", "safety_lower_bound_evaluated_m",
    "min_safety_margin_kinematic_m", "min_safety_margin_mujoco_m",
    "delta_end_kinematic_rad", "delta_end_mujoco_rad",
    "gamma_end_kinematic_rad", "gamma_end_mujoco_rad",
    "capture_time_ratio", "max_path_error_m", "range_max_diff_m",
    "pursuer_path_max_m", "pursuer_path_rms_m", "evader_path_max_m", "evader_path_rms_m",
    "same_event", "failed_conditions", "control_period_s",
    *PHYSICAL_METRICS,  # every registered physical metric of the MuJoCo run
    "ideal_capture_radius_m", "ideal_status", "ideal_capture_time_s",
    "ideal_min_range_m", "ideal_max_range_m", "ideal_delta_end_rad", "ideal_gamma_end_rad",
    "figure", "recording", "video", "notes",
)  # fmt: skip


@dataclass
class CaseResult:
    """What one case produced: summaries by model, comparison, files and notes."""

    case: str
    scenario: Scenario
    summaries: dict[str, dict[str, Any]] = field(default_factory=dict)
    comparison: dict[str, Any] | None = None
    figure: Path | None = None
    recording: Path | None = None
    video: Path | None = None
    notes: list[str] = field(default_factory=list)
    #: The kinematic reference at the scenario's own capture radius (the paper's 0.01 m),
    #: when the runs above used MuJoCo's larger floor.
    ideal: dict[str, Any] | None = None
    #: Wall times (s) of the case's runs with their figure and of writing its recording
    #: (printed by :func:`reproduce`, never written: the report's files stay the same bytes).
    simulate_s: float = 0.0
    record_s: float | None = None


def _mujoco_available() -> tuple[bool, str]:
    try:
        from pe_mujoco.engines.mujoco import serial  # noqa: F401
    except Exception as e:  # ImportError, or a broken GL / MuJoCo install
        return False, f"{type(e).__name__}: {e}"
    return True, ""


def _effective(scenario: Scenario, models: Sequence[str]) -> Scenario:
    """The scenario as run_to_dir runs it (MuJoCo's capture-radius floor when MuJoCo runs)."""
    return effective_scenario(scenario) if "mujoco" in models else scenario


def _load(case_dir: Path, models: Sequence[str]) -> dict[str, Trajectory]:
    return {m: Trajectory.load(case_dir / m / "trajectory.npz") for m in models}


def _simulate(
    scenario: Scenario, models: tuple[str, ...], case_dir: Path, res: CaseResult
) -> tuple[str, ...]:
    """Run the case's models into case_dir/<model>/ with the figure; returns the models run."""
    try:
        if len(models) == 2:
            out = run_to_dir(scenario, "both", case_dir, plot=True, quiet=True)
            res.comparison = out.pop("comparison", None)
        else:
            out = run_to_dir(scenario, models[0], case_dir / models[0], plot=True, quiet=True)
            (case_dir / models[0] / "figure.png").replace(case_dir / "figure.png")
        res.summaries.update(out)
        res.figure = case_dir / "figure.png"
        return models
    except Exception as e:
        if "mujoco" not in models:
            raise  # the kinematic reference itself failed: a real error
        res.notes.append(f"MuJoCo run failed ({type(e).__name__}: {e}); kinematic only")
        print(f"note: {scenario.name}: {res.notes[-1]}", file=sys.stderr)
        # no stale MuJoCo results of an earlier report next to this one's
        shutil.rmtree(case_dir / "mujoco", ignore_errors=True)
        (case_dir / "comparison.json").unlink(missing_ok=True)
        res.comparison = None
        return _simulate(scenario, ("kinematic",), case_dir, res)


def _run_case(
    scenario: Scenario,
    models: tuple[str, ...],
    case_dir: Path,
    videos: bool,
    recordings: bool,
    progress: Any,
) -> CaseResult:
    """Simulate, record and film one case into ``case_dir``; ``progress`` is a tqdm bar."""
    res = CaseResult(case=scenario.name, scenario=scenario)
    case_dir.mkdir(parents=True, exist_ok=True)
    progress.set_postfix_str(f"{scenario.name}: simulate")
    t0 = time.perf_counter()
    ran = _simulate(scenario, models, case_dir, res)
    res.simulate_s = time.perf_counter() - t0
    eff = _effective(scenario, ran)
    if eff.capture_radius != scenario.capture_radius:
        out = run_to_dir(scenario, "kinematic", case_dir / "ideal", quiet=True)
        res.ideal = out["kinematic"]
    progress.update(1)
    trajs = _load(case_dir, ran) if (videos or recordings) else {}
    # the recording is written on a thread while the video renders (the video's process
    # waits on OpenGL and on ffmpeg's pipe): its fixed cost (stream, blueprint, footer) is
    # off the case's critical path; its note, if any, still comes before the video's
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1) as pool:
        blocks = {m: res.summaries.get(m, {}).get("guarantees") for m in trajs}
        recording = pool.submit(_record, eff, trajs, case_dir, blocks) if recordings else None
        video_note = None
        if videos:
            progress.set_postfix_str(f"{scenario.name}: video")
            key = "mujoco" if "mujoco" in trajs else "kinematic"
            try:
                from pe_mujoco.outputs.video import render_video

                name = "MuJoCo" if key == Engine.MUJOCO else "kinematic"
                res.video = render_video(eff, trajs[key], case_dir / f"{key}.mp4",
                                         model_name=name, poster=True)  # fmt: skip
            except Exception as e:
                video_note = f"video skipped ({type(e).__name__}: {e})"
        if recording is not None:
            res.recording, note, res.record_s = recording.result()
            if note:
                res.notes.append(note)
                print(f"note: {scenario.name}: {note}", file=sys.stderr)
            progress.update(1)
        if videos:
            if video_note:
                res.notes.append(video_note)
                print(f"note: {scenario.name}: {video_note}", file=sys.stderr)
            progress.update(1)
    return res


def _record(eff: Scenario, trajs: dict[str, Trajectory], case_dir: Path,
            blocks: dict[str, Any]):  # fmt: skip
    """(recording path or None, note or None, wall time s or None): the case's rerun
    recording (its verdict markers from the summaries' guarantees blocks)."""
    try:
        from pe_mujoco.outputs.recording import record_run

        t0 = time.perf_counter()
        path = record_run(eff, trajs, case_dir / "recording.rrd", guarantees=blocks)
        return path, None, time.perf_counter() - t0
    except Exception as e:
        return None, f"recording skipped ({type(e).__name__}: {e})", None


class _NoBar:
    """The progress calls of :func:`_run_case` in a worker process (the parent's bar
    advances as each case comes back)."""

    def set_postfix_str(self, text: str) -> None:
        pass

    def update(self, n: int = 1) -> None:
        pass


def _case_job(case: str, seed: int, wanted: tuple[str, ...], out: Path, videos: bool,
              recordings: bool) -> CaseResult:  # fmt: skip
    """One case in a worker process of :func:`reproduce`."""
    scenario = get_scenario(case, {"seed": seed})
    return _run_case(scenario, wanted, out / scenario.name, videos, recordings, _NoBar())


# --- the table --------------------------------------------------------------------------
def _get(d: dict[str, Any] | None, *keys: str) -> Any:
    for k in keys:
        if not isinstance(d, dict):
            return None
        d = d.get(k)
    return d


def _control_period(scenario: Scenario) -> float | None:
    """The MuJoCo runs' control period (s), where the scenario says."""
    cfg = getattr(scenario, "mujoco", None)
    rate = getattr(cfg, "control_rate_hz", None)
    return 1.0 / float(rate) if rate else None


def case_row(res: CaseResult, out: Path) -> dict[str, Any]:
    """The CSV row (dict keyed by :data:`CSV_COLUMNS`) of one case; None where n/a."""
    kin = res.summaries.get("kinematic")
    mj = res.summaries.get("mujoco")
    any_s = mj or kin or {}
    comp = res.comparison
    path_err = None
    if comp is not None:
        errs = [comp.get("pursuer_path_max_m"), comp.get("evader_path_max_m")]
        errs = [e for e in errs if e is not None]
        path_err = max(errs) if errs else None

    def rel(p: Path | None) -> str | None:
        return None if p is None else str(Path(p).relative_to(out))

    row = {
        "case": res.case,
        "role": any_s.get("role"),
        "conditions_hold": any_s.get("conditions_all_hold"),
        "capture_radius_m": any_s.get("capture_radius"),
        "status_kinematic": _get(kin, "status"),
        "status_mujoco": _get(mj, "status"),
        "capture_time_kinematic_s": _get(kin, "capture_time"),
        "capture_time_mujoco_s": _get(mj, "capture_time"),
        "T2_s": _get(any_s, "bounds", "T2"),
        "T2_evaluated_s": _get(any_s, "bounds_evaluated", "T2"),
        "min_range_kinematic_m": _get(kin, "min_range"),
        "min_range_mujoco_m": _get(mj, "min_range"),
        "max_range_kinematic_m": _get(kin, "max_range"),
        "max_range_mujoco_m": _get(mj, "max_range"),
        "max_range_bound_m": _get(any_s, "bounds", "max_range_bound"),
        "max_range_bound_evaluated_m": _get(any_s, "bounds_evaluated", "max_range_bound"),
        "rho_min_m": any_s.get("rho_min"),
        "safety_lower_bound_m": _get(any_s, "bounds", "safety_lower_bound"),
        "safety_lower_bound_evaluated_m": _get(any_s, "bounds_evaluated", "safety_lower_bound"),
        "min_safety_margin_kinematic_m": _get(kin, "min_safety_margin"),
        "min_safety_margin_mujoco_m": _get(mj, "min_safety_margin"),
        "delta_end_kinematic_rad": _get(kin, "final", "delta"),
        "delta_end_mujoco_rad": _get(mj, "final", "delta"),
        "gamma_end_kinematic_rad": _get(kin, "final", "gamma"),
        "gamma_end_mujoco_rad": _get(mj, "final", "gamma"),
        "capture_time_ratio": _get(comp, "capture_time_ratio"),
        "max_path_error_m": path_err,
        "range_max_diff_m": _get(comp, "range_max_diff_m"),
        "pursuer_path_max_m": _get(comp, "pursuer_path_max_m"),
        "pursuer_path_rms_m": _get(comp, "pursuer_path_rms_m"),
        "evader_path_max_m": _get(comp, "evader_path_max_m"),
        "evader_path_rms_m": _get(comp, "evader_path_rms_m"),
        "same_event": _get(comp, "same_event"),
        "failed_conditions": "; ".join(
            _condition_numbers(any_s, k)
            for k, v in (any_s.get("conditions") or {}).items()
            if v is False
        )
        or None,
        "control_period_s": _control_period(res.scenario) if mj is not None else None,
        **{name: _get(mj, name) for name in PHYSICAL_METRICS},
        "ideal_capture_radius_m": _get(res.ideal, "capture_radius"),
        "ideal_status": _get(res.ideal, "status"),
        "ideal_capture_time_s": _get(res.ideal, "capture_time"),
        "ideal_min_range_m": _get(res.ideal, "min_range"),
        "ideal_max_range_m": _get(res.ideal, "max_range"),
        "ideal_delta_end_rad": _get(res.ideal, "final", "delta"),
        "ideal_gamma_end_rad": _get(res.ideal, "final", "gamma"),
        "figure": rel(res.figure),
        "recording": rel(res.recording),
        "video": rel(res.video),
        "notes": "; ".join(res.notes) or None,
    }
    return row


_NEGATED = {">": "<=", ">=": "<", "<": ">=", "<=": ">"}


def _condition_numbers(summary: dict[str, Any], name: str) -> str:
    """A failed condition with both of its numbers, e.g. "k = 0.1 <= c0*omega_M/eta = 24.96"
    for "k > c0*omega_M/eta" (from the hypothesis detail of summary.json's guarantees
    block, "k=0.1, c0*omega_M/eta=24.96"); the name with its detail in brackets where the
    detail is not two numbers."""
    h = _get(summary, "guarantees", "hypotheses", name)
    detail = (h or {}).get("detail") or ""
    numbers = detail.split(": ", 1)[1] if detail.startswith(f"{name}: ") else ""
    cond = re.fullmatch(r"(.+?) (>=|>|<=|<) (.+)", name)
    vals = re.fullmatch(r"([^=,]+)=([^,]+), ([^=,]+)=([^,]+)", numbers)
    if cond and vals:
        a, x, b, y = (g.strip() for g in vals.groups())
        return f"{a} = {x} {_NEGATED[cond.group(2)]} {b} = {y}"
    return f"{name} ({numbers})" if numbers else name


NA = "\u2014"  # an em dash: not applicable (the reason is in the cell or a note)


def _num(x: Any, decimals: int = 4) -> str:
    """A number with fixed decimals (so 29.4684 / 29.4995 and 6.0000 / 6.0000 line up)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return NA
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int | float):
        return f"{x:.{decimals}f}"
    return str(x)


def _pair(a: Any, b: Any, decimals: int = 4) -> str:
    return f"{_num(a, decimals)} / {_num(b, decimals)}"


def _status(x: Any) -> str:
    return {None: NA, "time_limit": "time limit", "safety_breach": "SAFETY BREACH",
            "contact": "chassis contact"}.get(x, str(x))  # fmt: skip


def _conditions(r: dict[str, Any]) -> str:
    if r["conditions_hold"] is None:
        return NA + " (baseline law)"
    return "hold" if r["conditions_hold"] else f"fail: {r['failed_conditions']}"


def _bound(guaranteed: Any, evaluated: Any, r: dict[str, Any], unit_decimals: int = 1) -> str:
    """A bound: its value where it is a guarantee, '(value) formula only' where it is only
    evaluated, else why there is none."""
    if guaranteed is not None:
        return _num(guaranteed, unit_decimals)
    if evaluated is not None:
        return f"({_num(evaluated, unit_decimals)}) formula only"
    if r["conditions_hold"] is False:
        return "undefined: conditions fail"
    return NA


@dataclass
class Table:
    """One table of the report: a title, a header, rows of cell text, notes below it."""

    title: str
    header: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)
    intro: str = ""


def _min_range_note(rows: Sequence[dict[str, Any]]) -> str | None:
    """Why a pursuit's min range is the capture radius, and why MuJoCo's is a bit below it."""
    parts = []
    for r in rows:
        rc, mj = r["capture_radius_m"], r["min_range_mujoco_m"]
        if r["role"] != "pursuit" or rc is None or mj is None or r["status_mujoco"] != "captured":
            continue
        parts.append(f"{r['case']} {1000 * (rc - mj):.1f} mm")
    if not any(r["role"] == "pursuit" for r in rows):
        return None
    text = (
        "Pursuit: the min range is the range where the run stopped, at capture. The kinematic "
        "run locates the capture event, so it stops exactly at the capture radius."
    )
    if parts:
        dt = next((r["control_period_s"] for r in rows if r["control_period_s"]), None)
        step = f"{1000 * dt:.0f} ms " if dt else ""
        text += (
            f" MuJoCo checks capture at its {step}control steps and stops at the first one "
            f"inside the radius ({', '.join(parts)} inside); its capture time is interpolated "
            "between the last two steps to the crossing of the radius."
        )
    return text


def report_tables(
    rows: Sequence[dict[str, Any]],
    models: Sequence[str],
    results: Sequence[CaseResult] | None = None,
) -> list[Table]:
    """The report's tables, shared by summary.md and index.html."""
    both = "kinematic" in models and "mujoco" in models
    pair_of = "kinematic / MuJoCo" if both else models[0]
    t2_reason = []
    for r in rows:
        if r["role"] == "pursuit" and r["T2_s"] is None and r["conditions_hold"] is False:
            t2_reason.append(r["case"])
    tables = [
        Table(
            "Outcome",
            [
                "case",
                "role",
                "theorem's sufficient conditions",
                "capture radius (m)",
                f"status ({pair_of})",
                f"capture time (s) ({pair_of})",
                "T2 bound (s)",
            ],
            [
                [
                    r["case"],
                    _num(r["role"]),
                    _conditions(r),
                    _num(r["capture_radius_m"], 2),
                    " / ".join(_status(r[f"status_{m}"]) for m in models),
                    " / ".join(_num(r[f"capture_time_{m}_s"]) for m in models),
                    _bound(r["T2_s"], r["T2_evaluated_s"], r)
                    if r["role"] == "pursuit"
                    else NA + " (evasion)",
                ]
                for r in rows
            ],
            notes=[
                f"T2 (Theorem 2's capture-time bound) is undefined in {c}: its formula "
                "(eq. T1) takes ln of |γ̃0| / (η − c0 ω_M / k), defined only for "
                "k > c0 ω_M / η; failing there: " + "; ".join(sorted(set(f))) + "."
                for c, f in [
                    (
                        ", ".join(t2_reason),
                        [
                            r["failed_conditions"]
                            for r in rows
                            if r["case"] in t2_reason and r["failed_conditions"]
                        ],
                    )
                ]
                if t2_reason
            ],
        ),  # fmt: skip
    ]
    notes = [n for n in [_min_range_note(rows)] if n]
    notes.append(
        "Bounds: a value is a guarantee only where the theorem's conditions hold; "
        "'(value) formula only' is the formula evaluated although they fail (no guarantee)."
    )
    tables.append(
        Table(
            "Range and angles",
            [
                "case",
                f"min range (m) ({pair_of})",
                f"max range (m) ({pair_of})",
                "max-range bound (m)",
                "ρ_min (m)",
                "safety lower bound (m)",
                f"δ end (rad) ({pair_of})",
                f"γ end (rad) ({pair_of})",
            ],
            [
                [
                    r["case"],
                    " / ".join(_num(r[f"min_range_{m}_m"]) for m in models),
                    " / ".join(_num(r[f"max_range_{m}_m"], 2) for m in models),
                    _bound(r["max_range_bound_m"], r["max_range_bound_evaluated_m"], r)
                    if r["role"] == "pursuit"
                    else NA + " (evasion)",
                    _num(r["rho_min_m"], 1) if r["rho_min_m"] is not None else NA + " (pursuit)",
                    _bound(r["safety_lower_bound_m"], r["safety_lower_bound_evaluated_m"], r, 3)
                    if r["role"] == "evasion"
                    else NA + " (pursuit)",
                    " / ".join(_num(r[f"delta_end_{m}_rad"]) for m in models),
                    " / ".join(_num(r[f"gamma_end_{m}_rad"]) for m in models),
                ]
                for r in rows
            ],
            notes=notes,
        )  # fmt: skip
    )
    if both:
        fid_rows = []
        for r in rows:
            dt = NA
            tk, tm = r["capture_time_kinematic_s"], r["capture_time_mujoco_s"]
            if r["same_event"] is False:
                dt = "different events: not compared"
            elif tk is not None and tm is not None:
                dt = f"{tm - tk:+.4f} ({100 * (tm - tk) / tk:+.2f} %)"
            mk, mm = r["min_range_kinematic_m"], r["min_range_mujoco_m"]
            fid_rows.append([
                r["case"], dt,
                _pair(r["pursuer_path_max_m"], r["pursuer_path_rms_m"], 3),
                _pair(r["evader_path_max_m"], r["evader_path_rms_m"], 3),
                _num(r["range_max_diff_m"], 3),
                f"{mm - mk:+.4f}" if mk is not None and mm is not None else NA,
                *(_num(r[name], 3) for name in PHYSICAL_METRICS),
            ])  # fmt: skip
        tables.append(
            Table(
                "Fidelity: MuJoCo against the kinematic reference, and physics of the MuJoCo runs",
                [
                    "case",
                    "capture time MuJoCo − kinematic (s)",
                    "pursuer path max / RMS (m)",
                    "evader path max / RMS (m)",
                    "max abs Δρ (m)",
                    "min range MuJoCo − kinematic (m)",
                    *(f"{m.doc} ({m.unit})" for m in PHYSICAL_METRICS.values()),
                ],
                fid_rows,
                notes=[
                    "Path max / RMS: the distance between the two runs' pursuers (and "
                    "between their evaders) at equal times over the common span. Targets "
                    "(README): capture time within 1 %, paths within 0.1 m, evasion min "
                    "range within 0.05 m."
                ],
            )  # fmt: skip
        )
    g = guarantee_table(results or [], models)
    if g is not None:
        tables.append(g)
    team = team_table(results or [], models)
    if team is not None:
        tables.append(team)
    ideal = [r for r in rows if r["ideal_status"] is not None]
    if ideal:
        tables.append(
            Table(
                "The ideal closed loop at the scenario's own capture radius",
                [
                    "case",
                    "capture radius (m)",
                    "status",
                    "capture time (s)",
                    "min range (m)",
                    "max range (m)",
                    "δ end (rad)",
                    "γ end (rad)",
                ],
                [
                    [
                        r["case"],
                        _num(r["ideal_capture_radius_m"], 2),
                        _status(r["ideal_status"]),
                        _num(r["ideal_capture_time_s"]),
                        _num(r["ideal_min_range_m"]),
                        _num(r["ideal_max_range_m"], 2),
                        _num(r["ideal_delta_end_rad"]),
                        _num(r["ideal_gamma_end_rad"]),
                    ]
                    for r in ideal
                ],
                intro="The tables above use MuJoCo's capture-radius floor "
                "(mujoco.min_capture_radius) for both models; this is the kinematic reference "
                "at the scenario's radius (`CASE/ideal/summary.json`).",
            )  # fmt: skip
        )
    return tables


def _verdict_text(v: dict[str, Any] | None, name: str = "") -> str:
    """One verdict of summary.json's guarantees block as a cell: HOLDS; VIOLATED with its
    outcome (assumption failed: which, from when; or COUNTEREXAMPLE); formula only (the
    theorem does not apply); the safety margin as the run's fact; undefined."""
    if not v:
        return NA
    kind, unit = v.get("kind"), v.get("unit") or ""
    margin = v.get("margin")
    m = f", margin {margin:.4g} {unit}".rstrip() if isinstance(margin, int | float) else ""
    if v.get("tight_at_start") and v.get("within"):
        m = ", tight at t = 0 by construction"
    elif v.get("within") and isinstance(margin, int | float) and margin < 0:
        m += ", within the tracking tolerance"
    res = resolution_text(v)
    if res and m:
        m += f" ({res})"
    first = v.get("first_violation_time")
    if kind == "unavailable":
        return "undefined" + (f": {v['note']}" if v.get("note") else "")
    if kind == "guarantee":
        if v.get("holds"):
            return f"HOLDS{m}"
        if v.get("holds") is None:
            return "undecided" + (f": {v['note']}" if v.get("note") else "")
        at = f" at t = {first:.3f} s" if isinstance(first, int | float) else ""
        if v.get("outcome") == "counterexample":
            return f"**COUNTEREXAMPLE**: VIOLATED{at}{m}, every model hypothesis held"
        if v.get("outcome") == "assumption_failed":
            before = [a for a in v["failed_assumptions"] if a.get("before_break")]
            why = assumption_text({"failed_assumptions": before})
            return f"VIOLATED{at}{m}; assumption failed: {why}"
        return f"VIOLATED{at}{m}"
    within = v.get("within")
    if name == "safety_margin" and within is not None:
        # rho > rho_min is a plain fact of the run, guaranteed or not
        return f"not guaranteed; the run {'kept' if within else 'BREACHED'} it{m}"
    word = "within" if within else ("exceeded" if within is False else NA)
    return f"formula only: {word}{m}"


def guarantee_table(results: Sequence[CaseResult], models: Sequence[str]) -> Table | None:
    """Each case's guarantees (summary.json 'guarantees'.'verdicts'), one row per bound."""
    rows = []
    for res in results:
        per_model = {m: _get(res.summaries.get(m), "guarantees", "verdicts") for m in models}
        keys = next((list(v) for v in per_model.values() if v), [])
        for key in keys:
            label = next(v[key].get("label", key) for v in per_model.values() if v and key in v)
            cells = [_verdict_text((per_model[m] or {}).get(key), key) for m in models]
            rows.append([res.case, label, *cells])
    if not rows:
        return None
    return Table(
        "Guarantees: what bound applies and whether it held",
        ["case", "bound"] + [("MuJoCo" if m == Engine.MUJOCO else m) for m in models],
        rows,
        notes=["HOLDS / VIOLATED: a guarantee of the theorem (its conditions hold). A "
               "violation is either 'assumption failed' (a model hypothesis of the run, "
               "e.g. wheel saturation, failed at or before the break: named with the time it "
               "first failed) or a COUNTEREXAMPLE (every model hypothesis held up to the "
               "break). 'formula only': the bound's formula compared with the run although "
               "the conditions fail; undefined: the formula has no value. Resolution: "
               "'dense' = located on the integrator's dense output between the samples; "
               "MuJoCo at its control steps. Details in `CASE/<model>/summary.json` under "
               "`guarantees` (`model_hypotheses`, `outcomes`, `counterexamples`)."],
    )  # fmt: skip


def _pair_cell(p: dict[str, Any] | None) -> str:
    """One pursuer's pair in a team run: its Theorem-2 verdicts' outcome and its range."""
    if not p:
        return NA
    g = p["guarantees"]
    if g["applies"] is None:
        state = "no theorem"
    elif not g["applies"]:
        state = "theorem does not apply"
    else:
        broken = g["broken"]
        outs = g.get("outcomes", {})
        state = ("every guarantee HOLDS" if not broken else
                 "; ".join(f"{k} VIOLATED ({outs.get(k, 'broken')})" for k in broken))  # fmt: skip
    t2 = f", T2 {p['T2_s']:.2f} s" if p.get("T2_s") is not None else ""
    cap = ", captured" if p.get("captured") else ""
    return f"{state}{t2}; min range {p['min_range_m']:.3f} m{cap}"


def _team_cell(block: dict[str, Any] | None) -> str:
    """The team's line: capture by min_i T2_i (pursuit), rho > rho_min (evasion)."""
    if not block:
        return NA
    contacts = block.get("teammate_contacts") or []
    touch = f"; {len(contacts)} teammate contact(s)" if contacts else ""
    if "team_guarantee" in block:
        tg = block["team_guarantee"]
        if tg["bound_s"] is None:
            return "no pursuer's theorem applies: no team bound" + touch
        by = block.get("captured_by")
        who = f", captured by P{by}" if by else ""
        return (f"capture by min_i T2_i = {tg['bound_s']:.2f} s (P{tg['set_by']}): "
                f"{_verdict_text(tg['verdict'])}{who}{touch}")  # fmt: skip
    sf = block["safety"]
    return (f"rho > rho_min against every pursuer {'kept' if sf['kept'] else 'NOT kept'} "
            f"(rule {block['evader_rule']}; no theorem){touch}")  # fmt: skip


def team_table(results: Sequence[CaseResult], models: Sequence[str]) -> Table | None:
    """Each team case (issue 21): every pursuer's pair, then the team (summary.json 'team')."""
    rows = []
    for res in results:
        blocks = {m: _get(res.summaries.get(m), "team") for m in models}
        if not any(blocks.values()):
            continue
        n = next(b["n_pursuers"] for b in blocks.values() if b)
        for i in range(n):
            cells = [_pair_cell((blocks[m] or {}).get("pairs", [None] * n)[i]) for m in models]
            rows.append([res.case, f"P{i + 1}", *cells])
        rows.append([res.case, "team", *[_team_cell(blocks[m]) for m in models]])
    if not rows:
        return None
    return Table(
        "Teams: every pursuer's own guarantees, and the team's",
        ["case", "pursuer"] + [("MuJoCo" if m == Engine.MUJOCO else m) for m in models],
        rows,
        notes=["Theorem 2 asks nothing of the evader but |omega_e| <= omega_M at a constant "
               "speed, so each pursuer keeps its own guarantees on its own pair and the team "
               "captures by min_i T2_i over the pursuers whose theorem applies. An evader "
               "against several pursuers is covered by no theorem. Details in "
               "`CASE/<model>/summary.json` under `team`."],
    )  # fmt: skip


def _md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def write_summary(
    out: Path,
    rows: Sequence[dict[str, Any]],
    models: Sequence[str],
    seed: int,
    results: Sequence[CaseResult] | None = None,
) -> tuple[Path, Path]:
    """Write ``out/summary.csv``, ``out/summary.md`` and ``out/index.html``; returns the
    paths of the markdown and the csv."""
    from pe_mujoco.studies.reproduce.page import report_html

    csv_path = out / "summary.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(CSV_COLUMNS))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in CSV_COLUMNS})
    md_path = out / "summary.md"
    md_path.write_text(summary_markdown(rows, models, seed, results))
    tables = report_tables(rows, models, results)
    (out / "index.html").write_text(report_html(out, rows, models, seed, tables, INTRO))
    return md_path, csv_path


INTRO = (
    "Units SI (m, s, rad). Where both models ran, cells read kinematic / MuJoCo. In the "
    "figures the kinematic reference is a wide grey band and MuJoCo a thin vermilion line "
    "over it; the pursuer's path is solid, the evader's dashed; the bottom row is MuJoCo − "
    "kinematic at equal times. The videos show the MuJoCo run (P pursuer blue, E evader red) "
    "with time, range and status written on each frame."
)


def summary_markdown(
    rows: Sequence[dict[str, Any]],
    models: Sequence[str],
    seed: int,
    results: Sequence[CaseResult] | None = None,
) -> str:
    """summary.md: outcome, range and angles, fidelity, guarantees and ideal tables, files."""
    lines = [
        "# pe-mujoco: the paper's cases, ideal (kinematic) vs physical (MuJoCo)",
        "",
        f"Models: {', '.join(models)}; seed {seed}. {INTRO} "
        "The same report with the figures and videos embedded: [index.html](index.html).",
    ]
    for tab in report_tables(rows, models, results):
        lines += ["", f"## {tab.title}", ""]
        if tab.intro:
            lines += [tab.intro, ""]
        lines += _md_table(tab.header, tab.rows)
        for n in tab.notes:
            lines += ["", n]
    lines += ["", "## Files", ""]
    for r in rows:
        links = [f"[{name}]({r[name]})" for name in ("figure", "recording", "video") if r[name]]
        lines.append(f"- **{r['case']}**: " + (", ".join(links) or "no files"))
        if r["notes"]:
            lines.append(f"  - note: {r['notes']}")
    lines += [
        "",
        "Open a recording with `pe-mujoco view CASE/recording.rrd` (or `rerun "
        "CASE/recording.rrd`; on a machine without a display, copy it and open it at "
        "https://app.rerun.io). Per-model results: `CASE/<model>/summary.json`; fidelity: "
        "`CASE/comparison.json`.",
        "",
    ]
    return "\n".join(lines)


# --- entry point ------------------------------------------------------------------------
def reproduce(
    out: Path,
    cases: Sequence[str] = REPRODUCE_CASES,
    models: str = "both",
    videos: bool = True,
    recordings: bool = True,
    seed: int = 0,
    progress: bool = True,
    workers: int | None = None,
) -> list[dict[str, Any]]:
    """Run ``cases`` (scenario names or .toml files) into the report folder ``out``.

    Args:
        out: report folder (created); see the module docstring for its layout.
        cases: scenarios to run (default the paper's four, then the cases where the
            theorem applies: pe_mujoco.spec.scenarios.REPRODUCE_CASES).
        models: "kinematic", "mujoco" or "both".
        videos: render each case's MP4 (offscreen OpenGL, 30 frames/s; runs longer than
            20 s play sped up, see :func:`pe_mujoco.outputs.video.auto_speed`).
        recordings: write each case's rerun recording.
        seed: the scenarios' seed (seeded opponents) and the MuJoCo runs'.
        progress: a tqdm bar on stderr.
        workers: processes running cases side by side (default: one per CPU core, at most
            one per case; 1 runs every case in this process). Each case writes only its
            own folder and the table is built in the cases' order, so the report's files
            are the same bytes whatever the count (the rerun recordings aside: each holds
            its own recording id and creation time).

    Returns the table's rows (dicts keyed by :data:`CSV_COLUMNS`). Falls back to the
    kinematic reference alone when the MuJoCo model is unavailable.
    """
    from tqdm import tqdm

    if models not in MODELS:
        raise ValueError(f"models={models!r}: allowed {MODELS}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    wanted = ENGINES if models == "both" else (models,)
    ok, why = (True, "") if "mujoco" not in wanted else _mujoco_available()
    if not ok:
        print(f"note: --model mujoco is unavailable ({why}); kinematic report only",
              file=sys.stderr)  # fmt: skip
        wanted = ("kinematic",)
        videos = False
    cases = list(cases)
    scenarios = [get_scenario(case, {"seed": seed}) for case in cases]  # bad input: now
    if workers is not None and workers < 1:
        raise ValueError(f"workers={workers}: allowed an integer >= 1 (None: one per core)")
    workers = max(1, min(len(cases), workers or os.cpu_count() or 1))
    per_case = 1 + bool(recordings) + bool(videos)
    results: list[CaseResult] = []
    warm_s = None
    if recordings:  # first-use costs paid once here, shared by the forked workers
        from pe_mujoco.outputs.recording import warm

        t0 = time.perf_counter()
        warm()
        warm_s = time.perf_counter() - t0
    with tqdm(total=len(cases) * per_case, desc="reproduce", unit="step",
              disable=not progress) as bar:  # fmt: skip
        if workers == 1:
            for scenario in scenarios:
                results.append(
                    _run_case(scenario, wanted, out / scenario.name, videos, recordings, bar)
                )
        else:
            results = _run_parallel(cases, scenarios, seed, wanted, out, videos, recordings,
                                    workers, bar, per_case)  # fmt: skip
    for res in results:
        if not ok:
            res.notes.append(f"MuJoCo unavailable ({why})")
    rows = [case_row(r, out) for r in results]
    md, csv_path = write_summary(out, rows, wanted, seed, results)
    print(f"summary -> {md}, {csv_path}, {out / 'index.html'}")
    line = recording_overhead_line(results, warm_s, videos)
    if line:
        print(line)
    return rows


def recording_overhead_line(
    results: Sequence[CaseResult], warm_s: float | None = None, videos: bool = False
) -> str | None:
    """What the rerun recordings took in this reproduce, and what that figure counts: the
    sum of the cases' ``record_run`` wall times against their runs and figures, the worst
    case, and ``warm_s`` (s), the first-use set-up paid once before the cases
    (:func:`pe_mujoco.outputs.recording.warm`). With ``videos`` each recording is written on
    a thread beside its case's video, which holds the interpreter's lock and the cores most
    of the time: then its wall time is mostly waiting, not the recording's cost (4.5x the
    times without videos in one measurement), and the line says so.
    None without recordings. E.g. "recordings: 0.12 s for 7 case(s), 0.8 % of the 15.3 s
    their runs and figures took (worst pursuit-case1, 4.9 %); set-up once before them 0.45
    s"."""
    timed = [r for r in results if r.record_s is not None and r.simulate_s > 0]
    if not timed:
        return None
    rec = sum(r.record_s for r in timed)
    sim = sum(r.simulate_s for r in timed)
    worst = max(timed, key=lambda r: r.record_s / r.simulate_s)
    line = (f"recordings: {rec:.2f} s for {len(timed)} case(s), {100 * rec / sim:.1f} % of "
            f"the {sim:.1f} s their runs and figures took (worst {worst.case}, "
            f"{100 * worst.record_s / worst.simulate_s:.1f} %)")  # fmt: skip
    if warm_s is not None:
        line += (f"; set-up once before them {warm_s:.2f} s (pyarrow's first conversion, "
                 "importing pandas where installed)")  # fmt: skip
    if videos:
        line += ("; wall times on a thread beside each case's video, mostly waiting for "
                 "the interpreter's lock and the cores the video's rendering and encoding "
                 "hold: not the recordings' cost (python experiments/overhead.py "
                 "--all-cases measures that)")  # fmt: skip
    return line


def _run_parallel(
    cases: list[str], scenarios: list[Scenario], seed: int, wanted: tuple[str, ...], out: Path,
    videos: bool, recordings: bool, workers: int, bar: Any, per_case: int,
) -> list[CaseResult]:  # fmt: skip
    """:func:`_case_job` of each case in ``workers`` forked processes, the longest runs
    (t_final) first; the results in the cases' order."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # imported once here, shared by the forked workers (copy on write); the recording
    # module is, warmed, by reproduce
    import pe_mujoco.outputs.plots  # noqa: F401

    if videos:
        import pe_mujoco.outputs.video  # noqa: F401
    order = sorted(range(len(cases)), key=lambda i: -float(scenarios[i].t_final))
    results: list[CaseResult | None] = [None] * len(cases)
    bar.set_postfix_str(f"{len(cases)} cases in {workers} processes")
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
        futures = {pool.submit(_case_job, cases[i], seed, wanted, out, videos, recordings): i
                   for i in order}  # fmt: skip
        try:
            for f in as_completed(futures):
                i = futures[f]
                results[i] = f.result()
                bar.set_postfix_str(f"{scenarios[i].name}: done")
                bar.update(per_case)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return [r for r in results if r is not None]
