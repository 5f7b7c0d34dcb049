"""Falsification: the admissible input, the search plumbing, replay, resume, bad specs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import SHORT_PURSUIT_TOML

from controllers.strategies import KnotTurnRate
from pe_mujoco.cli.main import main
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.studies.falsify import falsify, load_spec
from pe_mujoco.studies.falsify.properties import Signals
from pe_mujoco.studies.falsify.search import run_search
from pe_mujoco.studies.falsify.spec import Problem
from pe_mujoco.studies.runs import run_model

SCENARIO = SHORT_PURSUIT_TOML


def _spec(tmp_path: Path, body: str, name: str = "spec") -> Path:
    (tmp_path / "base.toml").write_text(SCENARIO)
    p = tmp_path / f"{name}.toml"
    p.write_text('base = "base.toml"\n' + body)
    return p


SPEC = """
property = "capture-time"
budget = 16
population = 8
seed = 3
[input]
knots = 8
knot_dt = 2.0
"""


# --- 1. the parametrised input is admissible -------------------------------------------------
def test_every_decoded_input_is_admissible(tmp_path):
    """Points anywhere in R^D (far outside the box too) decode to inputs with |omega| <=
    omega_max at every time and the nominal speed; the batched form agrees."""
    problem = Problem(load_spec(_spec(tmp_path, SPEC + '\n[search]\n"ic.gamma0" = [-3, 3]\n')))
    rng = np.random.default_rng(0)
    t = np.linspace(-1.0, 40.0, 4001)
    opps, wmax = [], problem.omega_max
    for _ in range(200):
        x = rng.normal(0.0, 3.0, problem.dim)
        sc = problem.task(x, "kinematic").scenario
        opp = sc.make_opponent()
        v, w = opp.command(t, np.ones_like(t), t * 0, t * 0)
        assert np.all(np.abs(w) <= sc.omega_max) and sc.omega_max == wmax
        assert sc.opponent.speed == 1.0 and np.all(v == 1.0)
        assert opp.omega_bound <= sc.omega_max
        opps.append(opp)
    # a knot written by hand beyond the bound is saturated, linear interpolation too
    hand = KnotTurnRate(1.0, (5.0, -7.0, 0.3), 1.0, 2.0, "linear")
    assert np.abs(hand.omega(t)).max() == 2.0
    batch = KnotTurnRate.stack(opps)
    for tt in (0.0, 1.3, 7.99, 8.0, 100.0):
        _, wb = batch.command(np.full(len(opps), tt), None, None, None)
        assert np.array_equal(wb, [o.omega(tt) for o in opps])


# --- 2. the plumbing finds a known optimum --------------------------------------------------
class _Task:
    def __init__(self, x):
        self.scenario, self.seed, self.episode_id = None, 0, "synthetic"
        self.x = x


class _Synthetic:
    """A problem with the falsifier's interface; robustness ||x - x*||^2 - 0.25."""

    target = np.array([0.6, -0.4, 0.9, -0.8, 0.1])

    def __init__(self, population=12, seed=0):
        self.dim = 5
        self.spec = type("S", (), {"population": population, "seed": seed,
                                   "property": "synthetic"})()  # fmt: skip

    def task(self, x, model):
        return _Task(x)


def _synthetic_job(job):
    _, _, items = job
    rows = []
    for gen, idx, _sc, _seed, x, eid in items:
        r = float(np.sum((np.clip(x, -1, 1) - _Synthetic.target) ** 2) - 0.25)
        rows.append({"episode_id": eid, "generation": gen, "index": idx, "model": "k",
                     "robustness": r, "x": json.dumps([float(v) for v in x])})  # fmt: skip
    return rows


@pytest.mark.parametrize("optimizer", ["cma", "nevergrad"])
def test_search_finds_known_optimum(tmp_path, optimizer):
    res = run_search(_Synthetic(), "k", optimizer, 480, tmp_path / "t.csv", job_fn=_synthetic_job)
    rnd = run_search(_Synthetic(), "k", "random", 480, tmp_path / "r.csv", job_fn=_synthetic_job)
    assert len(res.rows) == 480
    best = res.ranked()[0]["robustness"]
    assert best < -0.25 + 5e-3  # the optimum is -0.25 at x*
    assert best < rnd.ranked()[0]["robustness"]


