"""Throughput of the MuJoCo episode loop against a bare mj_step loop on the same model.

In one process: (1) a bare ``mj_step`` loop (one call per physics step, nothing else) on the
compiled pursuit/evasion scene, robots rolling; (2) the full episode loop of
:func:`pe_mujoco.engines.mujoco.serial.simulate_mujoco` (laws, opponent, polar errors, wheel layers,
logging) for the same number of physics steps, on each control-step lane
(pe_mujoco.engines.mujoco.episode.lane: the compiled one, ``PE_MUJOCO_COMPILED=1``, what long
runs and sweeps take; the Python one, ``=0``, what a short run in a fresh process takes).
Prints the throughputs (physics steps per second of wall time) and their ratios, the median
[min, max] of the per-round ratios of paired, interleaved rounds (``experiments/paired.py``,
the statistic of every bench here); the target is a ratio >= 0.8.

    python experiments/bench.py [--scenario pursuit-case2] [--repeats 7] [--smoke]

``--smoke`` runs a few hundred steps (used by the tests).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import mujoco

sys.path.insert(0, str(Path(__file__).resolve().parent))  # paired.py, also under runpy
from paired import paired_ratios, print_table  # noqa: E402

from pe_mujoco.engines.mujoco.episode import lane  # noqa: E402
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


def episode_loop(scenario, physics, compiled: bool = True) -> tuple[int, float]:
    """(physics steps, wall s) of one full episode loop on a compiled model reused, on the
    compiled lane or the Python one (the lane's variable set for the call)."""
    old = os.environ.get(lane.ENV)
    os.environ[lane.ENV] = "1" if compiled else "0"
    try:
        episode = Episode(scenario, mujoco_config(scenario), physics=physics)
        t0 = time.perf_counter()
        traj = episode.run()
        wall = time.perf_counter() - t0
    finally:
        if old is None:
            os.environ.pop(lane.ENV, None)
        else:
            os.environ[lane.ENV] = old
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
            "episode loop, Python lane": lambda: episode_loop(scenario, physics, False),
        },
        baseline="bare mj_step loop",
        repeats=args.repeats,
    )
    print(f"scenario {scenario.name}: {n_steps} physics steps per run")
    print_table(stats, notes={"episode loop": "(compiled lane: laws + wheel layers + logging; "
                                              "target >= 0.8)"})  # fmt: skip
    bare, ep = stats["bare mj_step loop"], stats["episode loop"]
    py = stats["episode loop, Python lane"]
    return {
        "ratio_python_lane": py.median_ratio,
        "bare_steps_per_s": bare.median_throughput,
        "episode_steps_per_s": ep.median_throughput,
        "ratio": ep.median_ratio,
        "ratio_min": ep.min_ratio,
        "ratio_max": ep.max_ratio,
    }


if __name__ == "__main__":
    main()
