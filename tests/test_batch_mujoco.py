"""Batched MuJoCo episodes (pe_mujoco.engines.mujoco.batch) against the serial Episode loop."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pe_mujoco.engines.mujoco.batch import BatchEpisode, model_key, run_batch
from pe_mujoco.engines.mujoco.episode.hooks import BatchHook, EpisodeHook
from pe_mujoco.engines.mujoco.plausibility import FIGURES
from pe_mujoco.engines.mujoco.serial import Episode, physical_summary
from pe_mujoco.spec.config import MujocoConfig
from pe_mujoco.spec.metrics import PHYSICAL_METRICS
from pe_mujoco.spec.registry import LAWS, OPPONENTS
from pe_mujoco.spec.scenarios import get_scenario


def _scenarios():
    yield get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 6.0, "evader.y": -3.0,
                                          "mujoco.saturation_policy": "clip",
                                          "mujoco.wheel_speed_limit_rad_s": 14.0})  # fmt: skip
    yield get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 6.0, "evader.y": -4.0,
                                          "mujoco.saturation_policy": "steer-first",
                                          "mujoco.floor_friction": 0.3,
                                          "mujoco.torque_limit_nm": 4.0,
                                          "mujoco.max_linear_acceleration": 1.0,
                                          "mujoco.max_angular_jerk": 30.0})  # fmt: skip
    yield get_scenario("evasion-case1", {"t_final": 3.0, "mujoco.wheel_speed_limit_rad_s": 12.0})
    # the slip regime: wheels sliding (the old model's runners differed by 0.3-0.4 % here)
    yield get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 6.0, "evader.y": -3.5,
                                          "mujoco.floor_friction": 0.1})  # fmt: skip
    yield get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 6.0, "evader.y": -2.5,
                                          "law.k": 18.0, "mujoco.floor_friction": 0.05,
                                          "mujoco.start_at_speed": False})  # fmt: skip


def test_batch_reproduces_serial_episode():
    """Same physics (mujoco.batch is bit-identical), same controller: same run."""
    scs = list(_scenarios())
    eps = [BatchEpisode(s) for s in scs]
    assert len({model_key(e.config) for e in eps}) == 1
    res = run_batch(eps)
    for s, r in zip(scs, res, strict=True):
        tr = Episode(s).run()
        ps = physical_summary(tr)
        assert r["status"] == tr.status
        end = tr.capture_time if tr.captured else tr.t[-1]
        assert (r["event_time"] if tr.captured else r["end_time"]) == pytest.approx(end, abs=1e-9)
        assert r["min_range"] == pytest.approx(tr.rho.min(), abs=1e-9)
        assert r["final_delta"] == pytest.approx(tr.delta[-1], abs=1e-9)
        for key in PHYSICAL_METRICS:  # every registered metric, online = from the logs
            assert r[key] == pytest.approx(ps[key], abs=1e-8), key
        for key in FIGURES:  # contact plausibility, every physics step
            assert r[key] == pytest.approx(ps[key], rel=1e-9, abs=1e-9), key
        assert r["implausible"] == ps["implausible"]


def test_latency_and_noise_are_seeded_and_matter():
    s = get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 8.0, "evader.y": -3.0})
    base = s.mujoco
    lat = dataclasses.replace(base, latency_steps=8)
    noisy = dataclasses.replace(base, pose_noise_m=0.05, heading_noise_rad=0.05)
    r = run_batch([BatchEpisode(s, c, seed) for c, seed in
                   ((base, 0), (lat, 0), (noisy, 1), (noisy, 1), (noisy, 2))])  # fmt: skip

    def sig(x):
        return (x["status"], x["final_rho"], x["final_delta"], x["max_range"])

    assert sig(r[1]) != sig(r[0])
    assert sig(r[2]) != sig(r[0])
    assert sig(r[2]) == sig(r[3])  # same seed, same noise
    assert sig(r[4]) != sig(r[2])
    alone = run_batch([BatchEpisode(s, noisy, 1)])[0]  # independent of the batch
    assert sig(alone) == sig(r[2])


@pytest.mark.parametrize("bad", [{"latency_steps": -1}, {"latency_steps": 1.5},
                                 {"pose_noise_m": -0.1}])  # fmt: skip
def test_bad_options(bad):
    with pytest.raises(ValueError, match="mujoco."):
        MujocoConfig(**bad)


def test_divergence_is_recorded_not_raised():
    s = get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 1.0, "evader.y": -3.0})
    eps = [BatchEpisode(s), BatchEpisode(s)]
    # a NaN initial heading makes the first simulation non-finite at once
    bad = get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 1.0, "evader.y": -3.0})
    object.__setattr__(bad.pursuer, "theta", float("nan"))
    eps[0] = BatchEpisode(bad)
    r = run_batch(eps)
    assert r[0]["status"] in ("diverged", "error")
    assert r[1]["status"] == "time_limit"


@pytest.mark.parametrize(
    "ov",
    [{"mujoco.latency_steps": 3}, {"mujoco.pose_noise_m": 0.03, "mujoco.heading_noise_rad": 0.02}],
)
def test_serial_latency_and_noise_match_batch(ov):
    """`pe-mujoco run --set mujoco.latency_steps=...` (serial Episode) and the batched sweep
    runner implement the same latency FIFO and the same seeded noise."""
    s = get_scenario(
        "pursuit-case2", {"capture_radius": 0.1, "t_final": 8.0, "evader.y": -3.0, **ov}
    )
    (r,) = run_batch([BatchEpisode(s, seed=4)])
    tr = Episode(s, seed=4).run()
    nominal = Episode(get_scenario("pursuit-case2", {"capture_radius": 0.1, "t_final": 8.0,
                                                     "evader.y": -3.0}), seed=4).run()  # fmt: skip
    assert r["status"] == tr.status
    assert r["final_delta"] == pytest.approx(tr.delta[-1], abs=1e-9)
    assert r["min_range"] == pytest.approx(tr.rho.min(), abs=1e-9)
    assert abs(tr.delta[-1] - nominal.delta[-1]) > 1e-6  # the option changes the run


class _SerialStates(EpisodeHook):
    """qpos and the wheel set points (ctrl) at every control sample of a serial run."""

    def start(self, plan, sp):
        self.rows = []

    def control_step(self, k, sp):
        self.rows.append(np.concatenate([sp.data.qpos, sp.data.ctrl]))


class _BatchStates(BatchHook):
    """The same, per episode of a batch."""

    def start(self, plans, batch, sp):
        self.qpos, self.ctrl = batch.bind("qpos"), batch.bind("ctrl")
        self.rows = [[] for _ in plans]

    def control_step(self, k, batch, ids):
        for i in ids:
            self.rows[i].append(np.concatenate([self.qpos[i], self.ctrl[i]]))


_NOISY = {"mujoco.pose_noise_m": 0.02, "mujoco.heading_noise_rad": 0.02, "mujoco.latency_steps": 2}
#: (base, law, opponent, overrides): every law in every role, every opponent, and the options
#: that reach the controller (noise, latency, measured speed, rate limits, policies, IK scale)
#: or the model fields each simulation of a batch gets its own of (friction, servo, limits).
_CASES = [
    ("pursuit-case2", "global", "sinusoids", _NOISY),
    ("pursuit-case2", "half-global", "tanh-los", {**_NOISY, "evader.y": -3.0,
                                                  "pursuer.theta": 2.4}),
    ("pursuit-case2", "half-global", "knots", {"evader.y": -2.5, "pursuer.theta": 2.7,
                                               "mujoco.measured_opponent_speed": True,
                                               "mujoco.saturation_policy": "steer-first"}),
    ("pursuit-case2", "pure-pursuit", "constant", {"mujoco.max_linear_acceleration": 1.0,
                                                   "mujoco.max_angular_jerk": 30.0,
                                                   "mujoco.hold_compensation": False,
                                                   "mujoco.motor_kv": 12.0,
                                                   "mujoco.torque_limit_nm": 4.0,
                                                   "mujoco.wheel_speed_limit_rad_s": 18.0}),
    ("pursuit-case2", "global", "random", {**_NOISY, "mujoco.measured_opponent_speed": True,
                                           "mujoco.floor_friction": 0.3}),
    ("evasion-case1", "global", "tanh-los", {**_NOISY, "mujoco.saturation_policy": "clip"}),
    ("evasion-case1", "global", "bang-bang", {"mujoco.ik_radius_scale": 1.05}),
]  # fmt: skip


def _event_time(tr) -> float:
    t = tr.meta["event_time"]
    return math.nan if t is None else t


def _assert_row_is_serial_run(r, tr):
    """A batched metrics row holds the serial run's status and numbers, exactly."""
    assert r["status"] == tr.status
    assert r["end_time"] == tr.t[-1]
    np.testing.assert_array_equal(r["event_time"], _event_time(tr))
    assert (r["min_range"], r["max_range"]) == (tr.rho.min(), tr.rho.max())
    assert (r["final_rho"], r["final_delta"], r["final_gamma"]) == (
        tr.rho[-1], tr.delta[-1], tr.gamma[-1]
    )  # fmt: skip
    ps = physical_summary(tr)
    for key in PHYSICAL_METRICS:
        assert r[key] == ps[key], key
    for key in FIGURES:  # contact plausibility: from sensor histories in the batch
        assert r[key] == pytest.approx(ps[key], rel=1e-9, abs=1e-12), key


