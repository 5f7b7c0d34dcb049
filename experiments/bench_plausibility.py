"""Cost of measuring contact plausibility every physics step, in one process.

Interleaved, best of N (robust to other load on a shared machine): (1) a bare ``mj_step``
loop on the compiled scene (the sensors, plausibility ones included, are computed inside
mj_step in every loop); (2) the serial episode loop without the plausibility hook; (3) the
episode loop as shipped (:class:`pe_mujoco.engines.mujoco.plausibility.PlausibilityHook`:
one copy of the used sensor columns per control step, vectorised reductions); (4) with
``--batch N``, N episodes through :func:`pe_mujoco.engines.mujoco.batch.run_batch` (its
monitor's buffer and episodes per second), interleaved with the same batch whose monitor
also keeps the old full-history buffer (:class:`_OldBuffer`): the buffer's cost, all else
equal. Prints physics steps per second and the ratios; the target is episode loop (3)
>= 0.8 x bare. Then the bare physics of the shipped scene against the same scene with the
issue-20 contact changes undone (fixed casters, dynamic wheel contacts), compiled in this
process, interleaved: the model's cost ratio (target >= 0.9).

    python experiments/bench_plausibility.py [--scenario pursuit-case2] [--repeats 7]
        [--batch 32] [--smoke]

``--smoke``: a 0.5 s episode, one repeat, a batch of 4 (tests/test_plausibility.py runs it).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import pe_mujoco.engines.mujoco.batch as batch_kernel
import pe_mujoco.engines.mujoco.serial as serial
from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch
from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook
from pe_mujoco.engines.mujoco.plausibility import PlausibilityMonitor
from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config
from pe_mujoco.spec.scenarios import get_scenario


class _Off(EpisodeHook):
    """Stands in for the plausibility hook in run (2): measures nothing."""

    def __init__(self, log=None) -> None:
        pass

    def finish(self, n: int) -> dict:
        return {"plausibility": {}}


def _episode(scenario, with_hook: bool) -> tuple[float, int]:
    cfg = mujoco_config(scenario)
    ep = Episode(scenario, cfg, physics=build_physics(cfg))
    shipped = serial.PlausibilityHook
    if not with_hook:
        serial.PlausibilityHook = _Off  # the kernel adds the hook itself in every run
    try:
        t0 = time.perf_counter()
        traj = ep.run()
        wall = time.perf_counter() - t0
    finally:
        serial.PlausibilityHook = shipped
    n = (len(traj.t) - 1) * ep.nsub
    return n / wall, n


def _bare(scenario, n_steps: int) -> float:
    ep = Episode(scenario)
    ep.reset()
    m, d = ep.sp.model, ep.sp.data
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(n_steps):
        step(m, d)
    return n_steps / (time.perf_counter() - t0)


def _scene_models(scenario) -> dict:
    """{"shipped": compiled scene, "fixed casters, dynamic contacts": the same scene with the
    issue-20 contact changes undone in its MJCF (caster mount joints removed, so the balls
    are fixed to the chassis at the same place; wheel-ground pairs removed, wheels colliding
    through contype/conaffinity again)}: the model before, compiled in this process."""
    from dm_control import mjcf

    from pe_mujoco.engines.mujoco.episode.scene import scene_for

    cfg = mujoco_config(scenario)
    out = {"shipped": mjcf.Physics.from_mjcf_model(scene_for(cfg)[0].mjcf_model).model.ptr}
    arena, robots = scene_for(cfg)
    for pair in list(arena.mjcf_model.contact.get_children("pair")):
        pair.remove()
    for robot in robots.values():
        for g in robot.wheel_geoms:
            g.contype, g.conaffinity = 2, 1
        for j in robot.mjcf_model.find_all("joint"):
            if j.name.endswith("caster_spring"):
                j.remove()
    for key in arena.mjcf_model.find_all("key"):
        key.remove()
    model = mjcf.Physics.from_mjcf_model(arena.mjcf_model).model.ptr
    out["fixed casters, dynamic contacts"] = model
    return out


def _steps_per_s(model, n_steps: int) -> float:
    """Bare mj_step rate of ``model`` with both robots driving at 10 rad/s from qpos0."""
    d = mujoco.MjData(model)
    d.ctrl[:] = 10.0
    t0 = time.perf_counter()
    mujoco.mj_step(model, d, n_steps)
    return n_steps / (time.perf_counter() - t0)


class _OldBuffer(PlausibilityMonitor):
    """The shipped monitor plus the buffer it had before issue 20: every history column of
    every simulation copied each control step into 256 x nsim x nhistory doubles (18 MB at
    32 episodes), so a batch pays the old buffer's memory traffic, all else equal."""

    def __init__(self, model, nsim: int = 1, **kw) -> None:
        super().__init__(model, nsim=nsim, **kw)
        self._old = np.zeros((256, nsim, int(model.nhistory)))
        self._k = 0

    def record(self, history, active=None) -> None:
        self._old[self._k] = history
        self._k = (self._k + 1) % len(self._old)
        super().record(history, active)


