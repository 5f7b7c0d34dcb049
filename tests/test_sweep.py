"""Sweep specification, expansion, resume and backends (pe_mujoco.studies.sweep)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.cli.main import main
from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.spec.scenarios import ScenarioError
from pe_mujoco.studies.sweep import (
    Resolver,
    expand_params,
    load_spec,
    parse_spec,
    read_results,
    resolve,
    run_sweep,
)

SPEC = """
name = "t"
base = "pursuit-case2"
models = ["kinematic", "mujoco"]
seeds = [0, 1]
[set]
capture_radius = 0.1
t_final = 3.0
[grid]
"mujoco.floor_friction" = [0.3, 1.0]
[random]
n = 2
seed = 4
"ic.rho0" = { uniform = [1.0, 2.0] }
"ic.delta0" = { uniform = ["-pi", "pi"] }
"ic.gamma0" = { uniform = ["-pi", "pi"] }
"""


REPO = Path(__file__).resolve().parents[1]


def _spec(tmp_path, text=SPEC, name="t.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return load_spec(p)


def test_expansion_counts_and_axes(tmp_path):
    spec = _spec(tmp_path)
    params = expand_params(spec)
    assert len(params) == 2 * 2 * 2 * 2  # models x grid x samples x seeds
    assert set(spec.axes) == {"mujoco.floor_friction", "ic.rho0", "ic.delta0", "ic.gamma0",
                              "model", "seed"}  # fmt: skip
    assert expand_params(spec) == params  # seeded: stable


def test_initial_conditions_become_poses_eq2(tmp_path):
    """(rho0, delta0, gamma0, theta_e) -> poses whose polar errors are those values."""
    spec = _spec(tmp_path)
    r = Resolver(spec)
    for d0, g0, th in [(2.5, -3.0, 0.3), (-1.0, 3.1, -2.0), (math.pi, 0.0, 1.0)]:
        t = r({"model": "kinematic", "seed": 0, "ic.rho0": 4.0, "ic.delta0": d0,
               "ic.gamma0": g0, "ic.theta_e": th})  # fmt: skip
        rho, d, g = t.scenario.initial_errors
        assert rho == pytest.approx(4.0)
        assert math.remainder(d - d0, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        assert math.remainder(g - g0, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        assert t.scenario.evader.as_tuple() == (0.0, 0.0, th)


def test_conservative_preset_gives_T2(tmp_path):
    spec = _spec(tmp_path, SPEC.replace("[set]", '[set]\n"gains.preset" = "conservative"\n'
                                        'omega_max = 1.0'))  # fmt: skip
    t = Resolver(spec)({"model": "kinematic", "seed": 0})
    assert t.scenario.conditions().all_hold


@pytest.mark.parametrize(
    "text, match",
    [
        ('base = "pursuit-case2"\n[grid]\n"law.k" = []', "non-empty list"),
        ('base = "pursuit-case2"\nmodels = ["gazebo"]', "models"),
        ('base = "pursuit-case2"\n[grid]\n"ic.rho" = [1]', "ic.rho0"),
        ('base = "pursuit-case2"\n[random]\nn = 2\n"law.k" = {gauss = [1, 2]}', "uniform"),
        ('base = "pursuit-case2"\n[set]\n"episode.latency_steps" = 2', "mujoco"),
        (
            'base = "pursuit-case2"\nmodels = ["mujoco"]\n[set]\n"mujoco.floor_friction" = -1',
            "floor_friction",
        ),
        ('bas = "x"', "unknown key"),
    ],
)
def test_bad_specs_name_the_field(tmp_path, text, match):
    spec_path = tmp_path / "bad.toml"
    spec_path.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        spec = load_spec(spec_path)
        run_sweep(spec, tmp_path / "out", workers=1, progress=False)


def test_cli_error_is_one_line_exit_2(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text('base = "pursuit-case2"\n[grid]\n"law.k" = [-1.0]')
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pe-mujoco: error:") and "k" in err[0]


def test_kinematic_rows_match_simulate(tmp_path):
    """The sweep's batched kinematic capture times agree with simulate() to 1e-5."""
    text = SPEC.replace('models = ["kinematic", "mujoco"]', 'models = ["kinematic"]')
    spec = _spec(tmp_path, text
                 .replace("t_final = 3.0", "t_final = 40.0")
                 .replace("[1.0, 2.0]", "[3.0, 6.0]"))  # fmt: skip
    run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    cols = read_results(tmp_path / "out")
    assert cols["captured"].all()
    for _, t in resolve(spec)[:4]:
        ref = simulate(t.scenario)
        j = int(np.flatnonzero(cols["episode_id"] == t.episode_id)[0])
        assert cols["capture_time"][j] == pytest.approx(ref.capture_time, rel=1e-5)


def _rows(path):
    cols = read_results(path)
    order = np.argsort(cols["episode_id"])
    return {k: v[order] for k, v in cols.items() if k != "wall_time_s"}


def _assert_same(a, b):
    assert set(a) == set(b)
    for k in a:
        if a[k].dtype.kind == "f":
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            assert list(a[k]) == list(b[k]), k