# --- 3. replay, 4. resume ---------------------------------------------------------------------
@pytest.mark.slow
def test_worst_case_replays_and_resume_equals_uninterrupted(tmp_path):
    spec = load_spec(_spec(tmp_path, SPEC))
    s1 = falsify(spec, tmp_path / "a", video=False, quiet=True)
    w = s1["models"]["kinematic"]["worst"]
    sc = get_scenario(tmp_path / "a" / w["scenario"])
    traj, _ = run_model(sc, "kinematic")
    again = Problem(spec).property.evaluate(sc, Signals.from_trajectory(traj))
    assert abs(again["robustness"] - w["robustness"]) <= 1e-9
    assert w["hypotheses_hold"] and 0 < w["robustness"] < 1
    # the written file is the searched candidate: the batch integrator agrees to ~1e-5
    assert abs(w["search_value"] - w["robustness"]) < 1e-3
    assert (tmp_path / "a" / "kinematic" / "worst" / "figure.png").is_file()
    assert (tmp_path / "a" / "convergence.png").is_file()
    # interrupted after 5 evaluations, then resumed: the same tables and the same worst case
    falsify(spec, tmp_path / "b", video=False, quiet=True, stop_after=5)
    rows = (tmp_path / "b" / "kinematic" / "cma.csv").read_text().splitlines()
    assert len(rows) == 1 + 5
    s2 = falsify(spec, tmp_path / "b", video=False, quiet=True)
    for f in ("cma.csv", "random.csv"):
        a = (tmp_path / "a" / "kinematic" / f).read_text().splitlines()
        b = (tmp_path / "b" / "kinematic" / f).read_text().splitlines()
        key = lambda r: r.split(",")[1:5]  # noqa: E731 - generation, index, model, robustness
        assert sorted(map(key, a)) == sorted(map(key, b))
    assert s2["models"]["kinematic"]["worst"] == w | {"scenario": w["scenario"]}


@pytest.mark.slow
def test_mujoco_worst_case_replays_exactly(tmp_path):
    body = SPEC.replace("budget = 16", "budget = 4").replace("population = 8", "population = 2")
    spec = load_spec(_spec(tmp_path, body + '\n[set]\nt_final = 4.0\n'), models=["mujoco"],
                     baseline=False)  # fmt: skip
    s = falsify(spec, tmp_path / "m", video=False, quiet=True)
    w = s["models"]["mujoco"]["worst"]
    sc = get_scenario(tmp_path / "m" / w["scenario"])
    traj, _ = run_model(sc, "mujoco", seed=sc.seed)
    again = Problem(spec).property.evaluate(sc, Signals.from_trajectory(traj))
    assert again["robustness"] == w["robustness"] == w["replayed_robustness"]
    assert math.isfinite(w["robustness"])


