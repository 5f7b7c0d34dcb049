"""One contract, generated from the registries: every registered law (in each of its roles)
against every registered opponent (with its ``example`` parameters), on every robot (the
folders of models/), runs in every engine (the kinematic reference, the serial and batched
MuJoCo kernels, the composer task, a sweep row), each episode under a wall-clock budget; every
physical metric comes out finite in every MuJoCo engine; batched rows equal serial runs to the
bit, sweep rows equal the run service's.

A new law, opponent, metric or robot needs no edit here: one registry entry (or one robot
folder) puts it in this grid."""

from __future__ import annotations

import math
import signal
import time
from contextlib import contextmanager

import numpy as np
import pytest

from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch
from pe_mujoco.engines.mujoco.serial import Episode, physical_summary
from pe_mujoco.engines.mujoco.tasks import law_policy, load
from pe_mujoco.spec.metrics import PHYSICAL_METRICS
from pe_mujoco.spec.registry import LAWS, OPPONENTS
from pe_mujoco.spec.robots import DEFAULT_ROBOT, ROBOTS
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.studies.runs import run_model
from pe_mujoco.studies.sweep import read_results, resolve, run_sweep
from pe_mujoco.studies.sweep.spec import load_spec

#: Wall-clock budget of one short episode in one engine (s). Generous on a loaded 2-core
#: machine: it catches a hang (an integrator chattering on a state-dependent switch), not a
#: slowdown (bench scripts measure speed).
BUDGET_S = 60.0
BASES = {"pursuit": "pursuit-case2", "evasion": "evasion-case1"}
#: 2 s episodes that capture at MuJoCo's floor radius or run to their end; every example's
#: switches fall inside
SHORT = {"t_final": 2.0, "capture_radius": 0.1}
CASES = [
    (role, law, opp) for law, entry in LAWS.items() for role in entry.roles for opp in OPPONENTS
]


@contextmanager
def budget(what: str, seconds: float = BUDGET_S):
    """Fail (not hang) when the block runs past ``seconds`` of wall clock."""

    def expired(signum, frame):
        raise TimeoutError(f"{what}: over the {seconds:g} s budget of one episode")

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


def _scenario(role: str, law: str, opp: str, **extra):
    return get_scenario(
        BASES[role],
        {**SHORT, "law.kind": law, "opponent.kind": opp, **OPPONENTS[opp].example, **extra},
    )


def test_the_grid_covers_every_registered_law_role_and_opponent():
    assert {(r, law) for r, law, _ in CASES} == {(r, k) for k, e in LAWS.items() for r in e.roles}
    assert {o for *_, o in CASES} == set(OPPONENTS)
    for role, law, opp in CASES:  # every example is a valid, admissible scenario
        sc = _scenario(role, law, opp)
        assert sc.make_opponent().omega_bound <= sc.omega_max + 1e-12


@pytest.mark.parametrize(("role", "law", "opp"), CASES)
def test_kinematic_engine(role, law, opp):
    sc = _scenario(role, law, opp)
    with budget(f"kinematic {role}/{law}/{opp}"):
        tr = simulate(sc)
    assert tr.status in ("captured", "time_limit", "safety_breach")
    assert np.all(np.isfinite(tr.rho)) and tr.t[-1] <= sc.t_final + 1e-12


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("role", sorted(BASES))
def test_mujoco_engines_agree_for_every_law_and_opponent(role, robot):
    """Serial kernel, batched kernel (one batch of the whole grid) and composer task."""
    cases = [c for c in CASES if c[0] == role]
    scs = [_scenario(*c, **{"mujoco.robot": robot}) for c in cases]
    t0 = time.perf_counter()
    with budget(f"batch of {len(scs)} {role} episodes", BUDGET_S * len(scs)):
        rows = run_batch([BatchEpisode(s, seed=5) for s in scs])
    per_episode = (time.perf_counter() - t0) / len(scs)
    assert per_episode < BUDGET_S
    for case, sc, row in zip(cases, scs, rows, strict=True):
        with budget(f"serial {case}"):
            tr = Episode(sc, seed=5).run()
        ps = physical_summary(tr)
        for key in PHYSICAL_METRICS:  # every registered metric, in both kernels
            assert math.isfinite(ps[key]) and row[key] == ps[key], (case, key)
        assert row["status"] == tr.status, case
        assert (row["min_range"], row["max_range"]) == (tr.rho.min(), tr.rho.max()), case
        assert (row["final_delta"], row["final_gamma"]) == (tr.delta[-1], tr.gamma[-1]), case
        with budget(f"composer task {case}"):
            env = load(BASES[role], overrides={**SHORT, "law.kind": case[1],
                                               "opponent.kind": case[2], "mujoco.robot": robot,
                                               **OPPONENTS[case[2]].example}, seed=5)  # fmt: skip
            policy = law_policy(env)
            ts = env.reset()
            while not ts.last():
                ts = env.step(policy(ts))
        assert env.task.status == tr.status and env.task.steps == len(tr.t) - 1, case
        assert env.task.true_polar_errors == pytest.approx(
            (tr.rho[-1], tr.delta[-1], tr.gamma[-1]), abs=1e-9
        ), case


