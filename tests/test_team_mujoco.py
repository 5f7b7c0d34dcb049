"""A team of pursuers in MuJoCo (issue 21): the scene of N + 1 robots, the serial and batched
kernels and the composer task over N pairs, teammate contacts recorded, N = 1 unchanged."""

from __future__ import annotations

import dataclasses
import importlib.util
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch
from pe_mujoco.engines.mujoco.episode.plan import chassis_overlap
from pe_mujoco.engines.mujoco.episode.scene import build_physics, scene_for
from pe_mujoco.engines.mujoco.plausibility import (
    FIGURES,
    collision_moment,
    envelope_of,
    robot_geometry,
)
from pe_mujoco.engines.mujoco.serial import Episode, physical_summary
from pe_mujoco.engines.mujoco.tasks import TeamTask, law_policy, load
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.metrics import PHYSICAL_METRICS
from pe_mujoco.spec.scenarios import get_scenario, scenario_from_dict
from pe_mujoco.spec.trajectory import TEAM_SERIES, Trajectory

#: Two pursuers mirrored about the evader's straight path, facing it: the evader drives
#: between them and both turn after it onto the same line behind it, where they meet.
MEET_TOML = """
name = "meet"
role = "pursuit"
omega_max = 1.0
t_final = 4.0
capture_radius = 0.1
[evader]
x = 0.0
[opponent]
kind = "constant"
speed = 1.0
[[pursuers]]
x = 4.0
y = 1.5
theta = "pi"
[[pursuers]]
x = 4.0
y = -1.5
theta = "pi"
"""
MEET = tomllib.loads(MEET_TOML)
#: A 3-pursuer team of pursuit-case2 (evenly placed, 20 m out), short.
TEAM3 = {"team.n": 3, "capture_radius": 0.1, "t_final": 3.0}


def _meet(**extra):
    return scenario_from_dict({**MEET, **extra})


def _run_warning_free(sc):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return Episode(sc).run()


@pytest.mark.parametrize("n", [2, 3, 4])
def test_a_team_steps_warning_free_and_logs_every_robot(n):
    sc = get_scenario("pursuit-case2", {"team.n": n, "capture_radius": 0.1, "t_final": 1.0})
    tr = _run_warning_free(sc)
    assert tr.meta["warnings"] == {} and tr.status == "time_limit"
    T = len(tr.t)
    assert tr.extra["team_rho"].shape == (T, n) and tr.extra["team_pursuer_pose"].shape == (T, n, 3)
    assert tr.extra["team_cmd_pursuer"].shape == (T, n, 2) and tr.extra["team_target"].shape == (T,)
    assert set(TEAM_SERIES) <= set(tr.extra)
    for team, one in TEAM_SERIES.items():  # pursuer 1's column is the one-on-one series
        np.testing.assert_array_equal(tr.extra[team][:, 0], getattr(tr, one))
    for i in range(1, n):  # every pursuer's own model series
        name = C.pursuer_name(i)
        assert tr.extra[f"{name}_wheel_speed_rad_s"].shape == (T, 2)
        x, y, th = tr.extra["team_pursuer_pose"][0, i]
        start = sc.pursuer_poses()[i]
        np.testing.assert_allclose([x, y, np.cos(th - start.theta)], [start.x, start.y, 1.0],
                                   atol=1e-9)  # fmt: skip
    assert all(np.isfinite(tr.extra[k]).all() for k in TEAM_SERIES)
    ps = physical_summary(tr)
    names = C.scene_robots(n)
    for key, metric in PHYSICAL_METRICS.items():  # per robot, and over the robots
        worst = max(ps[f"{r}_{key}"] for r in names)
        assert ps[key] == worst if metric.reduce == "peak_abs" else ps[key] >= worst
    figures = tr.meta["hooks"]["plausibility"]
    for f in FIGURES:
        assert figures[f] == max(figures[f"{r}_{f}"] for r in names)
    assert tr.meta["n_pursuers"] == n and tr.meta["teammate_contacts"] == []


