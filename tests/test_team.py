"""Teams of pursuers (issue 21): the spec, the kinematic reference of N + 1 unicycles and the
per-pair and team verdicts (pe_mujoco.theory.team)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.team import nearest_target, range_weights, switch_margins, weighted_command
from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.spec.scenarios import ScenarioError, get_scenario, scenario_from_dict
from pe_mujoco.spec.trajectory import Trajectory
from pe_mujoco.theory.summary import summarize
from pe_mujoco.theory.team import team_block

#: Theorem 2 gains that hold for omega_M = 1 at v_e = 1 (k > c0 omega_M / eta = 6.46)
GAINS = {"kind": "global", "epsilon": 0.5, "c0": 1.0, "c": 1.0, "k": 15.0}


def _team(pursuers, evader=(0.0, 0.0, 0.0), opponent=None, role="pursuit", **top):
    data = {
        "name": "team-test", "role": role, "omega_max": 1.0, "t_final": 40.0,
        "capture_radius": 0.1, "evader": dict(zip("x y theta".split(), evader, strict=True)),
        "law": dict(GAINS), "opponent": opponent or {"kind": "constant", "speed": 1.0},
        "pursuers": [dict(zip("x y theta".split(), p, strict=True)) for p in pursuers],
        **top,
    }  # fmt: skip
    return scenario_from_dict(data)


# --- tier 1: the threat rules ---------------------------------------------------------------
def test_nearest_rule_switches_only_past_the_hysteresis():
    assert nearest_target([3.0, 2.0, 4.0], None, 0.1) == 1
    assert nearest_target([2.0, 2.0], None, 0.1) == 0  # a tie: the lowest index
    assert nearest_target([2.0, 1.85], 0, 0.1) == 0  # 7.5 % nearer: not enough
    assert nearest_target([2.0, 1.79], 0, 0.1) == 1
    m = switch_margins(np.array([2.0, 1.79]), 0, 0.1)
    assert m[0] > 0 and m[1] < 0


def test_weighted_rule_is_the_inverse_square_range_mean():
    w = range_weights([1.0, 2.0])
    np.testing.assert_allclose(w, [0.8, 0.2])
    v, om = weighted_command(np.array([1.0, 3.0]), np.array([-1.0, 1.0]), np.array([1.0, 2.0]))
    assert v == pytest.approx(1.4) and om == pytest.approx(-0.6)


# --- the spec -------------------------------------------------------------------------------
def test_pursuers_list_of_one_is_the_one_on_one_scenario_bit_for_bit():
    one = get_scenario("pursuit-case2")
    d = one.to_dict()
    d.pop("teammates", None)
    d["pursuers"] = [d.pop("pursuer")]
    listed = scenario_from_dict(d)
    assert listed == one and listed.n_pursuers == 1
    a, b = simulate(one), simulate(listed)
    for k in ("t", "pursuer_pose", "evader_pose", "rho", "delta", "gamma", "cmd_pursuer"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert "team" not in summarize(listed, b, "kinematic")


def test_team_placement_even_and_cluster():
    sc = get_scenario("pursuit-case2", {"team.n": 4})
    poses = sc.pursuer_poses()
    e = sc.evader
    r = [math.hypot(p.x - e.x, p.y - e.y) for p in poses]
    np.testing.assert_allclose(r, r[0], rtol=1e-12)
    bearings = np.unwrap([math.atan2(p.y - e.y, p.x - e.x) for p in poses])
    np.testing.assert_allclose(np.diff(bearings), math.pi / 2, atol=1e-12)
    # every pair starts with the same gamma0 (rotated copies of pursuer 1)
    g0 = [pr.initial_errors[2] for pr in sc.pairs()]
    np.testing.assert_allclose(g0, g0[0], atol=1e-12)
    cl = get_scenario("pursuit-case2", {"team.n": 3, "team.placement": "cluster",
                                        "team.spread": 0.5})  # fmt: skip
    b = [math.atan2(p.y - e.y, p.x - e.x) for p in cl.pursuer_poses()]
    np.testing.assert_allclose(np.diff(np.unwrap(b)), 0.25, atol=1e-12)


@pytest.mark.parametrize(
    ("over", "needle"),
    [
        ({"team.n": 9}, "team.n=9 is out of range: allowed 1..8"),
        ({"team.n": 0}, "allowed 1..8"),
        ({"team.placement": "ring"}, "team.placement='ring': allowed even, cluster"),
        ({"team.evader_rule": "closest"}, "allowed nearest, weighted"),
        ({"team.hysteresis": 1.0}, "team.hysteresis"),
        ({"team.spread": -1}, "team.spread"),
    ],
)
def test_bad_team_values_name_the_field_and_range(over, needle):
    with pytest.raises(ScenarioError, match=None) as e:
        get_scenario("pursuit-case2", over)
    assert needle in str(e.value)


def test_pursuers_list_errors():
    with pytest.raises(ScenarioError, match="either as \\[pursuer\\] or as \\[\\[pursuers\\]\\]"):
        scenario_from_dict({**_team([(5, 0, 0), (0, 5, 0)]).to_dict(), "pursuers": [{}]})
    with pytest.raises(ScenarioError, match="pursuers\\[2\\].opponent: in role 'pursuit'"):
        _team([(5, 0, 0), (0, 5, 0)]).to_dict()  # builds
        d = _team([(5, 0, 0)]).to_dict()
        d["teammates"] = [{"pose": {"x": 0, "y": 5}, "opponent": {"kind": "constant"}}]
        scenario_from_dict(d)
    with pytest.raises(ScenarioError, match="pursuer 2: .*k"):
        d = _team([(5, 0, 0)]).to_dict()
        d["teammates"] = [{"pose": {"x": 0, "y": 5}, "law": {**GAINS, "k": -1.0}}]
        scenario_from_dict(d)
    with pytest.raises(ScenarioError, match="initial range of pursuer 2"):
        _team([(5, 0, 0), (0.05, 0, 0)])


def test_each_pursuer_can_have_its_own_law():
    d = _team([(5, 0, 0)]).to_dict()
    d.pop("teammates", None)
    d["pursuers"] = [{"x": 5, "y": 0, "theta": 0}, {"x": -4, "y": 3, "theta": 1, "law": {"k": 20}}]
    d.pop("pursuer")
    sc = scenario_from_dict(d)
    assert [p.law.k for p in sc.pairs()] == [15.0, 20.0]
    assert scenario_from_dict(sc.to_dict()) == sc  # the round trip of to_dict


# --- tier 3: the team in the kinematic reference -----------------------------------------------
def test_mirrored_pursuers_give_mirrored_paths():
    """Two pursuers mirrored about the evader's straight path, under both threat rules (the
    weighted rule's tanh-los evader then goes straight too: the mix of tanh(gamma_i) is 0)."""
    for rule, opp in (("nearest", {"kind": "constant", "speed": 1.0}),
                      ("weighted", {"kind": "tanh-los", "speed": 1.0, "gain": 1.0})):  # fmt: skip
        sc = _team([(-3.0, 4.0, -0.7), (-3.0, -4.0, 0.7)], opponent=opp,
                   team={"evader_rule": rule})  # fmt: skip
        tr = simulate(sc)
        P = tr.extra["team_pursuer_pose"]
        np.testing.assert_allclose(P[:, 0, 0], P[:, 1, 0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(P[:, 0, 1], -P[:, 1, 1], atol=1e-9, rtol=0)
        np.testing.assert_allclose(P[:, 0, 2], -P[:, 1, 2], atol=1e-9, rtol=0)
        np.testing.assert_allclose(tr.evader_pose[:, 1], 0.0, atol=1e-9)
        assert tr.captured


def test_team_captures_no_later_than_its_best_pursuer_alone():
    sc = _team([(6.0, 0.0, 0.0), (-3.0, 2.0, 2.0), (0.0, -4.0, 1.0)],
               opponent={"kind": "constant", "speed": 1.0, "omega0": 0.4})  # fmt: skip
    tr = simulate(sc)
    block = summarize(sc, tr, "kinematic")["team"]
    assert block["n_pursuers"] == 3 and len(block["pairs"]) == 3
    tg = block["team_guarantee"]
    assert tg["applies_to"] == [1, 2, 3]
    assert tg["verdict"]["holds"] is True and tg["verdict"]["outcome"] == "held"
    assert tg["bound_s"] == min(p["T2_s"] for p in block["pairs"])
    by = block["captured_by"]
    assert by is not None and tr.pair(by - 1).captured
    assert all(not tr.pair(i).captured for i in range(3) if i != by - 1)
    assert tr.pair(by % 3).status == "teammate_capture"
    alone = [simulate(pr).capture_time for pr in sc.pairs()]
    assert tr.capture_time <= min(alone) + 1e-9  # here the evader ignores them all


def test_trajectory_of_a_team_saves_and_loads(tmp_path):
    sc = get_scenario("pursuit-case2", {"team.n": 2, "t_final": 5.0})
    tr = simulate(sc)
    back = Trajectory.load(tr.save(tmp_path / "t.npz"))
    assert back.n_pursuers == 2
    for i in range(2):
        a, b = tr.pair(i), back.pair(i)
        assert np.array_equal(a.rho, b.rho) and np.array_equal(a.pursuer_pose, b.pursuer_pose)
    assert team_block(sc, back)["pairs"][1]["min_range_m"] == float(np.min(tr.pair(1).rho))


def test_evasion_against_several_pursuers_is_no_theorem():
    sc = get_scenario("evasion-case1", {"team.n": 3, "t_final": 10.0})
    tr = simulate(sc)
    s = summarize(sc, tr, "kinematic")
    block = s["team"]
    assert "team_guarantee" not in block and block["safety"]["theorem"] is None
    for p in block["pairs"]:
        g = p["guarantees"]
        assert g["applies"] is False
        assert g["hypotheses"]["one_pursuer"]["holds"] is False
        assert not g["counterexamples"]
    # evasion-case1 with three evenly placed pursuers: the evader is caught in a pincer
    assert tr.status == "safety_breach" and block["safety"]["kept"] is False
    assert block["breached_by"] is not None
    assert all(0 <= j < 3 for _, j in tr.meta["target_switches"])


@pytest.mark.parametrize("role", ["pursuit", "evasion"])
def test_one_call_for_the_whole_team_is_a_call_per_pursuer_to_the_bit(role):
    """The kinematic team loop calls the pursuers' shared law (or strategy), and the
    evader's against every pair (rule weighted), once on all pairs' errors: the same doubles
    as a call per pair (numpy's loops are elementwise), for every registered law and
    opponent, at one state and at a batch of sample states (the series' evaluation)."""
    from pe_mujoco.engines import kinematic
    from pe_mujoco.spec.registry import LAWS, OPPONENTS

    base = "pursuit-case2" if role == "pursuit" else "evasion-case1"
    rng = np.random.default_rng(7)
    for law in (k for k, e in LAWS.items() if role in e.roles):
        for opp in OPPONENTS:
            for rule in ("nearest", "weighted"):
                sc = get_scenario(base, {"team.n": 3, "team.evader_rule": rule,
                                         "law.kind": law, "opponent.kind": opp,
                                         **OPPONENTS[opp].example})  # fmt: skip
                y0, od, og = kinematic._team_initial_state(sc)
                f = kinematic._TeamLoop(sc, od, og)
                assert f.shared is not None, (law, opp)  # one law for the whole team
                Y = y0 + rng.normal(0.0, 2.0, (64, len(y0)))
                t = rng.uniform(0.0, 10.0, 64)
                shared = [f.commands(1.7, Y[0]), f.commands(t, Y, target=np.arange(64) % 3)]
                f.shared, loop = None, _PerPair(f.evader)
                f.evader = loop if rule == "weighted" else f.evader
                each = [f.commands(1.7, Y[0]), f.commands(t, Y, target=np.arange(64) % 3)]
                for a, b in zip(shared, each, strict=True):
                    for x, y in zip((*a[0], *a[1]), (*b[0], *b[1]), strict=True):
                        assert np.array_equal(np.broadcast_to(x, np.shape(y)), y), (law, opp)


class _PerPair:
    """The evader's strategy called pair by pair (the weighted rule's former form)."""

    def __init__(self, evader) -> None:
        self.evader = evader

    def command(self, t, rho, delta, gamma):
        t = np.asarray(t)
        cols = [self.evader.command(t[..., 0] if t.ndim else t, rho[..., i], delta[..., i],
                                    gamma[..., i]) for i in range(rho.shape[-1])]  # fmt: skip
        return tuple(np.stack([np.broadcast_to(c[k], rho.shape[:-1]) for c in cols], -1)
                     for k in (0, 1))  # fmt: skip


@pytest.mark.slow
def test_random_teams_keep_every_pair_and_the_team_guarantee():
    """120 seeded random cases, N = 2..4, evaders within the theorem's assumptions (|omega_e|
    <= omega_M at constant speed, reacting to the team or not): every pair's Theorem 2
    verdicts and the team guarantee hold; nothing is a counterexample."""
    rng = np.random.default_rng(2026)
    kinds = ("constant", "sinusoids", "tanh-los", "random", "bang-bang")
    n_cases = 0
    for case in range(120):
        n = 2 + case % 3
        kind = kinds[case % len(kinds)]
        opp = {"kind": kind, "speed": 1.0}
        if kind == "constant":
            opp["omega0"] = float(rng.uniform(-1, 1))
        elif kind == "sinusoids":
            opp["sin_terms"] = [[float(rng.uniform(0, 0.6)), float(rng.uniform(0.1, 2))]]
            opp["cos_terms"] = [[float(rng.uniform(0, 0.4)), float(rng.uniform(0.1, 2))]]
        elif kind == "tanh-los":
            opp["gain"] = float(rng.uniform(0.1, 1.0))
        elif kind == "bang-bang":
            opp["amplitude"], opp["period"] = 1.0, float(rng.uniform(1, 6))
        pursuers = []
        for _ in range(n):
            r, b = rng.uniform(1.0, 6.0), rng.uniform(-math.pi, math.pi)
            th = float(rng.uniform(-math.pi, math.pi))
            pursuers.append((r * math.cos(b), r * math.sin(b), th))
        sc = _team(pursuers, evader=(0.0, 0.0, float(rng.uniform(-math.pi, math.pi))),
                   opponent=opp, seed=case, t_final=60.0,
                   team={"evader_rule": ("nearest", "weighted")[case % 2]})  # fmt: skip
        tr = simulate(sc)
        block = summarize(sc, tr, "kinematic")["team"]
        for p in block["pairs"]:
            g = p["guarantees"]
            assert g["applies"] is True, (case, g["reasons"])
            assert g["broken"] == [] and g["counterexamples"] == [], (case, p["pursuer"])
        v = block["team_guarantee"]["verdict"]
        assert tr.captured and v["holds"] is True and v["outcome"] == "held", (case, v)
        n_cases += 1
    assert n_cases == 120


# --- what a researcher sees ---------------------------------------------------------------------
def test_team_run_writes_its_figure_and_a_recording_of_every_robot(tmp_path, capsys):
    from pe_mujoco.outputs.recording import read_recording
    from pe_mujoco.studies.runs import run_to_dir

    sc = _team([(5.0, 0.0, 0.0), (-4.0, 3.0, 1.0), (0.0, -6.0, 2.0)])
    run_to_dir(sc, "kinematic", tmp_path, plot=True, rrd=tmp_path / "run.rrd")
    out = capsys.readouterr().out
    assert "[kinematic] team: capture by min_i T2_i" in out
    assert out.count("[kinematic] pursuer ") == 3
    assert (tmp_path / "figure.png").stat().st_size > 10_000
    rec = read_recording(tmp_path / "run.rrd")
    for name in ("pursuer", "pursuer2", "pursuer3", "evader"):
        assert f"/world/kinematic/{name}" in rec


def _poses(sc):
    return (np.array([[p.x, p.y, p.theta] for p in sc.pursuer_poses()])[None],
            np.array([sc.evader.as_tuple()]))  # fmt: skip


def test_team_batch_agrees_with_the_exact_reference():
    """simulate_team_batch against simulate on random teams: the capturing pursuer equal,
    capture times within 1e-4 relative (evaders that do not react to the team) and 2 % (a
    tanh-los evader under the nearest rule, whose switch the batch takes at step ends)."""
    from pe_mujoco.engines.kinematic import simulate_team_batch

    rng = np.random.default_rng(11)
    for case in range(8):
        kind = ("random", "constant", "tanh-los", "sinusoids")[case % 4]
        opp = {"kind": kind, "speed": 1.0}
        opp.update({"constant": {"omega0": 0.5}, "tanh-los": {"gain": 0.8},
                    "sinusoids": {"sin_terms": [[0.5, 0.7]]}}.get(kind, {}))  # fmt: skip
        n = 2 + case % 3
        ps = []
        for _ in range(n):
            r, b = rng.uniform(3, 8), rng.uniform(-math.pi, math.pi)
            ps.append((r * math.cos(b), r * math.sin(b), float(rng.uniform(-3, 3))))
        sc = _team(ps, opponent=opp, team={"evader_rule": ("nearest", "weighted")[case % 2]})
        tr = simulate(sc)
        b = simulate_team_batch(sc, *_poses(sc))
        assert b.captured[0] and tr.captured
        assert int(b.captured_by[0]) == tr.meta["captured_by"], case
        tol = 2e-2 if kind == "tanh-los" and case % 2 == 0 else 1e-4
        assert b.capture_time[0] == pytest.approx(tr.capture_time, rel=tol), case
        # extremes over the batch's step ends against the 0.01 s samples
        np.testing.assert_allclose(
            b.min_range[0], tr.extra["team_rho"].min(axis=0), rtol=5e-3, atol=3e-3
        )


def test_team_batch_of_one_pursuer_matches_the_one_pair_batch():
    from pe_mujoco.engines.kinematic import simulate_batch, simulate_team_batch

    sc = get_scenario("pursuit-case2")
    rng = np.random.default_rng(3)
    P = np.array(sc.pursuer.as_tuple()) + rng.normal(0, 2.0, (16, 3))
    E = np.tile(sc.evader.as_tuple(), (16, 1))
    a = simulate_batch(sc, P, E)
    b = simulate_team_batch(sc, P[:, None, :], E)
    np.testing.assert_array_equal(a.captured, b.captured)
    np.testing.assert_allclose(b.capture_time, a.capture_time, rtol=1e-5)
    np.testing.assert_allclose(b.max_range[:, 0], a.max_range, rtol=1e-6)


@pytest.mark.rendering
def test_team_video_frames_show_every_robot():
    """A MuJoCo team run's replayed frames: every pursuer's body paint is on screen (the top
    camera frames the whole team) and the legend lists P1..P3."""
    from pe_mujoco.engines.mujoco.serial import simulate_mujoco
    from pe_mujoco.outputs.video import Replay, _labels, _legend, render_frames
    from pe_mujoco.spec import constants as C

    sc = get_scenario("team-three-pursuers", {"t_final": 0.5})
    tr = simulate_mujoco(sc)
    assert Replay(tr).names == ("pursuer", "evader", "pursuer2", "pursuer3")
    (img,) = [f.copy() for f in render_frames(sc, tr, np.array([0.4]), 640, 480)]
    for name in ("pursuer2", "pursuer3"):
        rgb = np.array([round(255 * c) for c in C.robot_rgba(name)[:3]], dtype=int)
        # the lit body: within 150 (sum of |RGB| differences) of its paint (the floor: > 200)
        close = np.abs(img.astype(int) - rgb).sum(axis=2) < 150
        assert close.sum() >= 30, (name, int(close.sum()))
    legend = [t for t, _ in _legend(_labels({n: None for n in Replay(tr).names}))]
    assert legend[:3] == ["\u25a0 P1 pursuer", "\u25a0 P2 pursuer", "\u25a0 P3 pursuer"]


# --- sweeps over teams ---------------------------------------------------------------------------
def test_a_team_sweep_has_the_team_columns_and_one_on_one_tables_keep_theirs(tmp_path):
    """A sweep over team.n and placement (kinematic; 10 random starts per N and placement,
    each group through the batched kernels): the team columns hold, a three-pursuer row agrees
    with the exact reference's run; a one-on-one sweep's table has no team column."""
    from pe_mujoco.studies.sweep import load_spec
    from pe_mujoco.studies.sweep.rows import TEAM_COLUMNS
    from pe_mujoco.studies.sweep.runner import run_sweep
    from pe_mujoco.studies.sweep.table import read_results

    spec = tmp_path / "team.toml"
    spec.write_text(
        'name = "teams"\nbase = "pursuit-theorem2-envelope"\nmodels = ["kinematic"]\n'
        '[set]\nt_final = 20.0\ncapture_radius = 0.1\n'
        '[grid]\n"team.n" = [1, 3]\n"team.placement" = ["even", "cluster"]\n'
        '[random]\nn = 10\n"ic.gamma0" = { uniform = ["-pi", "pi"] }\n'
    )  # fmt: skip
    run_sweep(load_spec(spec), tmp_path / "out", workers=1, progress=False)
    cols = read_results(tmp_path / "out")
    assert set(TEAM_COLUMNS) <= set(cols)
    assert sorted(set(cols["n_pursuers"].tolist())) == [1, 3] and len(cols["n_pursuers"]) == 40
    assert set(cols["team_guarantee"].tolist()) == {"held"}
    assert (cols["team_capture_ratio"] <= 1.0).all()
    # a row of a three-pursuer team against the exact reference
    from pe_mujoco.studies.sweep.resolution import resolve

    tasks = {t.episode_id: t for _, t in resolve(load_spec(spec))}
    i = int(np.flatnonzero(cols["n_pursuers"] == 3)[0])
    tr = simulate(tasks[cols["episode_id"][i]].scenario)
    assert int(cols["captured_by"][i]) == tr.meta["captured_by"] + 1
    assert float(cols["capture_time"][i]) == pytest.approx(tr.capture_time, rel=1e-4)

    one = tmp_path / "one.toml"
    one.write_text('name = "one"\nbase = "pursuit-case2"\nmodels = ["kinematic"]\n'
                   '[grid]\n"law.k" = [0.1, 0.2]\n')  # fmt: skip
    run_sweep(load_spec(one), tmp_path / "one", workers=1, progress=False)
    assert not set(TEAM_COLUMNS) & set(read_results(tmp_path / "one"))


def test_falsify_attacks_the_team_guarantee(tmp_path):
    """property 'team-capture' (T against min_i T2_i) over a team's spread and gamma0: the
    search runs, finds no counterexample and beats its start point; a one-pair property on a
    team, the team property on one pursuer and a discrete team.n search are one line each."""
    import json

    from pe_mujoco.studies.falsify.run import falsify
    from pe_mujoco.studies.falsify.spec import Problem, load_spec

    body = (
        'base = "pursuit-theorem2-envelope"\n{prop}budget = 32\npopulation = 8\n'
        '[set]\n"team.n" = {n}\n"team.placement" = "cluster"\nt_final = 60.0\n'
        '[search]\n"team.spread" = [0.2, 6.2]\n"ic.gamma0" = ["-pi", "pi"]\n{extra}'
    )
    p = tmp_path / "f.toml"
    p.write_text('name = "f"\n' + body.format(prop='property = "team-capture"\n', n=3, extra=""))
    falsify(load_spec(p), tmp_path / "out", video=False, quiet=True)
    m = json.loads((tmp_path / "out" / "summary.json").read_text())["models"]["kinematic"]
    assert m["evaluations"] == 32
    # held everywhere it looked (robustness 1 - T / min_i T2_i > 0), and the search moved
    assert 0.0 < m["search_best"] < m["start_robustness"] and m["gain_over_start"] > 0
    for prop, n, extra, needle in (
        ('property = "capture-time"\n', 3, "", "takes property='team-capture'"),
        ('property = "team-capture"\n', 1, "", "takes property='team-capture' and only it"),
        ('property = "team-capture"\n', 3, '"team.n" = [2, 4]\n', "is discrete"),
    ):
        p.write_text('name = "f"\n' + body.format(prop=prop, n=n, extra=extra))
        with pytest.raises(ScenarioError, match=needle):
            Problem(load_spec(p))


def test_a_mujoco_team_sweep_row_carries_the_team_columns(tmp_path):
    from pe_mujoco.engines.mujoco.serial import simulate_mujoco
    from pe_mujoco.studies.sweep import load_spec
    from pe_mujoco.studies.sweep.resolution import resolve
    from pe_mujoco.studies.sweep.runner import run_sweep
    from pe_mujoco.studies.sweep.table import read_results

    spec = tmp_path / "team.toml"
    spec.write_text('name = "teams"\nbase = "team-three-pursuers"\nmodels = ["mujoco"]\n'
                    '[set]\nt_final = 4.0\n')  # fmt: skip
    run_sweep(load_spec(spec), tmp_path / "out", workers=1, progress=False)
    cols = read_results(tmp_path / "out")
    ((_, task),) = resolve(load_spec(spec))
    tr = simulate_mujoco(task.scenario, seed=task.seed)
    assert int(cols["n_pursuers"][0]) == 3 and cols["team_guarantee"][0] == "held"
    assert int(cols["captured_by"][0]) == tr.meta["captured_by"] + 1
    assert float(cols["capture_time"][0]) == tr.capture_time  # the batch is the serial kernel
    assert int(cols["teammate_contacts"][0]) == len(tr.meta["teammate_contacts"])
