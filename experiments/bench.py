"""Throughput of the MuJoCo episode loop against a bare mj_step loop on the same model.

In one process: (1) a bare ``mj_step`` loop (one call per physics step, nothing else) on the
compiled pursuit/evasion scene, robots rolling; (2) the full episode loop of
:func:`pe_mujoco.engines.mujoco.serial.simulate_mujoco` (laws, opponent, polar errors, wheel layers,
logging) for the same number of physics steps. Prints both throughputs (physics steps per
second of wall time) and their ratio, the median [min, max] of the per-round ratios of
paired, interleaved rounds (``experiments/paired.py``, the statistic of every bench here);
the target is a ratio >= 0.8.

    python experiments/bench.py [--scenario pursuit-case2] [--repeats 7] [--smoke]

``--smoke`` runs a few hundred steps (used by the tests).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco

sys.path.insert(0, str(Path(__file__).resolve().parent))  # paired.py, also under runpy
from paired import paired_ratios, print_table  # noqa: E402

from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config  # noqa: E402
from pe_mujoco.spec.scenarios import get_scenario  # noqa: E402


def bare_loop(scenario, physics, n_steps: int) -> tuple[int, float]:
    """(physics steps, wall s) of a bare mj_step loop on the scenario's compiled model."""
    episode = Episode(scenario, mujoco_config(scenario), physics=physics)
    episode.reset()  # same state as an episode start: both robots rolling
    m, d = episode.sp.model, episode.sp.data
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(n_steps):
        step(m, d)
    return n_steps, time.perf_counter() - t0


def episode_loop(scenario, physics) -> tuple[int, float]:
    """(physics steps, wall s) of one full episode loop on a compiled model reused."""
    episode = Episode(scenario, mujoco_config(scenario), physics=physics)
    t0 = time.perf_counter()
    traj = episode.run()
    wall = time.perf_counter() - t0
    return (len(traj.t) - 1) * episode.nsub, wall


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="pursuit-case2")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--smoke", action="store_true", help="a few hundred steps only")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: allowed an integer >= 1")
    overrides = {"capture_radius": 0.1, "mujoco.pass_through": True}
    if args.smoke:
        overrides["t_final"] = 1.0
        args.repeats = 2
    scenario = get_scenario(args.scenario, overrides)
    physics = build_physics(mujoco_config(scenario))
    n_steps = episode_loop(scenario, physics)[0]
    stats = paired_ratios(
        {
            "bare mj_step loop": lambda: bare_loop(scenario, physics, n_steps),
            "episode loop": lambda: episode_loop(scenario, physics),
        },
        baseline="bare mj_step loop",
        repeats=args.repeats,
    )
    print(f"scenario {scenario.name}: {n_steps} physics steps per run")
    print_table(stats, notes={"episode loop": "(laws + wheel layers + logging; target >= 0.8)"})
    bare, ep = stats["bare mj_step loop"], stats["episode loop"]
    return {
        "bare_steps_per_s": bare.median_throughput,
        "episode_steps_per_s": ep.median_throughput,
        "ratio": ep.median_ratio,
        "ratio_min": ep.min_ratio,
        "ratio_max": ep.max_ratio,
    }


if __name__ == "__main__":
    main()
