"""``pe-mujoco reproduce``: the paper's cases, ideal and physical, in one report folder.

:func:`reproduce` runs each case with :func:`pe_mujoco.runs.run_to_dir` (kinematic reference
and MuJoCo robots, or one of them) and writes, under ``out``::

    summary.md, summary.csv          the table below, one row per case
    <case>/figure.png                paper-style figure, the runs overlaid
    <case>/kinematic/, <case>/mujoco/    summary.json and trajectory.npz of each model
    <case>/comparison.json           fidelity of the MuJoCo run against the ideal one (both)
    <case>/recording.rrd             rerun recording of the runs (``pe-mujoco view``)
    <case>/mujoco.mp4                video of the MuJoCo run (kinematic.mp4 without one)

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
"""

from __future__ import annotations

import csv
import math
import shutil
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pe_mujoco.config import effective_scenario
from pe_mujoco.runs import run_to_dir
from pe_mujoco.scenarios import PAPER_CASES, Scenario, get_scenario
from pe_mujoco.trajectory import Trajectory

MODELS = ("kinematic", "mujoco", "both")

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
    "peak_lateral_slip_m_s", "saturated_fraction", "peak_wheel_torque_nm",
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


def _mujoco_available() -> tuple[bool, str]:
    try:
        from pe_mujoco import mujoco_sim  # noqa: F401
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
    ran = _simulate(scenario, models, case_dir, res)
    eff = _effective(scenario, ran)
    if eff.capture_radius != scenario.capture_radius:
        out = run_to_dir(scenario, "kinematic", case_dir / "ideal", quiet=True)
        res.ideal = out["kinematic"]
    progress.update(1)
    trajs = _load(case_dir, ran) if (videos or recordings) else {}
    if recordings:
        progress.set_postfix_str(f"{scenario.name}: recording")
        try:
            from pe_mujoco.recording import record_run

            res.recording = record_run(eff, trajs, case_dir / "recording.rrd")
        except Exception as e:
            res.notes.append(f"recording skipped ({type(e).__name__}: {e})")
            print(f"note: {scenario.name}: {res.notes[-1]}", file=sys.stderr)
        progress.update(1)
    if videos:
        progress.set_postfix_str(f"{scenario.name}: video")
        key = "mujoco" if "mujoco" in trajs else "kinematic"
        try:
            from pe_mujoco.video import render_video

            name = "MuJoCo" if key == "mujoco" else "kinematic"
            res.video = render_video(eff, trajs[key], case_dir / f"{key}.mp4", model_name=name)
        except Exception as e:
            res.notes.append(f"video skipped ({type(e).__name__}: {e})")
            print(f"note: {scenario.name}: {res.notes[-1]}", file=sys.stderr)
        progress.update(1)
    return res


# --- the table --------------------------------------------------------------------------
def _get(d: dict[str, Any] | None, *keys: str) -> Any:
    for k in keys:
        if not isinstance(d, dict):
            return None
        d = d.get(k)
    return d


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
        "peak_lateral_slip_m_s": _get(mj, "peak_lateral_slip_m_s"),
        "saturated_fraction": _get(mj, "saturated_fraction"),
        "peak_wheel_torque_nm": _get(mj, "peak_wheel_torque_nm"),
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


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if not math.isfinite(x):
            return "n/a"
        return f"{x:.{digits}g}"
    return str(x)


def _bound(guaranteed: Any, evaluated: Any) -> str:
    """A bound: its value where it is a guarantee, (value) where only evaluated, else n/a."""
    if guaranteed is not None:
        return _fmt(guaranteed)
    if evaluated is not None:
        return f"({_fmt(evaluated)})"
    return "n/a"


def _pair(a: Any, b: Any) -> str:
    return f"{_fmt(a)} / {_fmt(b)}"


def _md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def write_summary(
    out: Path, rows: Sequence[dict[str, Any]], models: Sequence[str], seed: int
) -> tuple[Path, Path]:
    """Write ``out/summary.csv`` and ``out/summary.md``; returns their paths."""
    csv_path = out / "summary.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(CSV_COLUMNS))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in CSV_COLUMNS})
    md_path = out / "summary.md"
    md_path.write_text(summary_markdown(rows, models, seed))
    return md_path, csv_path


