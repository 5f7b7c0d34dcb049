"""Throughput of the MuJoCo episode loop against a bare mj_step loop on the same model.

In one process: (1) a bare ``mj_step`` loop (one call per physics step, nothing else) on the
compiled pursuit/evasion scene, robots rolling; (2) the full episode loop of
:func:`pe_mujoco.engines.mujoco.serial.simulate_mujoco` (laws, opponent, polar errors, wheel layers,
logging) for the same number of physics steps. Prints both throughputs (physics steps per
second of wall time) and their ratio; the target is a ratio >= 0.8.

    python experiments/bench.py [--scenario pursuit-case2] [--repeats 3] [--smoke]

``--smoke`` runs a few hundred steps (used by the tests).
"""

from __future__ import annotations

import argparse
import time

import mujoco

from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config
from pe_mujoco.spec.scenarios import get_scenario


def bare_steps_per_s(scenario, n_steps: int) -> float:
    """Physics steps per second of a bare mj_step loop on the scenario's compiled model."""
    episode = Episode(scenario)
    episode.reset()  # same state as an episode start: both robots rolling
    m, d = episode.sp.model, episode.sp.data
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(n_steps):
        step(m, d)
    return n_steps / (time.perf_counter() - t0)


def episode_steps_per_s(scenario) -> tuple[float, int]:
    """(physics steps per second, physics steps) of one full episode loop."""
    cfg = mujoco_config(scenario)
    physics = build_physics(cfg)
    episode = Episode(scenario, cfg, physics=physics)
    t0 = time.perf_counter()
    traj = episode.run()
    wall = time.perf_counter() - t0
    n_steps = (len(traj.t) - 1) * episode.nsub
    return n_steps / wall, n_steps


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="pursuit-case2")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--smoke", action="store_true", help="a few hundred steps only")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: allowed an integer >= 1")
    overrides = {"capture_radius": 0.1, "mujoco.pass_through": True}
    if args.smoke:
        overrides["t_final"] = 1.0
        args.repeats = 1
    scenario = get_scenario(args.scenario, overrides)
    best_ep, n_steps = 0.0, 0
    best_bare = 0.0
    for _ in range(args.repeats):  # interleaved, best of N: robust to other load
        ep, n_steps = episode_steps_per_s(scenario)
        best_ep = max(best_ep, ep)
        best_bare = max(best_bare, bare_steps_per_s(scenario, n_steps))
    ratio = best_ep / best_bare
    print(f"scenario {scenario.name}: {n_steps} physics steps per run, best of {args.repeats}")
    print(f"bare mj_step loop : {best_bare:12.0f} steps/s")
    print(f"episode loop      : {best_ep:12.0f} steps/s  (laws + wheel layers + logging)")
    print(f"ratio             : {ratio:12.3f}  (target >= 0.8)")
    return {"bare_steps_per_s": best_bare, "episode_steps_per_s": best_ep, "ratio": ratio}


if __name__ == "__main__":
    main()