def _union_of_examples() -> dict:
    """Every opponent's example parameters in one [set] table (each kind reads its own)."""
    out: dict = {}
    for opp, entry in OPPONENTS.items():
        for k, v in entry.example.items():
            assert out.setdefault(k, v) == v, f"{opp}'s example sets {k} as another kind does"
    return out


def _toml(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v).replace("(", "[").replace(")", "]")


@pytest.mark.parametrize("role", sorted(BASES))
def test_every_law_opponent_and_robot_gives_a_sweep_row_equal_to_its_run(role, tmp_path):
    laws = [k for k, e in LAWS.items() if role in e.roles]
    sets = {**SHORT, **_union_of_examples()}
    text = (
        f'name = "contract-{role}"\nbase = "{BASES[role]}"\nmodels = ["kinematic", "mujoco"]\n'
        "seeds = [5]\n[set]\n"
        + "".join(f'"{k}" = {_toml(v)}\n' for k, v in sets.items())
        + "[grid]\n"
        + f'"law.kind" = {_toml(laws)}\n"opponent.kind" = {_toml(list(OPPONENTS))}\n'
        + f'"mujoco.robot" = {_toml(list(ROBOTS))}\n'
    )
    (tmp_path / "spec.toml").write_text(text)
    spec = load_spec(tmp_path / "spec.toml")
    tasks = [t for _, t in resolve(spec)]
    # the robot leaves a kinematic episode's id alone only where it is the default: the
    # kinematic reference has no robot, but its realisability envelope is the robot's
    assert len(tasks) == 2 * len(laws) * len(OPPONENTS) * len(ROBOTS)
    assert {t.scenario.mujoco.robot for t in tasks} == set(ROBOTS) and DEFAULT_ROBOT in ROBOTS
    with budget(f"sweep of {len(tasks)} episodes", BUDGET_S * len(tasks)):
        run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    cols = read_results(tmp_path / "out")
    assert sorted(cols["episode_id"]) == sorted(t.episode_id for t in tasks)
    assert not np.isin(cols["status"], ["error", "diverged"]).any()
    for t in tasks:
        j = int(np.flatnonzero(cols["episode_id"] == t.episode_id)[0])
        _, s = run_model(t.scenario, t.model, seed=t.seed)  # what `pe-mujoco run` runs
        assert cols["status"][j] == s["status"], (t.model, t.scenario.law.kind)
        tol = 0.0 if t.model == "mujoco" else 1e-9  # kinematic rows integrate in batches
        for col in ("min_range", "max_range"):
            assert cols[col][j] == pytest.approx(s[col], rel=tol, abs=tol), (t.model, col)
        if t.model == "mujoco":
            for key in PHYSICAL_METRICS:
                assert cols[key][j] == s[key], key


def test_a_new_metric_of_any_series_is_one_entry(monkeypatch):
    """A metric added to PHYSICAL_METRICS, of any series the kernels log, in either reduction,
    works in the batched kernel with no other edit and equals the serial run's to the bit."""
    from pe_mujoco.engines.mujoco.series import SERIES
    from pe_mujoco.spec import metrics

    added = {f"added_{red}_{name}": metrics.Metric(name, red, "-", "a metric added later")
             for name in SERIES for red in ("peak_abs", "fraction")}  # fmt: skip
    for key, m in added.items():
        monkeypatch.setitem(metrics.PHYSICAL_METRICS, key, m)
    sc = _scenario("pursuit", "global", "bang-bang")
    (row,) = run_batch([BatchEpisode(sc, seed=5)])
    ps = physical_summary(Episode(sc, seed=5).run())
    for key in added:
        assert math.isfinite(row[key]) and row[key] == ps[key], key


def test_every_metric_reaches_the_reproduce_table_and_the_sweep_report():
    """reproduce and report take their metric columns from PHYSICAL_METRICS, not a list."""
    import inspect

    from pe_mujoco.studies import reproduce
    from pe_mujoco.studies.sweep import report

    assert set(PHYSICAL_METRICS) <= set(reproduce.CSV_COLUMNS)
    for name in PHYSICAL_METRICS:  # named nowhere by hand
        assert f'"{name}"' not in inspect.getsource(reproduce)
        assert f'"{name}"' not in inspect.getsource(report)