def test_every_law_and_opponent_batched_is_the_serial_run_to_the_bit():
    """Each batched episode (every registered law and role, every opponent, noise, latency
    and the wheel layer's options on) has, at every control sample, the qpos and set points
    of the serial kernel `pe-mujoco run --model mujoco` uses, to the bit; its row holds the
    serial run's status and numbers. The cases are _CASES (options on) plus one plain case for
    any registered law, role or opponent they leave out, so a new registry entry is covered."""
    cases = list(_CASES)
    bases = {"pursuit": "pursuit-case2", "evasion": "evasion-case1"}
    have = {("pursuit" if c[0].startswith("pursuit") else "evasion", c[1]) for c in cases}
    cases += [(bases[role], kind, "constant", {}) for kind, e in LAWS.items() for role in e.roles
              if (role, kind) not in have]  # fmt: skip
    cases += [
        ("pursuit-case2", "global", o, {}) for o in OPPONENTS if o not in {c[2] for c in cases}
    ]
    assert {c[2] for c in cases} == set(OPPONENTS)
    roles = {("pursuit" if c[0].startswith("pursuit") else "evasion", c[1]) for c in cases}
    assert roles == {(role, kind) for kind, e in LAWS.items() for role in e.roles}
    scs = [get_scenario(base, {"capture_radius": 0.1, "t_final": 2.5, "law.kind": law,
                               "opponent.kind": opp, **OPPONENTS[opp].example, **ov})
           for base, law, opp, ov in cases]  # fmt: skip
    hook = _BatchStates()
    rows = run_batch([BatchEpisode(s, seed=7) for s in scs], hooks=[hook])
    for i, (s, r) in enumerate(zip(scs, rows, strict=True)):
        rec = _SerialStates()
        tr = Episode(s, seed=7, hooks=[rec]).run()
        if s.law.kind == "half-global":  # the law's discontinuous continuation is exercised
            assert (np.cos(tr.gamma) <= 0.0).any()
        np.testing.assert_array_equal(np.array(hook.rows[i]), np.array(rec.rows), err_msg=cases[i])
        _assert_row_is_serial_run(r, tr)


