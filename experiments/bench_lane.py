"""Where the compiled lane pays off: its fixed cost per process against what it saves per sample.

pe_mujoco.engines.mujoco.episode.lane takes the compiled control step (numba) in a process
once that process has been asked for ``BREAK_EVEN_SAMPLES`` control samples; below that the
Python step, the same numbers. This script measures the two figures that constant rests on:

    fixed cost     fresh processes running one 0.05 s pursuit-case1 episode, lane forced on
                   (PE_MUJOCO_COMPILED=1) and off (=0), paired and interleaved: the median
                   of the per-round differences of wall time (s): numba's import, its
                   registries, the kernels loaded from its cache
    per sample     in one process, the serial kernel on the same episodes (pursuit-case2,
                   capture 0.1 m, pass-through, ``--t-final`` s) on each lane, paired
                   rounds: wall time per control sample (us) of each, and the saving
    break-even     fixed cost / saving per sample, in control samples, against the module's
                   BREAK_EVEN_SAMPLES

    python experiments/bench_lane.py [--rounds 5] [--episodes 4] [--t-final 4] [--smoke]

``--smoke``: 1 round of 1 episode of 0.2 s (a test runs it).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

from pe_mujoco.engines.mujoco.episode import lane
from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config
from pe_mujoco.spec.scenarios import get_scenario

CHILD = (
    "from pe_mujoco.engines.mujoco.serial import Episode\n"
    "from pe_mujoco.spec.scenarios import get_scenario\n"
    "Episode(get_scenario('pursuit-case1', {'t_final': 0.05})).run()\n"
)


def _child(on: bool) -> float:
    """Wall time (s) of a fresh process running CHILD on the lane forced on or off."""
    env = {**os.environ, lane.ENV: "1" if on else "0"}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", CHILD], env=env, check=True)
    return time.perf_counter() - t0


def _serial(on: bool, scenarios, sp) -> tuple[int, float]:
    """(control samples, wall s) of the serial kernel on ``scenarios``, lane on or off."""
    os.environ[lane.ENV] = "1" if on else "0"
    samples, t0 = 0, time.perf_counter()
    for sc in scenarios:
        tr = Episode(sc, physics=sp).run()
        samples += len(tr.t)
    return samples, time.perf_counter() - t0


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="paired rounds (default 5)")
    ap.add_argument("--episodes", type=int, default=4, help="serial episodes per round")
    ap.add_argument("--t-final", type=float, default=4.0, help="episode length, s")
    ap.add_argument("--smoke", action="store_true", help="1 round, 1 episode of 0.2 s")
    a = ap.parse_args(argv)
    if a.smoke:
        a.rounds, a.episodes, a.t_final = 1, 1, 0.2
    old = os.environ.get(lane.ENV)
    try:
        fixed = []
        for r in range(a.rounds):  # order alternated: neither always first
            t = {on: _child(on) for on in ((True, False) if r % 2 == 0 else (False, True))}
            fixed.append(t[True] - t[False])
        scenarios = [
            get_scenario("pursuit-case2", {"t_final": a.t_final, "capture_radius": 0.1,
                                           "mujoco.pass_through": True,
                                           "evader.x": 3.0 + i, "evader.y": 1.0 - i})
            for i in range(a.episodes)
        ]  # fmt: skip
        sp = build_physics(mujoco_config(scenarios[0]))  # (dm_control Physics, ScenePhysics)
        _serial(True, scenarios[:1], sp)  # warm-up: the kernels loaded in this process
        _serial(False, scenarios[:1], sp)
        per = {True: [], False: []}
        for r in range(a.rounds):
            for on in (True, False) if r % 2 == 0 else (False, True):
                n, s = _serial(on, scenarios, sp)
                per[on].append(1e6 * s / n)
    finally:
        if old is None:
            os.environ.pop(lane.ENV, None)
        else:
            os.environ[lane.ENV] = old
    saving = [py - c for py, c in zip(per[False], per[True], strict=True)]
    f_med, s_med = statistics.median(fixed), statistics.median(saving)
    even = f_med / (s_med * 1e-6) if s_med > 0 else float("inf")
    print(f"fixed cost of the compiled lane per process: {f_med:.3f} s median "
          f"[{min(fixed):.3f}, {max(fixed):.3f}] over {a.rounds} paired rounds")  # fmt: skip
    print(f"serial kernel, us per control sample: Python {statistics.median(per[False]):.1f}, "
          f"compiled {statistics.median(per[True]):.1f}; saving {s_med:.1f} "
          f"[{min(saving):.1f}, {max(saving):.1f}]")  # fmt: skip
    print(f"break-even: {even:,.0f} control samples "
          f"(lane.BREAK_EVEN_SAMPLES = {lane.BREAK_EVEN_SAMPLES:,})")  # fmt: skip
    return {"fixed_s": f_med, "saving_us": s_med, "break_even": even}


if __name__ == "__main__":
    main()
