"""The batched MuJoCo kernel with and without each episode's verdicts (issue 17): one task of
global-law episodes (the example pursuit-theorem2-random, headings spread) run by the sweep's
runner with ``verdicts=True`` (the series the verdicts read rebuilt as the batch runs, each
episode judged when it ends: pe_mujoco.engines.mujoco.batch_series) and ``verdicts=False``
(the static check only). Pairs interleaved in one process; prints each pair's times, their
ratio and the peak traced Python memory of each.

    python experiments/bench_batch_verdicts.py [--episodes 32] [--t-final 5] [--pairs 3] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc
from pathlib import Path
from types import SimpleNamespace

from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.studies.execute import _run_mujoco

EXAMPLE = str(Path(__file__).resolve().parent / "examples" / "pursuit-theorem2-random.toml")


def _episodes(n: int, t_final: float) -> list:
    out = []
    for i in range(n):
        sc = get_scenario(EXAMPLE, {"t_final": t_final, "pursuer.theta": 0.1 * i})
        out.append(SimpleNamespace(scenario=sc, config=sc.mujoco, seed=i))
    return out


def _peak_mb(eps, verdicts: bool) -> float:
    tracemalloc.start()
    try:
        _run_mujoco(eps, 1, verdicts=verdicts)
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def main(argv=None) -> float:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--t-final", type=float, default=5.0)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--smoke", action="store_true", help="4 episodes of 1 s, one pair")
    a = ap.parse_args(argv)
    if a.smoke:
        a.episodes, a.t_final, a.pairs = 4, 1.0, 1
    eps = _episodes(a.episodes, a.t_final)
    _run_mujoco(eps[:2], 1)  # compile the scene once
    ratios = []
    for p in range(a.pairs):
        times = {}
        for v in (False, True) if p % 2 == 0 else (True, False):
            t0 = time.perf_counter()
            rows = _run_mujoco(eps, 1, verdicts=v)
            times[v] = time.perf_counter() - t0
            judged = ["assumptions_met" in r for r in rows if r["status"] != "error"]
            assert all(judged) if v else not any(judged)
        ratios.append(times[True] / times[False])
        print(f"pair {p + 1}: static check {times[False]:.2f} s, verdicts {times[True]:.2f} s, "
              f"ratio {ratios[-1]:.3f}")  # fmt: skip
    with_mb, without_mb = _peak_mb(eps, True), _peak_mb(eps, False)
    med = statistics.median(ratios)
    print(f"{a.episodes} episodes of {a.t_final:g} s: verdicts / static check, median ratio "
          f"{med:.3f}; peak traced memory {with_mb:.1f} MB / {without_mb:.1f} MB")  # fmt: skip
    return med


if __name__ == "__main__":
    main()
