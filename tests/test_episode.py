"""One episode definition: the composer task, the serial kernel and the batched kernel run
the same episode (pe_mujoco.engines.mujoco.episode), options included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch
from pe_mujoco.engines.mujoco.episode import build_plan, rules
from pe_mujoco.engines.mujoco.serial import simulate_mujoco
from pe_mujoco.engines.mujoco.tasks import law_policy, load
from pe_mujoco.spec.errors import ActionError
from pe_mujoco.spec.scenarios import get_scenario

#: Every option the serial loop has, at once: actuation latency, pose and heading noise, the
#: opponent's measured speed, and a saturation policy with a wheel-speed limit that binds.
OPTIONS = {
    "mujoco.latency_steps": 2,
    "mujoco.pose_noise_m": 0.003,
    "mujoco.heading_noise_rad": 0.003,
    "mujoco.measured_opponent_speed": True,
    "mujoco.saturation_policy": "steer-first",
    "mujoco.wheel_speed_limit_rad_s": 18.0,
}
#: Pursuit case 1 to its capture (at 16.8 s; the noise keeps the c/rho gain from a 0.1 m one).
PURSUIT = {"capture_radius": 0.3, "t_final": 25.0, **OPTIONS}


def _task_run(name, overrides, seed):
    """(poses (n, 2, 3) true x, y, yaw after each step, status, steps, errors) of law_policy."""
    env = load(name, overrides=overrides, seed=seed)
    policy = law_policy(env)
    ts = env.reset()
    sp = env.task._sp
    poses = [[sp.pursuer_pose(), sp.evader_pose()]]
    while not ts.last():
        ts = env.step(policy(ts))
        poses.append([sp.pursuer_pose(), sp.evader_pose()])
    return np.array(poses), env.task.status, env.task.steps, env.task.true_polar_errors


def _wrapped(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        pytest.param("pursuit-case1", PURSUIT, marks=pytest.mark.slow),
        ("evasion-case1", {"t_final": 4.0, **OPTIONS}),
    ],
)
def test_task_serial_batch_same_episode(name, overrides):
    seed = 3
    sc = get_scenario(name, overrides)
    tr = simulate_mujoco(sc, seed=seed)
    poses, status, steps, final = _task_run(name, overrides, seed)
    (b,) = run_batch([BatchEpisode(sc, seed=seed)])
    if name.startswith("pursuit"):
        assert tr.status == "captured"  # a full pursuit case, to the capture
        assert tr.extra["pursuer_saturated"].any()  # the saturation policy acted
    # the task: same status, same capture step, same poses
    assert status == tr.status and steps == len(tr.t) - 1
    serial = np.stack([tr.pursuer_pose, tr.evader_pose], axis=1)
    assert np.abs(poses[..., :2] - serial[..., :2]).max() < 1e-9
    assert np.abs(_wrapped(poses[..., 2] - serial[..., 2])).max() < 1e-9
    assert final == pytest.approx((tr.rho[-1], tr.delta[-1], tr.gamma[-1]), abs=1e-9)
    # the batched kernel: same status, event and end times, extremes and final errors
    assert b["status"] == tr.status
    assert b["end_time"] == pytest.approx(tr.t[-1], abs=1e-12)
    if tr.captured:
        assert b["event_time"] == pytest.approx(tr.capture_time, abs=1e-9)
    assert b["min_range"] == pytest.approx(tr.rho.min(), abs=1e-9)
    assert (b["final_rho"], b["final_delta"], b["final_gamma"]) == pytest.approx(
        (tr.rho[-1], tr.delta[-1], tr.gamma[-1]), abs=1e-9
    )


def test_options_change_the_task_run():
    """The options are honoured, not accepted and ignored; the seed draws the noise."""
    short = {"t_final": 1.0}
    noisy = {**short, "mujoco.pose_noise_m": 0.01}
    nominal = _task_run("pursuit-case2", short, 1)[0]
    latent = _task_run("pursuit-case2", {**short, "mujoco.latency_steps": 10}, 1)[0]
    runs = [_task_run("pursuit-case2", noisy, seed)[0] for seed in (1, 1, 2)]
    assert np.abs(latent - nominal).max() > 1e-4 and np.abs(runs[0] - nominal).max() > 1e-4
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.abs(runs[2] - runs[0]).max() > 1e-6


def test_task_starts_without_torque_kick_and_runs_the_plans_steps():
    env = load("pursuit-case2", overrides={"t_final": 0.2})
    policy = law_policy(env)
    ts = env.reset()
    ts = env.step(policy(ts))
    # the servos see the rolling wheels from the first sub-step: the wheels after one step
    # are the serial kernel's (with the kick of a stale actuator_velocity: 0.057 rad/s off)
    wheels = env.physics.data.qvel[env.task._sp.pursuer.wheel_qvel]
    serial = simulate_mujoco(env.task.scenario).extra["pursuer_wheel_speed_rad_s"][1]
    assert np.abs(wheels - serial).max() < 1e-9
    n = 1
    while not ts.last():
        ts = env.step(policy(ts))
        n += 1
    assert n == build_plan(env.task.scenario).last_step == 20
    assert env.task.status == rules.TIME_LIMIT and ts.discount == 1.0
    for action in ([1.0], [np.nan, 0.0], [-1.0, 0.0], [1.0, 1e6]):
        env.reset()
        with pytest.raises(ActionError, match="action"):
            env.step(np.array(action))


def test_hooks_see_every_step_and_change_nothing(short):
    """One hook each: a per-physics-step observer in both kernels sees every step; the runs
    are unchanged (stepping one physics step at a time is the same mj_step)."""
    from pe_mujoco.engines.mujoco.episode.hooks import BatchHook, EpisodeHook

    class Count(EpisodeHook):
        per_physics_step = True

        def start(self, plan, sp):
            self.control, self.physics = 0, 0

        def control_step(self, k, sp):
            self.control += 1

        def physics_step(self, sp):
            self.physics += 1

        def finish(self, n):
            return {"steps": np.full(n, self.physics), "controls": self.control}

    class BatchCount(BatchHook):
        per_physics_step = True

        def start(self, plans, batch, sp):
            self.physics = np.zeros(len(plans), int)

        def physics_step(self, batch, ids):
            self.physics[ids] += 1

        def finish(self, n_samples):
            return [{"physics_steps": int(p)} for p in self.physics]

    sc = short("pursuit-case2")
    hook = Count()
    tr = simulate_mujoco(sc, hooks=[hook])
    plain = simulate_mujoco(sc)
    np.testing.assert_array_equal(tr.pursuer_pose, plain.pursuer_pose)
    nsub = build_plan(sc).nsub
    assert tr.meta["hooks"]["controls"] == len(tr.t) and hook.physics == (len(tr.t) - 1) * nsub
    assert tr.extra["steps"].shape == tr.t.shape
    (b,) = run_batch([BatchEpisode(sc)], hooks=[BatchCount()])
    (b0,) = run_batch([BatchEpisode(sc)])
    assert b["physics_steps"] == hook.physics
    assert b["final_rho"] == b0["final_rho"] and b["min_range"] == b0["min_range"]