def summary_markdown(rows: Sequence[dict[str, Any]], models: Sequence[str], seed: int) -> str:
    """summary.md: outcome, range and angles, fidelity and physics tables, then the files."""
    lines = [
        "# pe-mujoco: the paper's cases, ideal (kinematic) vs physical (MuJoCo)",
        "",
        f"Models: {', '.join(models)}; seed {seed}. Units SI (m, s, rad). Pairs read "
        "kinematic / mujoco. A theorem's bound is a guarantee only where its sufficient "
        "conditions hold; values in parentheses are its formula evaluated although they do "
        "not (no guarantee); n/a: not applicable or not defined.",
        "",
        "## Outcome",
        "",
    ]
    lines += _md_table(
        ["case", "role", "conditions hold", "capture radius (m)", "status",
         "capture time (s)", "T2 (s)"],
        [
            [r["case"], _fmt(r["role"]), _fmt(r["conditions_hold"]), _fmt(r["capture_radius_m"]),
             f"{r['status_kinematic'] or 'n/a'} / {r['status_mujoco'] or 'n/a'}",
             _pair(r["capture_time_kinematic_s"], r["capture_time_mujoco_s"]),
             _bound(r["T2_s"], r["T2_evaluated_s"])]
            for r in rows
        ],
    )  # fmt: skip
    lines += ["", "## Range and angles", ""]
    lines += _md_table(
        ["case", "min range (m)", "max range (m)", "max-range bound (m)", "ρ_min (m)",
         "safety bound (m)", "δ end (rad)", "γ end (rad)"],
        [
            [r["case"], _pair(r["min_range_kinematic_m"], r["min_range_mujoco_m"]),
             _pair(r["max_range_kinematic_m"], r["max_range_mujoco_m"]),
             _bound(r["max_range_bound_m"], r["max_range_bound_evaluated_m"]),
             _fmt(r["rho_min_m"]),
             _bound(r["safety_lower_bound_m"], r["safety_lower_bound_evaluated_m"]),
             _pair(r["delta_end_kinematic_rad"], r["delta_end_mujoco_rad"]),
             _pair(r["gamma_end_kinematic_rad"], r["gamma_end_mujoco_rad"])]
            for r in rows
        ],
    )  # fmt: skip
    if "mujoco" in models:
        lines += ["", "## Fidelity and physics of the MuJoCo runs", ""]
        lines += _md_table(
            ["case", "capture-time ratio (mujoco/kin)", "max path error (m)",
             "max range difference (m)", "peak lateral slip (m/s)", "saturated fraction",
             "peak wheel torque (N m)"],
            [
                [r["case"], _fmt(r["capture_time_ratio"]), _fmt(r["max_path_error_m"]),
                 _fmt(r["range_max_diff_m"]), _fmt(r["peak_lateral_slip_m_s"]),
                 _fmt(r["saturated_fraction"]), _fmt(r["peak_wheel_torque_nm"])]
                for r in rows
            ],
        )  # fmt: skip
    ideal = [r for r in rows if r["ideal_status"] is not None]
    if ideal:
        lines += [
            "",
            "## The ideal closed loop at the scenario's own capture radius",
            "",
            "The tables above use MuJoCo's capture-radius floor (mujoco.min_capture_radius) "
            "for both models; this is the kinematic reference at the scenario's radius "
            "(`CASE/ideal/summary.json`).",
            "",
        ]
        lines += _md_table(
            ["case", "capture radius (m)", "status", "capture time (s)", "min range (m)",
             "max range (m)", "δ end (rad)", "γ end (rad)"],
            [
                [r["case"], _fmt(r["ideal_capture_radius_m"]), r["ideal_status"],
                 _fmt(r["ideal_capture_time_s"], 6), _fmt(r["ideal_min_range_m"]),
                 _fmt(r["ideal_max_range_m"]), _fmt(r["ideal_delta_end_rad"]),
                 _fmt(r["ideal_gamma_end_rad"])]
                for r in ideal
            ],
        )  # fmt: skip
    lines += ["", "## Files", ""]
    for r in rows:
        links = [f"[{name}]({r[name]})" for name in ("figure", "recording", "video") if r[name]]
        lines.append(f"- **{r['case']}**: " + (", ".join(links) or "no files"))
        if r["notes"]:
            lines.append(f"  - note: {r['notes']}")
    lines += [
        "",
        "Open a recording with `pe-mujoco view CASE/recording.rrd`. Per-model results: "
        "`CASE/<model>/summary.json`; fidelity: `CASE/comparison.json`.",
        "",
    ]
    return "\n".join(lines)


# --- entry point ------------------------------------------------------------------------
def reproduce(
    out: Path,
    cases: Sequence[str] = PAPER_CASES,
    models: str = "both",
    videos: bool = True,
    recordings: bool = True,
    seed: int = 0,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run ``cases`` (scenario names or .toml files) into the report folder ``out``.

    Args:
        out: report folder (created); see the module docstring for its layout.
        cases: scenarios to run (default the paper's four).
        models: "kinematic", "mujoco" or "both".
        videos: render each case's MP4 (offscreen OpenGL; at 30 frames/s and ~60 rendered
            frames/s on this CPU, ~50 s per 100 s of run).
        recordings: write each case's rerun recording.
        seed: the scenarios' seed (seeded opponents) and the MuJoCo runs'.
        progress: a tqdm bar on stderr.

    Returns the table's rows (dicts keyed by :data:`CSV_COLUMNS`). Falls back to the
    kinematic reference alone when the MuJoCo model is unavailable.
    """
    from tqdm import tqdm

    if models not in MODELS:
        raise ValueError(f"models={models!r}: allowed {MODELS}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    wanted = ("kinematic", "mujoco") if models == "both" else (models,)
    ok, why = (True, "") if "mujoco" not in wanted else _mujoco_available()
    if not ok:
        print(f"note: --model mujoco is unavailable ({why}); kinematic report only",
              file=sys.stderr)  # fmt: skip
        wanted = ("kinematic",)
        videos = False
    cases = list(cases)
    steps = len(cases) * (1 + bool(recordings) + bool(videos))
    results = []
    with tqdm(total=steps, desc="reproduce", unit="step", disable=not progress) as bar:
        for case in cases:
            scenario = get_scenario(case, {"seed": seed})
            res = _run_case(scenario, wanted, out / scenario.name, videos, recordings, bar)
            if not ok:
                res.notes.append(f"MuJoCo unavailable ({why})")
            results.append(res)
    rows = [case_row(r, out) for r in results]
    md, csv_path = write_summary(out, rows, wanted, seed)
    print(f"summary -> {md}, {csv_path}")
    return rows