def test_interrupted_sweep_resumes_without_loss_or_repeat(tmp_path):
    spec = _spec(tmp_path)
    full = tmp_path / "full"
    run_sweep(spec, full, workers=1, progress=False)
    part = tmp_path / "part"
    rep = run_sweep(spec, part, workers=1, progress=False, limit=5)  # stops like an interrupt
    assert rep.n_run == 5
    first = (part / "results.csv").read_text().splitlines()
    # a run killed mid-write leaves a torn last line: it is dropped, not kept
    with open(part / "results.csv", "a") as f:
        f.write("deadbeef,t,kinem")
    rep = run_sweep(spec, part, workers=2, progress=False)
    assert rep.n_skipped == 5 and rep.n_run == rep.n_total - 5
    lines = (part / "results.csv").read_text().splitlines()
    assert lines[: len(first)] == first  # finished rows untouched
    ids = read_results(part)["episode_id"]
    assert len(ids) == len(set(ids)) == rep.n_total
    _assert_same(_rows(full), _rows(part))
    rep = run_sweep(spec, part, workers=1, progress=False)  # nothing left
    assert rep.n_run == 0


def test_failed_episode_is_recorded_and_sweep_goes_on(tmp_path, monkeypatch):
    from pe_mujoco.studies.sweep import execute as sw

    def flaky(real):
        def run(tasks):
            if any(t.scenario.seed == 1 for t in tasks):
                raise RuntimeError("boom")
            return real(tasks)

        return run

    for name in ("_run_kinematic", "_run_kinematic_serial"):  # batched and serial groups
        monkeypatch.setattr(sw, name, flaky(getattr(sw, name)))
    spec = _spec(
        tmp_path, SPEC.replace('models = ["kinematic", "mujoco"]', 'models = ["kinematic"]')
    )
    run_sweep(spec, tmp_path / "o", workers=1, progress=False)
    cols = read_results(tmp_path / "o")
    err = cols["status"] == "error"
    assert err.sum() == 4 and (cols["seed"][err] == 1).all()
    assert all("boom" in m for m in cols["message"][err])
    assert (cols["status"][~err] != "error").all()


def test_cli_sweep_and_report(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(SPEC)
    out = tmp_path / "o"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert main(["report", str(out)]) == 0
    assert (out / "report" / "report.md").exists()
    assert (out / "results.parquet").exists()


def test_parquet_matches_csv(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    spec = _spec(tmp_path)
    run_sweep(spec, tmp_path / "o", workers=1, progress=False)
    t = pq.read_table(tmp_path / "o" / "results.parquet")
    cols = read_results(tmp_path / "o")
    assert t.num_rows == len(cols["episode_id"])
    np.testing.assert_array_equal(t.column("capture_time").to_numpy(), cols["capture_time"])


@pytest.mark.slow
def test_ray_backend_gives_the_local_table(tmp_path):
    ray = pytest.importorskip("ray", reason="Ray not installed (pip install 'pe-mujoco[ray]')")
    spec = _spec(tmp_path, SPEC.replace("seeds = [0, 1]", "seeds = [0]"))
    run_sweep(spec, tmp_path / "local", workers=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_sweep(spec, tmp_path / "ray", backend="ray", workers=2, progress=False)
    finally:
        ray.shutdown()
    _assert_same(_rows(tmp_path / "local"), _rows(tmp_path / "ray"))


@pytest.mark.parametrize("study", ["slip", "actuators", "globality", "baseline"])
def test_shipped_studies_smoke(tmp_path, study):
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "experiments" / "studies" / f"{study}.toml"
    spec = load_spec(path, smoke=True)
    rep = run_sweep(spec, tmp_path / study, workers=1, progress=False)
    assert rep.n_run == rep.n_total > 0
    cols = read_results(tmp_path / study)
    assert not np.isin(cols["status"], ["error", "diverged"]).any()
    assert parse_spec  # the full spec parses too
    assert len(expand_params(load_spec(path))) > rep.n_total


@pytest.mark.slow
def test_ctrl_c_stops_promptly_and_resume_completes(tmp_path):
    """A real SIGINT to a running `pe-mujoco sweep` (2 workers): it exits within seconds, the
    rows written so far are intact, and the same command then finishes the sweep with every
    episode exactly once."""
    import signal
    import subprocess
    import sys
    import time

    text = (REPO / "experiments" / "studies" / "globality.toml").read_text()
    text = text.replace('models = ["kinematic", "mujoco"]', 'models = ["mujoco"]')
    text = text.replace('"law.kind" = ["global", "half-global"]', '"law.kind" = ["global"]')
    # shorter episodes (rho0 2 m, t_final 10 s): the first rows come within seconds even on a
    # loaded machine, and the resume stays short
    text = text.replace("t_final = 40.0", "t_final = 10.0").replace(
        '"ic.rho0" = 5.0', '"ic.rho0" = 2.0'
    )
    spec = tmp_path / "globality_mujoco.toml"
    spec.write_text(text)
    out = tmp_path / "sw"
    cmd = [sys.executable, "-m", "pe_mujoco.cli.main", "sweep", str(spec), "--out", str(out),
           "--workers", "2"]  # fmt: skip

    # SIGINT as a terminal delivers it, even where the test runner was started in the
    # background (``cmd &`` runs with SIGINT ignored, and children inherit that)
    def default_sigint():
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         preexec_fn=default_sigint)  # fmt: skip
    csv_path = out / "results.csv"
    deadline = time.time() + 240
    while time.time() < deadline and p.poll() is None:
        if csv_path.exists() and len(csv_path.read_text().splitlines()) > 1:
            break
        time.sleep(0.1)
    assert p.poll() is None, "the sweep finished before it could be interrupted"
    assert csv_path.exists() and len(csv_path.read_text().splitlines()) > 1, "no row in 240 s"
    p.send_signal(signal.SIGINT)
    t0 = time.time()
    p.wait(timeout=20)
    assert time.time() - t0 < 10
    assert "interrupted" in p.stderr.read()
    n_first = len(read_results(out)["episode_id"])
    assert n_first >= 1
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    ids = read_results(out)["episode_id"]
    assert len(ids) == len(set(ids)) == 144 > n_first