# --- 5. bad specs: one line, exit 2 -------------------------------------------------------------
@pytest.mark.parametrize(
    ("body", "args", "needle"),
    [
        ('property = "fastest-capture"\n', [], "property='fastest-capture'"),
        ('property = "capture-time"\n[input]\nknots = 0\n', [], "empty search space"),
        ('property = "capture-time"\nbudget = 0\n', [], "budget=0"),
        ('property = "capture-time"\n', ["--budget", "-3"], "--budget -3"),
        ('property = "safety-lower"\n', [], "evasion guarantee"),
        ('property = "capture-time"\n[search]\nomega_max = [1, 2]\n', [], "search.omega_max"),
    ],
)
def test_bad_specs_one_line_exit_2(tmp_path, capsys, body, args, needle):
    p = _spec(tmp_path, body, "bad")
    rc = main(["falsify", str(p), "--out", str(tmp_path / "o"), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("pe-mujoco: error:")
    assert needle in err[0]
    assert not (tmp_path / "o").exists()


def test_stl_property_robustness_and_bad_formula(tmp_path, capsys):
    """property = 'stl': the search's value is rtamt's robustness of the formula on the run."""
    body = SPEC.replace(
        'property = "capture-time"', 'property = "stl"\nstl = "always (rho <= 3.5)"'
    )
    body = body.replace("budget = 16", "budget = 8").replace("population = 8", "population = 4")
    spec = load_spec(_spec(tmp_path, body), baseline=False)
    s = falsify(spec, tmp_path / "s", video=False, quiet=True)
    w = s["models"]["kinematic"]["worst"]
    traj, _ = run_model(get_scenario(tmp_path / "s" / w["scenario"]), "kinematic")
    assert abs(w["robustness"] - (3.5 - traj.rho.max())) < 1e-6  # always(rho <= c): c - max rho
    p = _spec(tmp_path, 'property = "stl"\nstl = "always (rhoo >= 1)"\n', "bad")
    assert main(["falsify", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "stl" in capsys.readouterr().err


def test_search_where_the_property_is_undefined_is_one_line_before_evaluating(
    tmp_path, capsys, monkeypatch
):
    """law.k searched down to where T2 is undefined (eta <= c0 omega_M/k: k <= 3.23 1/s with
    omega_M = 0.5): one line naming the key and the range where T2 exists, exit 2, nothing
    evaluated (the execution layer would raise) and nothing written."""
    from pe_mujoco.studies import execute

    def never(*a, **k):
        raise AssertionError("evaluated")

    monkeypatch.setattr(execute, "_run_kinematic", never)
    p = _spec(tmp_path, SPEC + '\n[search]\n"law.k" = [1.0, 10.0]\n', "undefined")
    rc = main(["falsify", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("pe-mujoco: error: search.law.k")
    edge = 0.5 / 0.15470053837925146  # c0 omega_M / eta_max(0.5): T2 exists above it
    assert f"within [{edge:.6g}, 10]" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("optimizer", ["cma", "cma-centre"])
def test_search_reaches_the_closed_form_worst_case_beyond_its_start(tmp_path, optimizer):
    """experiments/studies/falsify_known_worst.toml: rho0 in [3, 8] m, delta0, gamma0 free, an
    evader in straight flight. The straight chase from the far edge (delta0 = gamma0 = 0, so
    gamma_tilde0 = 0 and T1 = 0, eq. T1) closes at v_p - v_e = eps v_e (eqs. 3a, vp):
    T = (rho0 - r)/(eps v_e), T2 = 2 rho0/(eps v_e). The default optimiser, at a small budget,
    comes within 1e-4 of its robustness 1 - T/T2 from the centre it starts at (rho0 = 5.5 m,
    2.8e-4 above), in the search and in the reference re-evaluation that is reported; so
    does CMA-ES started from the centre alone (no edge points), in ~250 evaluations."""
    from pe_mujoco.studies.falsify.run import _worst

    root = Path(__file__).resolve().parents[1]
    spec = load_spec(root / "experiments" / "studies" / "falsify_known_worst.toml", budget=384)
    problem = Problem(spec)
    rho0, r = spec.search["ic.rho0"][1], problem.base.capture_radius
    eps, ve = problem.base.law.epsilon, problem.base.opponent.speed
    closed = 1.0 - ((rho0 - r) / (eps * ve)) / (2.0 * rho0 / (eps * ve))
    res = run_search(problem, "kinematic", optimizer, spec.budget, tmp_path / "t.csv")
    start = res.rows[0]["robustness"]
    assert start == pytest.approx(1.0 - (5.5 - r) / 11.0, abs=1e-6)  # the centre, first
    best = res.ranked()[0]["robustness"]
    assert abs(best - closed) < 1e-4 and best < start - 1e-4
    _sc, exact, _row = _worst(problem, res, "kinematic")
    assert abs(exact["robustness"] - closed) < 1e-4