def test_the_scene_attaches_n_plus_one_robots_and_keeps_the_one_on_one_scene():
    cfg = get_scenario("pursuit-case2").mujoco
    one, robots1 = scene_for(cfg)
    assert list(robots1) == [C.PURSUER, C.EVADER]
    arena, robots = scene_for(cfg, 4)
    assert list(robots) == ["pursuer", "evader", "pursuer2", "pursuer3", "pursuer4"]
    paints = {tuple(r.mjcf_model.find("material", C.BODY_MATERIAL).rgba) for r in robots.values()}
    assert len(paints) == 5  # a colour each
    physics, sp = build_physics(cfg, 4)
    m = sp.model
    assert sp.n_pursuers == 4 and m.nu == 10 and m.npair == 10  # 2 wheels x 5 robots x floor
    assert m.nkey == 1 and len(m.key_qpos[0]) == m.nq
    # the one-on-one model is the old one: the attachment order puts the team after it
    assert scene_for(cfg, 1)[0].mjcf_model.to_xml_string() == one.mjcf_model.to_xml_string()


def test_one_pursuer_through_the_team_code_is_the_one_on_one_run():
    """A [[pursuers]] list of one, with a team table, is the paper's game bit for bit in the
    serial kernel, the batched kernel and the composer task."""
    plain = get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 2.0,
                                           "mujoco.pose_noise_m": 0.01})  # fmt: skip
    d = {**plain.to_dict(), "pursuers": [dict(x=plain.pursuer.x, y=plain.pursuer.y,
                                             theta=plain.pursuer.theta)]}  # fmt: skip
    d.pop("pursuer")
    d["team"] = {"evader_rule": "weighted", "hysteresis": 0.3}
    team = scenario_from_dict(d)
    assert team.n_pursuers == 1
    a, b = Episode(plain).run(), Episode(team).run()
    for key in ("t", "pursuer_pose", "evader_pose", "rho", "delta", "gamma", "cmd_pursuer"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert set(a.extra) == set(b.extra) and "n_pursuers" not in b.meta
    for key in a.extra:
        np.testing.assert_array_equal(a.extra[key], b.extra[key])
    ra, rb = run_batch([BatchEpisode(plain), BatchEpisode(team)])
    assert {k: v for k, v in ra.items() if k != "wall_time_s"} == {
        k: v for k, v in rb.items() if k != "wall_time_s"}  # fmt: skip


def test_mirrored_pursuers_meet_and_the_teammate_contact_is_recorded():
    tr = _run_warning_free(_meet())
    contacts = tr.meta["teammate_contacts"]
    assert contacts, "the mirrored pursuers converge behind the evader: they must touch"
    first = contacts[0]
    assert first["pair"] == [0, 1] and 0.0 < first["t"] < tr.t[-1]
    assert first["impulse_n_s"] > 0 and first["peak_force_n"] > 0 and first["duration_s"] > 0
    # an impulse is the force integrated over the contact: below peak times duration
    for e in contacts:
        assert e["impulse_n_s"] <= e["peak_force_n"] * e["duration_s"] * (1 + 1e-9)
    assert tr.t[-1] > first["t"] + 0.1  # a teammate contact is no end
    # mirrored starts: mirrored paths until they meet (the evader's path is the axis)
    before = tr.t < first["t"] - 0.05
    p1, p2 = tr.extra["team_pursuer_pose"][before, 0], tr.extra["team_pursuer_pose"][before, 1]
    np.testing.assert_allclose(p1[:, 0], p2[:, 0], atol=2e-3)
    np.testing.assert_allclose(p1[:, 1], -p2[:, 1], atol=2e-3)
    # without chassis contact there is none
    ghost = Episode(_meet(mujoco={"pass_through": True})).run()
    assert ghost.meta["teammate_contacts"] == []
    assert tr.pair(1).extra["pursuer_forward_speed_m_s"] is tr.extra["pursuer2_forward_speed_m_s"]


def test_saved_team_run_keeps_its_contacts(tmp_path):
    tr = Episode(_meet(t_final=2.5)).run()
    back = Trajectory.load(tr.save(tmp_path / "t.npz"))
    assert back.meta["teammate_contacts"] == tr.meta["teammate_contacts"]
    np.testing.assert_array_equal(back.extra["team_rho"], tr.extra["team_rho"])


def test_batched_team_is_the_serial_run_to_the_bit():
    scs = [
        get_scenario(
            "pursuit-case2", {**TEAM3, "mujoco.pose_noise_m": 0.01, "mujoco.latency_steps": 1}
        ),  # fmt: skip
        get_scenario(
            "pursuit-case2",
            {**TEAM3, "team.evader_rule": "weighted", "mujoco.measured_opponent_speed": True},
        ),  # fmt: skip
        get_scenario("evasion-case1", {"team.n": 3, "t_final": 2.0, "team.placement": "cluster"}),
    ]
    meet3 = dict(MEET, pursuers=[*MEET["pursuers"], {"x": -3.0, "y": 0.0, "theta": 0.0}])
    scs.append(scenario_from_dict(meet3))  # three pursuers, two of which meet
    rows = run_batch([BatchEpisode(s) for s in scs[:3]]) + run_batch([BatchEpisode(scs[3])])
    for sc, r in zip(scs, rows, strict=True):
        tr = Episode(sc).run()
        ps = physical_summary(tr)
        assert r["status"] == tr.status and r["n_pursuers"] == 3
        end = tr.meta["event_time"]
        assert r["event_time"] == end or (end is None and np.isnan(r["event_time"]))
        assert r["min_range"] == tr.rho.min() and r["final_gamma"] == tr.gamma[-1]
        assert r["team_min_range"] == tr.extra["team_rho"].min()
        by = tr.meta["captured_by"]
        assert r["captured_by"] == (-1 if by is None else by)
        contacts = tr.meta["teammate_contacts"]
        assert r["teammate_contacts"] == len(contacts)
        assert r["teammate_impulse_n_s"] == sum(e["impulse_n_s"] for e in contacts)
        for key in PHYSICAL_METRICS:
            assert r[key] == pytest.approx(ps[key], abs=1e-12), key
        for key in tr.meta["hooks"]["plausibility"]:
            assert r[key] == ps[key], key
    assert rows[3]["teammate_contacts"] >= 1


def test_the_team_task_is_the_serial_run():
    ov = {**TEAM3, "t_final": 1.5, "mujoco.pose_noise_m": 0.01}
    env = load("pursuit-case2", ov)
    assert isinstance(env.task, TeamTask)
    specs = env.action_spec()
    assert [s.name.split("/")[0] for s in specs] == ["pursuer", "pursuer2", "pursuer3", "evader"]
    policy, ts, rho = law_policy(env), env.reset(), []
    while not ts.last():
        ts = env.step(policy(ts))
        assert len(ts.reward) == 4
        rho.append([e[0] for e in env.task.true_polar_errors])
    tr = Episode(get_scenario("pursuit-case2", ov)).run()
    np.testing.assert_array_equal(np.array(rho), tr.extra["team_rho"][1:])
    assert env.task.status == tr.status


def test_the_team_task_records_the_teammate_contact(tmp_path):
    path = tmp_path / "meet.toml"
    path.write_text(MEET_TOML)
    env = load(str(path), {"t_final": 2.5})
    policy, ts = law_policy(env), env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
    tr = Episode(_meet(t_final=2.5)).run()
    assert env.task.teammate_contacts == tr.meta["teammate_contacts"] != []


def test_pursuers_starting_on_each_other_are_refused():
    d = dict(MEET, pursuers=[{"x": 4.0, "y": 0.2, "theta": "pi"}, {"x": 4.0, "y": -0.1,
                                                                    "theta": "pi"}])  # fmt: skip
    sc = scenario_from_dict(d)
    with pytest.raises(UserError, match=r"pursuers 1 and 2 start with overlapping chassis "
                                        r"\(0\.3 m apart\)"):  # fmt: skip
        Episode(sc)
    ok = scenario_from_dict(dict(d, mujoco={"pass_through": True}))  # ghosts may overlap
    Episode(ok)
    half = (0.21, 0.155)
    assert chassis_overlap((0, 0, 0), (0.41, 0, 0), half)
    assert not chassis_overlap((0, 0, 0), (0.43, 0, 0), half)
    assert chassis_overlap((0, 0, 0), (0.3, 0.3, np.pi / 4), half)  # a corner in
    assert not chassis_overlap((0, 0, 0), (0, 0.32, 0), half)


def test_bench_team_smoke(capsys):
    path = Path(__file__).resolve().parent.parent / "experiments" / "bench_team.py"
    spec = importlib.util.spec_from_file_location("pe_bench_team", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.main(["--smoke"])
    assert set(out["ratios"]) == {1, 4} and out["ratios"][1] == 1.0 and out["ratios"][4] > 0
    assert "N=4 / N=1 per simulated second" in capsys.readouterr().out


def test_pair_views_of_a_mujoco_team_run():
    tr = Episode(get_scenario("evasion-case1", {"team.n": 2, "t_final": 1.0})).run()
    p = tr.pair(1)
    np.testing.assert_array_equal(p.rho, tr.extra["team_rho"][:, 1])
    np.testing.assert_array_equal(p.pursuer_pose, tr.extra["team_pursuer_pose"][:, 1])
    assert p.extra["pursuer_wheel_speed_rad_s"] is tr.extra["pursuer2_wheel_speed_rad_s"]
    assert not any(k.startswith("pursuer2") for k in p.extra)
    assert dataclasses.replace(p).meta["pair"] == 1


def test_against_a_time_only_evader_each_pursuer_runs_its_one_on_one_game():
    """pursuit-case2's evader steers by a time function (sinusoids), whatever the pursuers
    do, and pass-through keeps the robots apart: every pursuer of the team then runs exactly
    its pair's one-on-one game, bit for bit, until the team's capture."""
    sc = get_scenario("pursuit-case2", {"team.n": 3, "capture_radius": 0.1, "t_final": 3.0})
    assert sc.mujoco.pass_through and sc.opponent.kind == "sinusoids"
    tr = Episode(sc).run()
    for i in range(3):
        alone = Episode(sc.pair(i)).run()
        np.testing.assert_array_equal(tr.extra["team_pursuer_pose"][:, i], alone.pursuer_pose)
        np.testing.assert_array_equal(tr.extra["team_rho"][:, i], alone.rho)
        np.testing.assert_array_equal(tr.evader_pose, alone.evader_pose)


def test_a_teammate_collision_gets_its_derived_wheel_load_allowance():
    """models/README.md, "Collisions": a teammate's push of moment M about the centre-of-mass
    height adds up to M / b to a wheel (quasi-static); the run's wheel bound is
    1 + 2 (mu W h + M) / (W b), so the collision is not an implausible contact."""
    tr = _run_warning_free(_meet())
    events = tr.meta["teammate_contacts"]
    fig = tr.meta["hooks"]["plausibility"]
    model = Episode(_meet()).sp.model
    base, geo = envelope_of(model), robot_geometry(model)
    moment = collision_moment(events)
    assert moment > 0
    # a push between two chassis boxes (0.04-0.22 m above the floor) about h = 0.082 m:
    # M <= F max |z - h| = 0.14 m F
    for e in events:
        assert 0.0 <= e["peak_moment_n_m"] <= 0.14 * e["peak_force_n"]
    W, b = geo["weight_n"], geo["track_m"]
    allowed = base.with_collision(moment, W, b).max_wheel_load_ratio
    assert allowed == pytest.approx(base.max_wheel_load_ratio + 2 * moment / (W * b))
    # the collision loads a wheel beyond the friction-only bound (measured 2.15x static),
    # within the collision bound (4.79x), with no wheel off the floor: plausible
    assert base.max_wheel_load_ratio < fig["peak_wheel_load_ratio"] <= allowed
    assert fig["unloaded_fraction"] == 0.0 and fig["plausible"]
    # the batched kernel gives the same allowance
    (row,) = run_batch([BatchEpisode(_meet())])
    assert row["plausible"] and row["peak_wheel_load_ratio"] == pytest.approx(
        fig["peak_wheel_load_ratio"], rel=1e-9
    )