def _batch(scenario, n: int, monitor=PlausibilityMonitor) -> float:
    """Episodes per second of ``n`` copies of ``scenario`` in one run_batch call, the batch
    kernel's monitor class ``monitor``."""
    eps = [BatchEpisode(scenario, seed=i) for i in range(n)]
    shipped = batch_kernel.PlausibilityMonitor
    batch_kernel.PlausibilityMonitor = monitor
    try:
        t0 = time.perf_counter()
        run_batch(eps)
        return n / (time.perf_counter() - t0)
    finally:
        batch_kernel.PlausibilityMonitor = shipped


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="pursuit-case2")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--batch", type=int, default=0, help="also time N batched episodes")
    ap.add_argument("--smoke", action="store_true", help="seconds: a check that it runs")
    args = ap.parse_args(argv)
    over = {"capture_radius": 0.1, "mujoco.pass_through": True}
    if args.smoke:
        over["t_final"] = 0.5
        args.repeats, args.batch = 1, args.batch or 4
    sc = get_scenario(args.scenario, over)
    best = {"bare": 0.0, "no_hook": 0.0, "hook": 0.0}
    if args.batch:
        best["batch"] = best["old_buffer"] = 0.0
    n = 0
    for _ in range(args.repeats):
        r, n = _episode(sc, True)
        best["hook"] = max(best["hook"], r)
        r, _ = _episode(sc, False)
        best["no_hook"] = max(best["no_hook"], r)
        best["bare"] = max(best["bare"], _bare(sc, n))
        if args.batch:
            best["batch"] = max(best["batch"], _batch(sc, args.batch))
            best["old_buffer"] = max(best["old_buffer"], _batch(sc, args.batch, _OldBuffer))
    print(f"scenario {sc.name}: {n} physics steps per run, best of {args.repeats}")
    for k in ("bare", "no_hook", "hook"):
        v = best[k]
        print(f"{k:<8}: {v:12.0f} steps/s  ratio to bare {v / best['bare']:.3f}")
    print(f"plausibility hook costs {1 - best['hook'] / best['no_hook']:.1%} of the episode loop")
    models = _scene_models(sc)
    rate = dict.fromkeys(models, 0.0)
    for _ in range(args.repeats):  # interleaved, best of
        for name, model in models.items():
            rate[name] = max(rate[name], _steps_per_s(model, max(500, n // 4)))
    for name, r in rate.items():
        print(f"model {name:<32}: {r:12.0f} steps/s")
    ratio = rate["shipped"] / rate["fixed casters, dynamic contacts"]
    print(f"model cost: shipped / before = {ratio:.3f}")
    if args.batch:
        steps, nsim, cols = PlausibilityMonitor(Episode(sc).sp.model, nsim=args.batch).buffer_shape
        print(
            f"batch of {args.batch}: {best['batch']:.2f} episodes/s; monitor buffer "
            f"{8 * steps * nsim * cols / 1e6:.3f} MB ({steps} control steps x "
            f"{cols} columns); with the old full-history buffer "
            f"{best['old_buffer']:.2f} episodes/s: ratio {best['batch'] / best['old_buffer']:.3f}"
        )
    return best


if __name__ == "__main__":
    main()