def test_a_kept_scene_gives_the_run_of_a_freshly_built_one():
    """run_batch keeps each process's compiled scene by model_key: an episode run on the
    scene another config compiled is still its serial run (every config value beyond the
    model_key is given per simulation)."""
    short = {"capture_radius": 0.1, "t_final": 1.5, "evader.y": -3.0}
    b = get_scenario("pursuit-case2", short)
    a = get_scenario("pursuit-case2", {**short, "mujoco.floor_friction": 0.4,
                                       "mujoco.motor_kv": 12.0, "mujoco.torque_limit_nm": 5.0,
                                       "mujoco.wheel_speed_limit_rad_s": 15.0})  # fmt: skip
    assert model_key(a.mujoco) == model_key(b.mujoco)
    run_batch([BatchEpisode(b)])  # compiles b's scene and keeps it
    (ra,) = run_batch([BatchEpisode(a)])  # runs on b's scene
    _assert_row_is_serial_run(ra, Episode(a).run())


def _same_row(a: dict, b: dict) -> bool:
    keys = set(a) - {"wall_time_s"}  # the one figure that is a timing
    return set(a) == set(b) and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k]))
        for k in keys
    )


@pytest.mark.parametrize("lane", ["1", "0"])
def test_threads_give_the_one_thread_rows_to_the_bit(lane, monkeypatch):
    """run_batch on 2 and 3 threads (round-robin groups, each a one-thread Batch on its own
    Python thread) returns, in the order given, the rows of one batch on one thread, on
    both lanes: five episodes of two lengths, two of them sliding (the tyre acts)."""
    monkeypatch.setenv("PE_MUJOCO_COMPILED", lane)
    eps = [BatchEpisode(s) for s in _scenarios()]
    one = run_batch(eps, nthread=1)
    assert len({r["end_time"] for r in one}) > 1  # groups that end at different times
    for nthread in (2, 3):
        rows = run_batch(eps, nthread=nthread)
        assert all(_same_row(a, b) for a, b in zip(one, rows, strict=True)), nthread
