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
from pe_mujoco.engines.mujoco.batch_series import EpisodeSeries
from pe_mujoco.engines.mujoco.serial import Episode, physical_summary
from pe_mujoco.engines.mujoco.series import SERIES
from pe_mujoco.engines.mujoco.tasks import law_policy, load
from pe_mujoco.spec.metrics import PHYSICAL_METRICS
from pe_mujoco.spec.registry import LAWS, OPPONENTS
from pe_mujoco.spec.robots import DEFAULT_ROBOT, ROBOTS
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.studies.runs import run_model
from pe_mujoco.studies.sweep import read_results, resolve, run_sweep
from pe_mujoco.studies.sweep.spec import load_spec
from pe_mujoco.theory.guarantees import GUARANTEE_COLUMNS, row_columns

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
    kept: dict[int, object] = {}  # the batch's rebuilt series of each episode (EpisodeSeries)
    hook = EpisodeSeries(list(SERIES), lambda sc, tr: kept.setdefault(len(kept), tr) and {})
    with budget(f"batch of {len(scs)} {role} episodes", BUDGET_S * len(scs)):
        rows = run_batch([BatchEpisode(s, seed=5) for s in scs], hooks=[hook])
    per_episode = (time.perf_counter() - t0) / len(scs)
    assert per_episode < BUDGET_S
    for case, sc, row in zip(cases, scs, rows, strict=True):
        with budget(f"serial {case}"):
            tr = Episode(sc, seed=5).run()
        ps = physical_summary(tr)
        for key in PHYSICAL_METRICS:  # every registered metric, in both kernels
            assert math.isfinite(ps[key]) and row[key] == ps[key], (case, key)
        assert row["status"] == tr.status, case
        # the series a batch hands its hooks are the serial kernel's, to the bit
        (bt,) = [b for b in kept.values() if b.meta["scenario"] == sc.name
                 and len(b.t) == len(tr.t) and np.array_equal(b.rho, tr.rho)]  # fmt: skip
        for key in ("t", "delta", "gamma", "cmd_pursuer", "cmd_evader", "reorientation_error"):
            assert np.array_equal(getattr(bt, key), getattr(tr, key), equal_nan=True), (case, key)
        for key, x in bt.extra.items():
            assert np.array_equal(x, tr.extra[key], equal_nan=True), (case, key)
        assert (bt.status, bt.captured, bt.capture_time) == (tr.status, tr.captured,
                                                             tr.capture_time), case  # fmt: skip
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
            # the verdict columns are the run's summary.json judgement, not a static check
            want = row_columns(t.scenario, _raw_of_summary(s), t.model)
            for col in GUARANTEE_COLUMNS:
                assert _same(cols[col][j], want[col]), (t.scenario.law.kind, col)


def _same(a, b) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def _raw_of_summary(s: dict) -> dict:
    """A worker's raw result as the run's summary.json states it: its outcome, extremes and
    guarantees block (applies, assumptions_met, counterexamples, each signal verdict)."""
    g = s.get("guarantees") or {}
    ver = {
        k: {"margin": v["margin"], "within": v["within"]}
        for k, v in (g.get("verdicts") or {}).items()
        if k != "capture_by_T2" and v["margin"] is not None and math.isfinite(v["margin"])
    }
    raw = {"captured": s["captured"], "event_time": s["capture_time"] or math.nan,
           "end_time": s["duration"], "min_range": s["min_range"], "max_range": s["max_range"],
           "verdicts": ver}  # fmt: skip
    if g.get("theorem") is not None:
        raw |= {k: g[k] for k in ("applies", "assumptions_met", "counterexamples")}
    return raw


#: Global-law MuJoCo cases whose verdicts differ: the example's saturation break (assumption
#: failed), the example inside the robot's envelope (every guarantee held), an evasion case
#: where Theorem 3 applies, and one where the paper's gains fail the conditions.
VERDICT_CASES = [
    ("experiments/examples/pursuit-theorem2-random.toml", {"t_final": 1.5}),
    ("experiments/examples/pursuit-theorem2-random.toml",
     {"t_final": 1.5, "omega_max": 0.05, "law.k": 1.0, "opponent.speed": 0.5}),
    ("experiments/examples/evasion-theorem3.toml", {"t_final": 1.5}),
    ("pursuit-case2", SHORT),
]  # fmt: skip


def test_batched_rows_carry_the_serial_runs_verdicts():
    """Issue 17: a batched MuJoCo row's verdict columns (theorem_applies, assumptions_met,
    counterexamples, every guarantee's holds and margin) equal those of the serial run's
    summary.json, to the bit, and its raw signal verdicts equal the serial runner's."""
    from pe_mujoco.studies.execute import _run_mujoco, _run_mujoco_serial

    class Ep:
        def __init__(self, sc):
            self.scenario, self.config, self.seed = sc, sc.mujoco, 5

    eps = [Ep(get_scenario(name, ov)) for name, ov in VERDICT_CASES]
    with budget("batch of the verdict cases", BUDGET_S * len(eps)):
        batched = _run_mujoco(eps, 1)
    serial = _run_mujoco_serial(eps, keep_trajectory=False)
    outcomes = set()
    for e, b, r in zip(eps, batched, serial, strict=True):
        _, s = run_model(e.scenario, "mujoco", seed=e.seed)
        got = row_columns(e.scenario, b, "mujoco")
        want = row_columns(e.scenario, _raw_of_summary(s), "mujoco")
        for col in GUARANTEE_COLUMNS:
            assert _same(got[col], want[col]), (e.scenario.name, col, got[col], want[col])
        assert b["verdicts"] == r["verdicts"] and b["applies"] == r["applies"]
        assert b["counterexamples"] == r["counterexamples"] == s["guarantees"]["counterexamples"]
        outcomes |= set(s["guarantees"]["outcomes"].values())
    assert {"held", "assumption_failed"} <= outcomes  # both outcomes are compared
    assert batched[1]["assumptions_met"] is True and batched[0]["assumptions_met"] is False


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
