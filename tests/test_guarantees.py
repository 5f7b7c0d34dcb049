"""Verdicts of the theorems' guarantees: the pure comparisons, the hypotheses on the run, the
summary block, the console lines, and each kind of break (issue 9)."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from controllers.verdicts import capture_verdict, signal_verdict, speed_verdict
from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.theory.guarantees import guarantees_block, hypothesis_line, verdict_lines
from pe_mujoco.theory.summary import theorem_bounds

ROOT = Path(__file__).resolve().parents[1]
PURSUIT_T2 = str(ROOT / "experiments" / "examples" / "pursuit-theorem2-random.toml")
EVASION_T3 = str(ROOT / "experiments" / "examples" / "evasion-theorem3.toml")


# --- the pure comparisons against closed forms ------------------------------------------------
def test_signal_verdict_margin_worst_and_first_violation():
    t = np.linspace(0.0, 10.0, 1001)
    x = np.sin(t)  # max 1 at t = pi/2; above 0.5 first at t = pi/6
    v = signal_verdict("x", "x bound", t, x, 0.5, "<=", "m", applies=True)
    assert v.kind == "guarantee" and v.holds is False and v.within is False
    assert v.margin == pytest.approx(-0.5, abs=1e-4)
    assert v.worst_time == pytest.approx(math.pi / 2, abs=0.01)
    assert v.first_violation_time == pytest.approx(math.pi / 6, abs=0.01)
    assert v.value == pytest.approx(1.0, abs=1e-4) and v.bound == 0.5
    ok = signal_verdict("x", "x bound", t, x, 1.5, "<=", "m", applies=False)
    assert ok.kind == "comparison" and ok.holds is None and ok.within is True
    assert ok.first_violation_time is None and ok.margin == pytest.approx(0.5, abs=1e-4)
    lo = signal_verdict("x", "x floor", t, x, -1.0 - 1e-12, ">=", "m", applies=True)
    assert lo.holds is True  # within floating-point resolution of a tight bound


def test_capture_and_speed_verdicts():
    assert capture_verdict(10.0, 4.0, 4.0, True).margin == 6.0
    late = capture_verdict(10.0, None, 12.0, True)
    assert late.holds is False and late.first_violation_time == 10.0
    early = capture_verdict(10.0, None, 5.0, True)
    assert early.holds is None and "undecided" in early.note
    assert capture_verdict(None, 4.0, 4.0, True).kind == "unavailable"
    t = np.arange(5.0)
    v = speed_verdict(t, np.array([1.2, 1.3, 1.7, 1.4, 1.2]), 1.2, 1.2 * math.sqrt(2), True, "p")
    assert v.holds is False and v.first_violation_time == 2.0 and v.relation == "<="
    assert v.margin == pytest.approx(1.2 * math.sqrt(2) - 1.7)


# --- hypotheses and the summary block ----------------------------------------------------------
def test_paper_case_bounds_are_comparisons_with_reasons():
    s = get_scenario("pursuit-case1", {"t_final": 3.0})
    g = guarantees_block(s, simulate(s), theorem_bounds(s))
    assert g["theorem"] == "Theorem 2 (pursuit)" and g["applies"] is False
    assert any("k > c0*omega_M/eta" in r for r in g["reasons"])
    assert g["broken"] == []
    for v in g["verdicts"].values():
        assert v["holds"] is None and v["kind"] in ("comparison", "unavailable")
    assert g["verdicts"]["max_range"]["kind"] == "comparison"
    assert g["verdicts"]["capture_by_T2"]["kind"] == "unavailable"  # eta <= c0 omega_M/k
    json.dumps(g)  # serialisable


def test_theorem2_example_kinematic_every_guarantee_holds():
    s = get_scenario(PURSUIT_T2)
    traj = simulate(s)
    g = guarantees_block(s, traj, theorem_bounds(s))
    assert g["applies"] is True and g["reasons"] == []
    assert set(g["verdicts"]) == {
        "capture_by_T2",
        "max_range",
        "range_majorant",
        "gamma_tilde_majorant",
        "gamma_tilde_bound",
        "speed_bounds",
    }
    for name, v in g["verdicts"].items():
        assert v["holds"] is True, (name, v)
        assert v["margin"] >= -1e-9
    assert g["verdicts"]["capture_by_T2"]["margin"] == pytest.approx(
        g["verdicts"]["capture_by_T2"]["bound"] - traj.capture_time
    )
    env = g["realisability"]["envelope"]
    assert env["top_speed"] == pytest.approx(2.5) and env["turn_rate_limit"] == pytest.approx(12.5)
    # the law asks for far more turn rate than the robot has: stated, not hidden
    assert g["realisability"]["pursuer"]["peak_demanded_turn_rate"] > env["turn_rate_limit"]
    lines = verdict_lines("kinematic", g)
    assert len(lines) == 1 and "all 6 decided guarantees held" in lines[0]
    # the figure marks T2 (pe_mujoco.outputs.plots: a vertical line, or written off scale)
    from pe_mujoco.outputs.plots import figure_bounds, make_run_figure

    fb = figure_bounds(s, {"kinematic": traj})
    assert fb["T2"] == pytest.approx(g["verdicts"]["capture_by_T2"]["bound"])
    fig = make_run_figure({"kinematic": traj}, fb, "", {"kinematic": g})
    texts = [t.get_text() for t in fig.axes[1].texts]
    assert any(t.startswith("$T_2$") for t in texts)


def test_opponent_faster_than_omega_max_is_no_guarantee():
    over = {"opponent.kind": "bang-bang", "opponent.amplitude": 1.5, "t_final": 3.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = get_scenario(PURSUIT_T2, over)
    g = guarantees_block(s, simulate(s), theorem_bounds(s))
    assert g["applies"] is False
    h = g["hypotheses"]["opponent_turn_rate"]
    assert h["holds"] is False and h["value"] == pytest.approx(1.5) and h["limit"] == 1.0
    assert all(c for n, c in g["hypotheses"].items() if n.startswith(("c", "eta", "k")))
    assert all(v["holds"] is None for v in g["verdicts"].values())
    line = hypothesis_line("x", {"kinematic": g})
    assert line.startswith("warning: x (kinematic): Theorem 2 (pursuit) does not apply")
    assert "1.5 rad/s vs omega_M = 1 rad/s" in line and "\n" not in line


def test_opponent_speed_not_the_assumed_constant_is_no_guarantee():
    s = get_scenario(PURSUIT_T2, {"t_final": 1.0})
    traj = simulate(s)
    traj.cmd_evader[5:, 0] = 1.2  # the evader speeds up: the law's v_e is wrong
    g = guarantees_block(s, traj, theorem_bounds(s))
    assert g["applies"] is False
    assert g["hypotheses"]["opponent_speed_constant"]["holds"] is False


def test_too_fast_opponent_exceeds_an_evaluated_bound_as_a_comparison():
    # |omega_e| = 3 > omega_M = 1: the gamma_tilde majorant (its floor c0 omega_M/k) is exceeded,
    # and that is reported as a comparison, never as a broken guarantee
    over = {"opponent.kind": "bang-bang", "opponent.amplitude": 3.0, "opponent.period": 2.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = get_scenario(PURSUIT_T2, over)
    g = guarantees_block(s, simulate(s), theorem_bounds(s))
    v = g["verdicts"]["gamma_tilde_majorant"]
    assert v["kind"] == "comparison" and v["within"] is False and v["holds"] is None
    assert v["margin"] < -0.05 and v["first_violation_time"] is not None
    assert g["exceeded"] == ["gamma_tilde_majorant"] and g["broken"] == []
    line = verdict_lines("kinematic", g)[0]
    assert line.startswith("kinematic: gamma_tilde majorant exceeded (comparison, not a guarantee)")


@pytest.mark.slow
def test_mujoco_wheel_limit_forces_a_break_caused_by_saturation(tmp_path):
    from pe_mujoco.cli.main import main

    # An 11 rad/s wheel limit (1.1 m/s): the robots start at their saturated wheel speeds
    # (physics.planar_start), so the limit must bind over the run, not only at t = 0 (the
    # old start spun the evader's wheels at the unsaturated 153 rad/s demand and breached
    # at 0.79 s from that jolt).
    rrd = tmp_path / "run.rrd"
    rc = main(["run", EVASION_T3, "--model", "mujoco", "--set", "t_final=6.0",
               "--set", "mujoco.wheel_speed_limit_rad_s=11", "--plot",
               "--rrd", str(rrd), "--out", str(tmp_path)])  # fmt: skip
    assert rc == 0
    g = json.loads((tmp_path / "summary.json").read_text())["guarantees"]
    assert g["applies"] is True, g["reasons"]
    assert "safety_margin" in g["broken"]
    v = g["verdicts"]["safety_margin"]
    assert v["holds"] is False and v["first_violation_time"] is not None and v["margin"] < 0
    effects = {e["effect"]: e for e in g["causes"]["safety_margin"]["effects"]}
    assert effects["evader saturated"]["value"] > 50.0
    assert g["realisability"]["evader"]["saturated_fraction"] > 0.5
    assert g["realisability"]["evader"]["peak_demanded_turn_rate"] > 12.5
    lines = verdict_lines("mujoco", g)
    brk = [
        ln
        for ln in lines
        if ln.startswith("mujoco: safety margin rho > rho_min broken, assumption failed: ")
    ]
    assert len(brk) == 1 and "evader saturated" in brk[0] and " m at t = " in brk[0]
    assert "evader wheel saturation from 0.00 s" in brk[0]
    assert v["outcome"] == "assumption_failed" and g["counterexamples"] == []
    # the rerun recording: a WARN event at each first violation, with the console text, in
    # the run's event log (INFO: the start and the end)
    from pe_mujoco.outputs.recording import read_recording

    ev = read_recording(rrd, prefix="/events/mujoco")["/events/mujoco"]
    levels = [str(x) for x in np.ravel(ev["TextLog:level"])]
    texts = [str(x) for x in np.ravel(ev["TextLog:text"])]
    assert brk[0] in texts
    i = texts.index(brk[0])
    assert levels[i] == "WARN" and levels.count("INFO") == 2
    assert ev["sim_time"][i] == pytest.approx(v["first_violation_time"])
    assert list(ev["sim_time"]) == sorted(ev["sim_time"])
    # the figure: the violation marked on rho(t), the breach named a breach
    from pe_mujoco.outputs.plots import figure_bounds, make_run_figure
    from pe_mujoco.spec.trajectory import Trajectory

    traj = Trajectory.load(tmp_path / "trajectory.npz")
    s = get_scenario(EVASION_T3, {"t_final": 6.0, "mujoco.wheel_speed_limit_rad_s": 11.0})
    fig = make_run_figure({"mujoco": traj}, figure_bounds(s, {"mujoco": traj}), "",
                          {"mujoco": g})  # fmt: skip
    ax_xy, ax_rho = fig.axes[0], fig.axes[1]
    labels = [t.get_text() for t in ax_rho.get_legend().get_texts()]
    assert "safety margin rho > rho_min broken (assumption failed) (mujoco)" in labels
    assert any("breach" in t.get_text() for t in ax_xy.get_legend().get_texts())
    marks = [ln for ln in ax_rho.get_lines() if ln.get_marker() not in ("None", None, "")]
    assert any(ln.get_xdata()[0] == pytest.approx(v["first_violation_time"]) for ln in marks)
    assert (tmp_path / "figure.png").is_file()


def test_cli_prints_verdicts_and_one_hypothesis_line(tmp_path, capsys):
    from pe_mujoco.cli.main import main

    rc = main(
        [
            "run",
            "pursuit-case1",
            "--set",
            "t_final=2.0",
            "--set",
            "opponent.kind=bang-bang",
            "--set",
            "opponent.amplitude=3",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: pursuit-case1 (kinematic): ")
    assert "opponent's max |omega| (commanded) 3 rad/s" in err[0]
    assert "UserWarning" not in err[0]


SWEEP = """
name = "v"
base = "pursuit-case2"
models = ["kinematic"]
seeds = [0]
[set]
"gains.preset" = "conservative"
omega_max = 1.0
capture_radius = 0.1
t_final = 40.0
"ic.rho0" = 3.0
[grid]
"ic.gamma0" = [0.0, "pi/2", "pi"]
"""


def test_sweep_verdict_columns_match_the_trajectory_verdicts(tmp_path):
    """Streamed kinematic sweep margins equal those of simulate() + guarantees_block."""
    import textwrap

    from pe_mujoco.studies.sweep import load_spec, read_results, resolve, run_sweep

    p = tmp_path / "v.toml"
    p.write_text(textwrap.dedent(SWEEP))
    spec = load_spec(p)
    run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    cols = read_results(tmp_path / "out")
    assert (cols["theorem_applies"] == 1.0).all()
    assert (cols["assumptions_met"] == 1.0).all() and (cols["counterexamples"] == 0.0).all()
    for g in ("capture_by_T2", "max_range", "range_majorant", "gamma_tilde_majorant",
              "gamma_tilde_bound", "speed_bounds"):  # fmt: skip
        assert (cols[f"{g}_holds"] == 1.0).all(), g
    assert np.isnan(cols["safety_margin_holds"]).all()  # not a pursuit guarantee
    for _, t in resolve(spec):
        g = guarantees_block(t.scenario, simulate(t.scenario), theorem_bounds(t.scenario))
        j = int(np.flatnonzero(cols["episode_id"] == t.episode_id)[0])
        for name, v in g["verdicts"].items():
            if name == "capture_by_T2":
                tol = 1e-3  # s: RK4 vs DOP853 capture times
            else:
                tol = 2e-3 * max(1.0, abs(v["bound"]))
            assert cols[f"{name}_margin"][j] == pytest.approx(v["margin"], abs=tol), name
    # the report's table of guarantees kept, by model and by the swept parameter
    from pe_mujoco.studies.sweep.report import write_report

    md = (write_report(tmp_path / "out") / "report.md").read_text()
    assert "## Guarantees kept, by model\n" in md
    assert "## Guarantees kept, by model and ic.gamma0" in md
    assert "| kinematic | pursuit | 3 | 1 | 0 in 3 | 3/3 |" in md
