"""``reproduce``: the report folder, its table, and the kinematic fallback."""

from __future__ import annotations

import csv
import json

import pytest

from pe_mujoco.studies import reproduce as R
from pe_mujoco.studies.reproduce import CSV_COLUMNS, reproduce


def _csv(path):
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_one_case_both_models(tmp_path):
    rows = reproduce(tmp_path, ["pursuit-case1"], models="both", videos=False, progress=False)
    case = tmp_path / "pursuit-case1"
    for f in (
        "figure.png",
        "recording.rrd",
        "comparison.json",
        "kinematic/summary.json",
        "kinematic/trajectory.npz",
        "mujoco/summary.json",
        "mujoco/trajectory.npz",
    ):
        assert (case / f).is_file(), f
    assert not (case / "mujoco.mp4").exists()

    kin = json.loads((case / "kinematic" / "summary.json").read_text())
    mj = json.loads((case / "mujoco" / "summary.json").read_text())
    comp = json.loads((case / "comparison.json").read_text())
    (row,) = rows
    assert row["capture_time_kinematic_s"] == kin["capture_time"]
    assert row["capture_time_mujoco_s"] == mj["capture_time"]
    assert row["capture_time_ratio"] == comp["capture_time_ratio"]
    assert row["max_path_error_m"] == max(comp["pursuer_path_max_m"], comp["evader_path_max_m"])
    assert row["max_range_mujoco_m"] == mj["max_range"]
    assert row["gamma_end_kinematic_rad"] == kin["final"]["gamma"]
    # the paper's gains violate Theorem 2's k condition: no guaranteed T2 / max-range bound
    assert row["conditions_hold"] is False and row["T2_s"] is None
    assert row["max_range_bound_m"] is None and row["max_range_bound_evaluated_m"] > 15.0
    assert row["video"] is None and row["recording"] == "pursuit-case1/recording.rrd"
    # the ideal run at the scenario's own 0.01 m radius captures later than at MuJoCo's 0.1 m
    ideal = json.loads((case / "ideal" / "summary.json").read_text())
    assert row["ideal_capture_radius_m"] == ideal["capture_radius"] == 0.01
    assert row["ideal_capture_time_s"] == ideal["capture_time"] > kin["capture_time"]

    (csv_row,) = _csv(tmp_path / "summary.csv")
    assert list(csv_row) == list(CSV_COLUMNS)
    assert float(csv_row["capture_time_mujoco_s"]) == pytest.approx(mj["capture_time"])
    assert csv_row["T2_s"] == ""
    md = (tmp_path / "summary.md").read_text()
    assert "| pursuit-case1 | pursuit | fail: k = 0.1 <= c0*omega_M/eta = 24.96 |" in md
    assert "captured / captured" in md
    # fixed decimals, so the pair lines up; the reasons are written, not just "n/a"
    assert f"{kin['capture_time']:.4f} / {mj['capture_time']:.4f}" in md
    assert f"({kin['bounds_evaluated']['max_range_bound']:.1f}) formula only" in md
    assert "undefined: conditions fail" in md and "T2 (Theorem 2's capture-time bound)" in md
    assert f"{1000 * (0.1 - mj['min_range']):.1f} mm" in md  # why MuJoCo's min range < 0.1
    assert f"{comp['pursuer_path_max_m']:.3f} / {comp['pursuer_path_rms_m']:.3f}" in md
    assert "[figure](pursuit-case1/figure.png)" in md and "(index.html)" in md
    assert (tmp_path / "index.html").is_file()


