"""Benchmark: kinematic Monte Carlo of teams (issue 21's target: 10,000 episodes with N = 3
pursuers in <= 15 s with 2 workers, where one-on-one takes about 5 s).

Runs E episodes of a three-pursuer Theorem-2 team (gains of falsify_known_worst.toml's box,
random evader within omega_M, random placements at 3..8 m) through
:func:`pe_mujoco.engines.kinematic.simulate_team_batch`, and the same E episodes with pursuer 1
alone through the one-pair :func:`simulate_batch`, each split over W worker processes (one
batch per worker), in paired, interleaved repeats. Prints wall times (s, including the pool's
start) and the ratio team / one-on-one (median and range over the repeats).

    python experiments/bench_team_kinematic.py [--episodes 10000] [--workers 2] [--repeats 3]
        [--seed 0] [--smoke]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

GAINS = {"kind": "global", "epsilon": 0.5, "c0": 1.0, "c": 1.0, "k": 15.0}


def _scenario(n: int):
    from pe_mujoco.spec.scenarios import scenario_from_dict

    data = {"name": f"bench-team-{n}", "role": "pursuit", "omega_max": 1.0, "t_final": 60.0,
            "capture_radius": 0.1, "evader": {"x": 0.0, "y": 0.0, "theta": 0.0},
            "law": dict(GAINS), "opponent": {"kind": "random", "speed": 1.0},
            "team": {"n": n}, "pursuer": {"x": 5.0, "y": 0.0, "theta": 0.0}}  # fmt: skip
    return scenario_from_dict(data)


def _starts(e: int, n: int, seed: int):
    rng = np.random.default_rng(seed)
    r = rng.uniform(3.0, 8.0, (e, n))
    b = rng.uniform(-math.pi, math.pi, (e, n))
    th = rng.uniform(-math.pi, math.pi, (e, n))
    P = np.stack([r * np.cos(b), r * np.sin(b), th], axis=2)
    E = np.zeros((e, 3))
    E[:, 2] = rng.uniform(-math.pi, math.pi, e)
    return P, E


def _work(args):
    kind, n, P, E = args
    from pe_mujoco.engines.kinematic import simulate_batch, simulate_team_batch

    sc = _scenario(n)
    if kind == "team":
        return int(simulate_team_batch(sc, P, E).captured.sum())
    return int(simulate_batch(_scenario(1), P[:, 0, :], E).captured.sum())


def _run(kind: str, n: int, P, E, workers: int) -> tuple[float, int]:
    t0 = time.perf_counter()
    parts = np.array_split(np.arange(len(E)), workers)
    with ProcessPoolExecutor(workers) as ex:
        caught = sum(ex.map(_work, [(kind, n, P[ix], E[ix]) for ix in parts]))
    return time.perf_counter() - t0, caught


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pursuers", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--smoke", action="store_true", help="40 episodes, 1 repeat (a test)")
    a = ap.parse_args(argv)
    if a.smoke:
        a.episodes, a.repeats = 40, 1
    if a.episodes < a.workers or a.workers < 1 or a.repeats < 1 or not 1 <= a.pursuers <= 8:
        ap.error("--episodes >= --workers >= 1, --repeats >= 1, --pursuers in 1..8")
    P, E = _starts(a.episodes, a.pursuers, a.seed)
    team, one, caught = [], [], (0, 0)
    for _ in range(a.repeats):  # paired and interleaved
        tt, ct = _run("team", a.pursuers, P, E, a.workers)
        to, co = _run("one", a.pursuers, P, E, a.workers)
        team.append(tt)
        one.append(to)
        caught = (ct, co)
    ratio = np.array(team) / np.array(one)
    print(f"{a.episodes} episodes, {a.workers} workers, {a.repeats} paired repeats "
          f"(wall time incl. the pool's start)")  # fmt: skip
    print(f"  team of {a.pursuers} (simulate_team_batch): median {np.median(team):.2f} s "
          f"[{min(team):.2f}, {max(team):.2f}], captured {caught[0]}/{a.episodes}")  # fmt: skip
    print(f"  pursuer 1 alone (simulate_batch):  median {np.median(one):.2f} s "
          f"[{min(one):.2f}, {max(one):.2f}], captured {caught[1]}/{a.episodes}")  # fmt: skip
    print(f"  ratio team / one-on-one: median {np.median(ratio):.2f} "
          f"[{ratio.min():.2f}, {ratio.max():.2f}]")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
