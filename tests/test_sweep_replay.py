"""Every MuJoCo sweep row replays with `pe-mujoco run` to the same status and numbers."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.cli.main import main
from pe_mujoco.spec.metrics import PHYSICAL_METRICS
from pe_mujoco.spec.trajectory import Trajectory
from pe_mujoco.studies.runs import run_model
from pe_mujoco.studies.sweep import load_spec, read_results, resolve, run_sweep

REPO = Path(__file__).resolve().parents[1]

#: Three laws from favourable and unfavourable headings (the half-global law outside its
#: domain), with seeded pose noise and actuation latency on.
SPEC = """
name = "replay"
base = "pursuit-case2"
models = ["mujoco"]
seeds = [3]
[set]
capture_radius = 0.3
t_final = 2.5
"ic.rho0" = 1.5
"ic.delta0" = "pi"
"mujoco.pose_noise_m" = 0.02
"mujoco.heading_noise_rad" = 0.02
"mujoco.latency_steps" = 2
[grid]
"law.kind" = ["global", "half-global", "pure-pursuit"]
"ic.gamma0" = ["-2*pi/3", "pi/6", "5*pi/6"]
"""


def _same(a: float, b) -> bool:
    b = math.nan if b is None else float(b)
    return a == b or (math.isnan(a) and math.isnan(b))


def test_mujoco_sweep_rows_replay_with_run(tmp_path, capsys):
    p = tmp_path / "replay.toml"
    p.write_text(textwrap.dedent(SPEC))
    spec = load_spec(p)
    run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    cols = read_results(tmp_path / "out")
    assert len(cols["episode_id"]) == 9
    statuses = set()
    for _, t in resolve(spec):
        j = int(np.flatnonzero(cols["episode_id"] == t.episode_id)[0])
        traj, s = run_model(t.scenario, "mujoco", seed=t.seed)  # what `pe-mujoco run` runs
        statuses.add(s["status"])
        assert cols["status"][j] == s["status"], t.scenario.law.kind
        assert _same(cols["capture_time"][j], s["capture_time"])
        assert cols["end_time"][j] == s["duration"] == traj.t[-1]
        assert (cols["min_range"][j], cols["max_range"][j]) == (s["min_range"], s["max_range"])
        assert (cols["delta_end"][j], cols["gamma_end"][j]) == (traj.delta[-1], traj.gamma[-1])
        for key in PHYSICAL_METRICS:
            assert cols[key][j] == s[key], key
    assert statuses == {"captured", "time_limit"}  # both outcomes are replayed
    # one row through the command line: the half-global law from gamma0 = 5 pi / 6, the
    # resolved poses (the ic.* keys are the sweep's) and the spec's other keys as --set
    tasks = {t.episode_id: t for _, t in resolve(spec)}
    j = int(np.flatnonzero((cols["law"] == "half-global") & (cols["gamma0"] > 2.0))[0])
    sc = tasks[cols["episode_id"][j]].scenario
    sets = [f"{k}={v}" for k, v in spec.fixed.items() if not k.startswith("ic.")]
    sets += [f"{r}.{a}={getattr(getattr(sc, r), a)!r}" for r in ("pursuer", "evader")
             for a in ("x", "y", "theta")]  # fmt: skip
    sets.append("law.kind=half-global")
    out = tmp_path / "run"
    args = ["run", "pursuit-case2", "--model", "mujoco", "--seed", str(int(cols["seed"][j]))]
    main([*args, *(a for kv in sets for a in ("--set", kv)), "--out", str(out)])
    capsys.readouterr()
    s = json.loads((out / "summary.json").read_text())
    traj = Trajectory.load(out / "trajectory.npz")
    assert cols["status"][j] == s["status"]
    assert _same(cols["capture_time"][j], s["capture_time"])
    assert (cols["min_range"][j], cols["delta_end"][j]) == (s["min_range"], traj.delta[-1])
    assert cols["peak_wheel_torque_nm"][j] == s["peak_wheel_torque_nm"]


def test_replay_command_reruns_a_row_from_its_id(tmp_path, capsys):
    """`pe-mujoco replay FOLDER ID` (and SPEC.toml ID, and an id prefix) runs the row's
    episode: same status and numbers as the row, and a scenario.toml that `run` takes."""
    p = tmp_path / "replay.toml"
    p.write_text(textwrap.dedent(SPEC).replace('["global", "half-global", "pure-pursuit"]',
                                               '["half-global"]'))  # fmt: skip
    spec = load_spec(p)
    run_sweep(spec, tmp_path / "sw", workers=1, progress=False)
    cols = read_results(tmp_path / "sw")
    j = int(np.argmax(cols["gamma0"]))  # 5 pi / 6: outside the half-global law's domain
    eid = str(cols["episode_id"][j])
    for source, given, out in ((tmp_path / "sw", eid, "a"), (p, eid[:8], "b")):
        assert main(["replay", str(source), given, "--out", str(tmp_path / out)]) == 0
        s = json.loads((tmp_path / out / "summary.json").read_text())
        assert cols["status"][j] == s["status"]
        assert _same(cols["capture_time"][j], s["capture_time"])
        assert (cols["min_range"][j], cols["max_range"][j]) == (s["min_range"], s["max_range"])
    assert f"episode {eid}, model mujoco, seed 3" in capsys.readouterr().out
    # the written scenario file runs to the same numbers with `pe-mujoco run`
    out = tmp_path / "c"
    main(["run", str(tmp_path / "a" / "scenario.toml"), "--model", "mujoco", "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert (cols["min_range"][j], cols["max_range"][j]) == (s["min_range"], s["max_range"])
    # an id that is not the sweep's is one line, exit 2
    capsys.readouterr()
    assert main(["replay", str(p), "0123456789abcdef"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not among the 3 episodes" in err[0], err


#: The committed study tables (experiments/studies/figures/NAME/results.csv) and their specs.
COMMITTED = sorted(
    p.parent.name for p in (REPO / "experiments" / "studies" / "figures").glob("*/results.csv")
)


@pytest.mark.slow
@pytest.mark.parametrize("study", COMMITTED)
def test_committed_study_rows_replay_on_the_current_code(study):
    """Rows of every committed study table, sampled (seeded), resolve from the study's spec
    by their id and replay with `pe-mujoco run`'s service: MuJoCo rows to the bit, kinematic
    rows to 1e-5 relative in capture time, the stated accuracy of the sweep's batched RK4
    integrator against `run`'s DOP853 (pe_mujoco.engines.kinematic.simulate_batch), and to
    2 mm in the range extremes, which the batch takes on its accepted steps where `run`
    locates them on the dense output (measured: up to 1.2 mm, an early maximum)."""
    from pe_mujoco.studies.sweep.table import read_results as read_table

    spec = load_spec(REPO / "experiments" / "studies" / f"{study}.toml")
    cols = read_table(REPO / "experiments" / "studies" / "figures" / study)
    tasks = {t.episode_id: t for _, t in resolve(spec)}
    assert set(cols["episode_id"]) <= set(tasks), "rows whose ids no longer resolve: re-run"
    rng = np.random.default_rng(0)
    for model in sorted(set(cols["model"])):
        js = np.flatnonzero(cols["model"] == model)
        js = js[np.argsort(cols["end_time"][js])[: max(1, len(js) // 4)]]  # the shorter rows
        for j in rng.choice(js, size=min(2, len(js)), replace=False):
            t = tasks[cols["episode_id"][j]]
            _, s = run_model(t.scenario, t.model, seed=t.seed)
            tol = 0.0 if model == "mujoco" else 1e-5
            range_tol = 0.0 if model == "mujoco" else 2e-3  # m
            assert cols["status"][j] == s["status"], (study, t.episode_id)
            for col, key in (("min_range", "min_range"), ("max_range", "max_range"),
                             ("capture_time", "capture_time")):  # fmt: skip
                got = math.nan if s[key] is None else s[key]
                atol = tol if col == "capture_time" else range_tol
                assert math.isclose(cols[col][j], got, rel_tol=tol, abs_tol=atol) or (
                    math.isnan(cols[col][j]) and math.isnan(got)
                ), (study, t.episode_id, col, cols[col][j], got)


@pytest.mark.slow
def test_globality_rows_that_differed_replay_exactly():
    """The half-global globality episodes whose batched rows differed from the serial run
    before the batch ran the serial controller (40 s each: two changed outcome, one capture
    time moved by 0.87 s) now replay to the bit."""
    from pe_mujoco.studies.sweep import execute

    spec = load_spec(REPO / "experiments" / "studies" / "globality.toml")
    picked = {("-2*pi/3", "-5*pi/6"), ("-2*pi/3", "-2*pi/3"), ("-5*pi/6", "-5*pi/6")}
    tasks = [t for p, t in resolve(spec) if t.model == "mujoco" and p["law.kind"] == "half-global"
             and (p["ic.delta0"], p["ic.gamma0"]) in picked]  # fmt: skip
    assert len(tasks) == 3
    rows = dict(execute.run_task(("mujoco", tasks, 1)))  # the sweep's batched worker
    for t in tasks:
        r = rows[t.episode_id]
        traj, s = run_model(t.scenario, "mujoco", seed=t.seed)
        assert r["status"] == s["status"]
        assert _same(r["event_time"] if r["captured"] else math.nan, s["capture_time"])
        assert (r["min_range"], r["final_delta"]) == (s["min_range"], traj.delta[-1])