def test_kinematic_report_when_mujoco_is_unavailable(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(R, "_mujoco_available", lambda: (False, "ImportError: test"))
    rows = reproduce(tmp_path, ["pursuit-case2"], models="both", progress=False)
    # the recording's cost, measured in this run, on the console (not in the report's files)
    out = capsys.readouterr().out
    assert "recordings: " in out and "(worst pursuit-case2, " in out
    assert "recordings" not in (tmp_path / "summary.md").read_text()
    case = tmp_path / "pursuit-case2"
    assert (case / "kinematic" / "summary.json").is_file()
    assert (case / "figure.png").is_file() and (case / "recording.rrd").is_file()
    assert not (case / "mujoco").exists() and not list(case.glob("*.mp4"))
    (row,) = rows
    assert row["status_kinematic"] == "captured" and row["status_mujoco"] is None
    assert "MuJoCo unavailable" in row["notes"]
    md = (tmp_path / "summary.md").read_text()
    assert "Fidelity" not in md and "MuJoCo unavailable" in md


def test_failed_mujoco_run_falls_back_to_kinematic(tmp_path, monkeypatch):
    from pe_mujoco.engines.mujoco import serial as mujoco_sim

    def boom(*args, **kwargs):
        raise RuntimeError("simulated failure")

    monkeypatch.setattr(mujoco_sim, "simulate_mujoco", boom)
    rows = reproduce(
        tmp_path, ["evasion-case1"], models="both", videos=False, recordings=False, progress=False
    )
    (row,) = rows
    assert row["status_kinematic"] == "time_limit" and row["status_mujoco"] is None
    assert "simulated failure" in row["notes"]
    assert (tmp_path / "evasion-case1" / "figure.png").is_file()
    assert _csv(tmp_path / "summary.csv")[0]["case"] == "evasion-case1"


def test_bad_models_value(tmp_path):
    with pytest.raises(ValueError, match="models"):
        reproduce(tmp_path, ["pursuit-case1"], models="ideal", progress=False)


def _short_cases(tmp_path, t_final: float = 1.5) -> list[str]:
    """pursuit-case1 and evasion-case1 cut to t_final seconds, as scenario files."""
    from pathlib import Path

    builtin = Path(R.__file__).resolve().parents[2] / "spec" / "builtin"
    paths = []
    for name in ("pursuit-case1", "evasion-case1"):
        text = (builtin / f"{name}.toml").read_text()
        text = text.replace(f'name = "{name}"', f'name = "short-{name}"')
        text = "\n".join(f"t_final = {t_final}" if ln.startswith("t_final") else ln
                         for ln in text.splitlines())  # fmt: skip
        path = tmp_path / f"short-{name}.toml"
        path.write_text(text)
        paths.append(str(path))
    return paths


def test_cases_in_worker_processes_write_the_same_bytes(tmp_path):
    """Two cases in two forked workers give the same report, file for file and byte for
    byte, as in this process (the rerun recordings aside: each holds its own id and time)."""
    cases = _short_cases(tmp_path)
    rows = {}
    for w in (1, 2):
        rows[w] = reproduce(tmp_path / f"w{w}", cases, videos=False, progress=False, workers=w)
    files = {
        w: {p.relative_to(tmp_path / f"w{w}"): p for p in (tmp_path / f"w{w}").rglob("*")
            if p.is_file()}
        for w in (1, 2)
    }  # fmt: skip
    assert files[1].keys() == files[2].keys() and len(files[1]) >= 16
    assert sum(p.suffix == ".rrd" for p in files[1]) == 2  # the recordings were written
    for rel, p in files[1].items():
        if rel.suffix != ".rrd":
            assert p.read_bytes() == files[2][rel].read_bytes(), rel
    assert rows[1] == rows[2] and [r["case"] for r in rows[2]] == [
        "short-pursuit-case1", "short-evasion-case1"]  # fmt: skip


def test_recording_overhead_line_sums_the_measured_times():
    sc = R.get_scenario("pursuit-case1")
    a = R.CaseResult(case="a", scenario=sc, simulate_s=2.0, record_s=0.05)
    b = R.CaseResult(case="b", scenario=sc, simulate_s=1.0, record_s=0.05)
    skipped = R.CaseResult(case="c", scenario=sc, simulate_s=1.0, record_s=None)
    line = R.recording_overhead_line([a, b, skipped])
    assert line == ("recordings: 0.10 s for 2 case(s), 3.3 % of the 3.0 s their runs and "
                    "figures took (worst b, 5.0 %)")  # fmt: skip
    assert R.recording_overhead_line([skipped]) is None
    # the first-use set-up is counted apart, and with videos the line says its times are
    # wall times on a thread beside the video
    line = R.recording_overhead_line([a, b], warm_s=0.5, videos=True)
    assert line.startswith("recordings: 0.10 s for 2 case(s), 3.3 % ")
    assert "set-up once before them 0.50 s" in line
    assert "beside each case's video" in line and "overhead.py" in line
    assert "video" not in R.recording_overhead_line([a, b], warm_s=0.5)


def test_warm_pays_the_first_use_once():
    """After recording.warm() a first recording in the process pays no import: pyarrow's
    pandas shim (where pandas is installed) and rerun's templates are loaded."""
    import subprocess
    import sys

    from pe_mujoco.outputs.recording import _TEMPLATES

    code = ("import sys; import pe_mujoco.outputs.recording as r; had = 'pandas' in "
            "sys.modules; r.warm(); import importlib.util as u; "
            "print(had, 'pandas' in sys.modules or u.find_spec('pandas') is None, "
            "r._descriptors.cache_info().currsize)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()  # fmt: skip
    assert out[0] == "False" and out[1] == "True" and int(out[2]) == len(_TEMPLATES)
