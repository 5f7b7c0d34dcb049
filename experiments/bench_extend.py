"""``--extend`` against a clean run: the same 10,000-episode kinematic sweep run into a fresh
folder, and run with ``extend=True`` into a folder that already holds another 10,000-episode
sweep (another random seed). Pairs interleaved; prints each pair's times and their ratio
(target: about 1; issue 19 measured 49x before the fix, the tasks cut to 8 episodes).

    python experiments/bench_extend.py [--episodes 10000] [--pairs 2] [--workers 2] [--smoke]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from pe_mujoco.studies.sweep import parse_spec, read_results, run_sweep


def _spec(n: int, seed: int):
    return parse_spec(
        {
            "name": "bench-extend",
            "base": "pursuit-case1",
            "set": {"capture_radius": 0.1},
            "random": {
                "n": n,
                "seed": seed,
                "ic.rho0": {"uniform": [2.0, 12.0]},
                "ic.delta0": {"uniform": ["-pi", "pi"]},
                "ic.gamma0": {"uniform": ["-pi", "pi"]},
            },
        }
    )


def main(argv=None) -> list[float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10_000)
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--smoke", action="store_true", help="one pair of 200 episodes, 1 worker")
    args = ap.parse_args(argv)
    if args.smoke:
        args.episodes, args.pairs, args.workers = 200, 1, 1
    first, second = _spec(args.episodes, 7), _spec(args.episodes, 8)
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.pairs):
            ext = Path(tmp) / f"ext{i}"
            run_sweep(first, ext, workers=args.workers, progress=False)  # not timed
            t0 = time.perf_counter()
            run_sweep(second, Path(tmp) / f"clean{i}", workers=args.workers, progress=False)
            clean = time.perf_counter() - t0
            t0 = time.perf_counter()
            rep = run_sweep(second, ext, workers=args.workers, progress=False, extend=True)
            extend = time.perf_counter() - t0
            assert rep.n_run == args.episodes
            assert len(read_results(ext)["episode_id"]) == 2 * args.episodes
            ratios.append(extend / clean)
            print(
                f"pair {i}: clean {clean:.2f} s, --extend {extend:.2f} s, "
                f"ratio {extend / clean:.2f}"
            )
    return ratios


if __name__ == "__main__":
    main()
