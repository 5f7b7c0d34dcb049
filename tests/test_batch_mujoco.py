"""Batched MuJoCo episodes (pe_mujoco.batch_mujoco) against the serial Episode loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers.wheels import SATURATION_POLICIES, saturate_wheels
from pe_mujoco.batch_mujoco import BatchEpisode, model_key, run_batch, saturate_wheels_batch
from pe_mujoco.config import MujocoConfig
from pe_mujoco.metrics import PHYSICAL_METRICS
from pe_mujoco.mujoco_sim import Episode, physical_summary
from pe_mujoco.plausibility import FIGURES
from pe_mujoco.scenarios import get_scenario


def test_vectorised_saturation_equals_scalar():
    rng = np.random.default_rng(0)
    wl, wr = rng.uniform(-60, 60, 400), rng.uniform(-60, 60, 400)
    for code, pol in enumerate(("clip", "scale", "steer-first")):
        assert pol == SATURATION_POLICIES[code]
        bl, br, bs = saturate_wheels_batch(wl, wr, 25.0, code)
        for i in range(wl.size):
            sl, sr, ss = saturate_wheels(wl[i], wr[i], 25.0, pol)
            assert (bl[i], br[i], bs[i]) == (sl, sr, ss)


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
