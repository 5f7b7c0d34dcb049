"""Why mujoco.batch's second thread does or does not pay: ``Batch.step`` alone (no control, no
monitor) on bench_ceiling's scene and episodes, against ``mujoco.rollout`` on the same start
states, at 1 and 2 threads.

Variants (each the same physics steps from the same start states, set points held):

    rollout 1T / 2T            mujoco.rollout, one call for the whole horizon (the ceiling)
    Batch.step nstep=5, 1T/2T  one call per control step, persistent=True: what run_batch does
    Batch.step nstep=5, 1T/2T, not persistent   the same with one MjData per thread
    Batch.step nstep=1000, 1T/2T  one call per 1000 physics steps, persistent=True

Prints the paired ratios to rollout on one thread (``experiments/paired.py``), and for each
variant the median CPU time over wall time (2.0: both cores busy), and the load average
before and after: on this shared 2-core machine a Batch.step call of a few milliseconds waits
for both its threads, so it loses the second one whenever another process holds a core.

    python experiments/bench_batch_step.py [--episodes 32] [--samples 200] [--repeats 5]
                                           [--smoke]

``--smoke``: 4 episodes, 1 round (a test runs it in seconds).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout
from mujoco.batch import Batch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ceiling import scenarios  # noqa: E402
from paired import paired_ratios, print_table  # noqa: E402

from pe_mujoco.engines.mujoco import batch as B  # noqa: E402
from pe_mujoco.engines.mujoco.episode.plan import build_plan, write_start  # noqa: E402
from pe_mujoco.spec.config import mujoco_config  # noqa: E402

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--samples", type=int, default=200, help="control steps per variant")
    ap.add_argument("--repeats", type=int, default=5, help="paired rounds")
    ap.add_argument("--smoke", action="store_true", help="4 episodes, 1 round")
    args = ap.parse_args(argv)
    if args.smoke:
        args.episodes, args.repeats = 4, 1
    for name, v in (("--episodes", args.episodes), ("--samples", args.samples),
                    ("--repeats", args.repeats)):  # fmt: skip
        if v < 1:
            ap.error(f"{name} {v}: allowed >= 1")
    scs = scenarios(args.episodes, 4.0, 0)
    cfgs = [mujoco_config(s) for s in scs]
    sp = B._scene(cfgs[0], 1)
    m = sp.model
    plans = [build_plan(s, c, 0, sp.timestep) for s, c in zip(scs, cfgs, strict=True)]
    nsub, n = plans[0].nsub, len(plans)
    nstep = args.samples * nsub
    if nstep % 1000:
        nstep = 1000 * max(1, round(nstep / 1000))  # whole calls of 1000 steps
    steps = n * nstep

    def make(nthread: int, persistent: bool) -> Batch:
        b = Batch(m, n, nthread=nthread, persistent=persistent)
        B._expand_model_fields(b, sp, cfgs)
        q, v, c = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        write_start(q, v, c, sp.robots, plans)
        b.forward()
        return b

    ref = make(1, True)  # the start states, for rollout
    x0 = np.zeros((n, mujoco.mj_stateSize(m, STATE)))
    d = mujoco.MjData(m)
    for i in range(n):
        ref.get_data(i, d)
        mujoco.mj_getState(m, d, x0[i], STATE)
    controls = np.repeat(np.array(ref.bind("ctrl"))[:, None, :], nstep, axis=1)
    datas = [mujoco.MjData(m) for _ in range(2)]
    pool = rollout.Rollout(nthread=2)
    cpu: dict[str, list[float]] = {}

    def timed(name, f):
        def run():
            c0, t0 = time.process_time(), time.perf_counter()
            f()
            wall = time.perf_counter() - t0
            cpu.setdefault(name, []).append((time.process_time() - c0) / wall)
            return steps, wall

        return run

    def batch(nthread, persistent, per):
        def f():
            b = make(nthread, persistent)
            for _ in range(nstep // per):
                b.step(nstep=per)

        return f

    variants = {
        "rollout 1T": lambda: rollout.rollout(m, datas[0], x0, controls, nstep=nstep),
        "rollout 2T": lambda: pool.rollout(m, datas, x0, controls, nstep=nstep),
    }
    for nt in (1, 2):
        variants[f"Batch.step nstep={nsub}, {nt}T"] = batch(nt, True, nsub)
        variants[f"Batch.step nstep={nsub}, {nt}T, not persistent"] = batch(nt, False, nsub)
        variants[f"Batch.step nstep=1000, {nt}T"] = batch(nt, True, 1000)
    load0 = os.getloadavg()[0]
    try:
        stats = paired_ratios(
            {k: timed(k, f) for k, f in variants.items()}, baseline="rollout 1T",
            repeats=args.repeats,
        )  # fmt: skip
    finally:
        pool.close()
    print(f"{n} episodes x {nstep} physics steps; load average {load0:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after (2 cores)")  # fmt: skip
    notes = {k: f"CPU / wall {statistics.median(v):.2f}" for k, v in cpu.items()}
    print_table(stats, notes=notes)
    return {"stats": stats, "cpu_over_wall": {k: statistics.median(v) for k, v in cpu.items()}}


if __name__ == "__main__":
    main()
