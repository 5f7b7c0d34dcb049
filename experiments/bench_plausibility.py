"""Cost of measuring contact plausibility every physics step, in one process.

Interleaved, best of N (robust to other load on a shared machine): (1) a bare ``mj_step``
loop on the compiled scene (the sensors, plausibility ones included, are computed inside
mj_step in every loop); (2) the serial episode loop without the plausibility hook; (3) the
episode loop as shipped (:class:`pe_mujoco.engines.mujoco.plausibility.PlausibilityHook`: one copy
of the
sensor history per control step, vectorised reductions every 256 control steps). Prints
physics steps per second and the ratios; the target is episode loop (3) >= 0.8 x bare.

    python experiments/bench_plausibility.py [--scenario pursuit-case2] [--repeats 7]
"""

from __future__ import annotations

import argparse
import time

import mujoco

from pe_mujoco.engines.mujoco.plausibility import PlausibilityHook
from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config
from pe_mujoco.spec.scenarios import get_scenario


def _episode(scenario, with_hook: bool) -> tuple[float, int]:
    cfg = mujoco_config(scenario)
    ep = Episode(scenario, cfg, physics=build_physics(cfg))
    if not with_hook:
        ep.hooks = [h for h in ep.hooks if not isinstance(h, PlausibilityHook)]
    t0 = time.perf_counter()
    traj = ep.run()
    wall = time.perf_counter() - t0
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


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="pursuit-case2")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    sc = get_scenario(args.scenario, {"capture_radius": 0.1, "mujoco.pass_through": True})
    best = {"bare": 0.0, "no_hook": 0.0, "hook": 0.0}
    n = 0
    for _ in range(args.repeats):
        r, n = _episode(sc, True)
        best["hook"] = max(best["hook"], r)
        r, _ = _episode(sc, False)
        best["no_hook"] = max(best["no_hook"], r)
        best["bare"] = max(best["bare"], _bare(sc, n))
    print(f"scenario {sc.name}: {n} physics steps per run, best of {args.repeats}")
    for k, v in best.items():
        print(f"{k:<8}: {v:12.0f} steps/s  ratio to bare {v / best['bare']:.3f}")
    print(f"plausibility hook costs {1 - best['hook'] / best['no_hook']:.1%} of the episode loop")
    return best


if __name__ == "__main__":
    main()
