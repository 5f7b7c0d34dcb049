"""Sweep throughput: batched MuJoCo against serial episodes, 10,000 kinematic episodes, a
kinematic gain sweep, and the share of the sweep's time spent writing results.

    python experiments/bench_sweep.py [--mujoco-episodes 32] [--kinematic-episodes 10000]
                                      [--gain-episodes 40] [--workers N] [--smoke]

Prints, each with its target:
    mujoco batched / serial throughput   (simulated seconds per wall second)  >= 2.5
    kinematic 10,000 episodes wall time (s)                                   <= 5
    kinematic capture times vs simulate(): largest relative difference        <= 1e-3
    kinematic gain sweep, 40 episodes (one per law.k) wall time (s)           <= 3
        (and, in the same process, the same sweep with every episode in a batch of one,
        as before the serial-integrator tasks: the paired ratio)
    results writing / sweep wall time                                         <= 0.02
``--smoke`` runs a few short episodes (used by the tests).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.engines.mujoco.serial import Episode
from pe_mujoco.studies.sweep import parse_spec, read_results, resolve, run_sweep


def _spec(model: str, n: int, t_final: float, base: str = "pursuit-case2"):
    return parse_spec(
        {
            "name": f"bench-{model}",
            "base": base,
            "models": [model],
            "set": {"capture_radius": 0.1, "t_final": t_final},
            "random": {
                "n": n,
                "seed": 7,
                "ic.rho0": {"uniform": [2.0, 12.0]},
                "ic.delta0": {"uniform": ["-pi", "pi"]},
                "ic.gamma0": {"uniform": ["-pi", "pi"]},
            },
        }
    )


def bench_mujoco(n: int, t_final: float, workers: int) -> dict:
    spec = _spec("mujoco", n, t_final)
    tasks = [t for _, t in resolve(spec)]
    t0 = time.perf_counter()
    sim_serial = 0.0
    for t in tasks:
        tr = Episode(t.scenario, t.config, seed=t.seed).run()
        sim_serial += float(tr.t[-1])
    wall_serial = time.perf_counter() - t0
    out = {"serial_sim_s_per_s": sim_serial / wall_serial}
    for label, w in (("batched_1proc", 1), ("batched_pool", workers)):
        with tempfile.TemporaryDirectory() as d:
            rep = run_sweep(spec, d, workers=w, progress=False)
            cols = read_results(d)
        sim = float(np.sum(cols["end_time"]))
        out[f"{label}_sim_s_per_s"] = sim / rep.wall_s
        out[f"{label}_write_share"] = rep.write_s / rep.wall_s
    return out


def bench_kinematic(n: int, workers: int, t_final: float = 100.0, check: int = 10) -> dict:
    spec = _spec("kinematic", n, t_final, base="pursuit-case1")
    with tempfile.TemporaryDirectory() as d:
        rep = run_sweep(spec, d, workers=workers, progress=False)
        cols = read_results(d)
    tasks = resolve(spec)
    errs = []
    for _, t in tasks[:check]:
        ref = simulate(t.scenario)
        j = int(np.flatnonzero(cols["episode_id"] == t.episode_id)[0])
        if ref.captured:
            errs.append(abs(cols["capture_time"][j] / ref.capture_time - 1.0))
    return {
        "wall_s": rep.wall_s,
        "episodes": rep.n_run,
        "captured": float(np.mean(cols["captured"])),
        "max_rel_err": max(errs) if errs else float("nan"),
        "write_share": rep.write_s / rep.wall_s,
    }


def bench_gains(n: int, workers: int) -> dict:
    """A sweep over law.k (each episode its own kinematic group), now and as before."""
    from pe_mujoco.studies.sweep import execute

    spec = parse_spec(
        {
            "name": "bench-gains",
            "base": "pursuit-case2",
            "set": {"capture_radius": 0.1},
            "grid": {"law.k": [0.05 + 0.05 * i for i in range(n)]},
        }
    )
    out = {}
    for label, below in (("now", execute.SERIAL_BELOW), ("batch_of_one", 0)):
        saved, execute.SERIAL_BELOW = execute.SERIAL_BELOW, below
        try:
            with tempfile.TemporaryDirectory() as d:
                rep = run_sweep(spec, d, workers=workers, progress=False)
                cols = read_results(d)
        finally:
            execute.SERIAL_BELOW = saved
        out[f"{label}_wall_s"] = rep.wall_s
        out[f"{label}_captured"] = int(np.sum(cols["captured"]))
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mujoco-episodes", type=int, default=32)
    ap.add_argument("--mujoco-t-final", type=float, default=10.0)
    ap.add_argument("--kinematic-episodes", type=int, default=10_000)
    ap.add_argument("--gain-episodes", type=int, default=40)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--smoke", action="store_true")
    args = ap.parse_args(argv)
    if args.smoke:
        args.mujoco_episodes, args.mujoco_t_final, args.kinematic_episodes = 4, 1.0, 20
        args.gain_episodes = 4
    print(f"{os.cpu_count()} cores, {args.workers} workers")
    m = bench_mujoco(args.mujoco_episodes, args.mujoco_t_final, args.workers)
    r1 = m["batched_1proc_sim_s_per_s"] / m["serial_sim_s_per_s"]
    rp = m["batched_pool_sim_s_per_s"] / m["serial_sim_s_per_s"]
    print(f"mujoco, {args.mujoco_episodes} episodes of <= {args.mujoco_t_final:g} s:")
    print(f"  serial Episode loop     : {m['serial_sim_s_per_s']:8.1f} simulated s / s")
    print(f"  batched, 1 process      : {m['batched_1proc_sim_s_per_s']:8.1f}  ratio {r1:.2f}")
    print(f"  batched, {args.workers} processes    : {m['batched_pool_sim_s_per_s']:8.1f}  "
          f"ratio {rp:.2f}  (target >= 2.5)")  # fmt: skip
    k = bench_kinematic(args.kinematic_episodes, args.workers, 5.0 if args.smoke else 100.0)
    print(f"kinematic, {k['episodes']} pursuit episodes: {k['wall_s']:.1f} s (target <= 5), "
          f"captured {100 * k['captured']:.1f}%, capture time vs simulate() max rel. diff "
          f"{k['max_rel_err']:.1e} (target <= 1e-3)")  # fmt: skip
    g = bench_gains(args.gain_episodes, args.workers)
    print(f"kinematic gain sweep, {args.gain_episodes} episodes: {g['now_wall_s']:.2f} s "
          f"(target <= 3; {g['now_captured']} captured); all in batches of one: "
          f"{g['batch_of_one_wall_s']:.2f} s ({g['batch_of_one_captured']} captured), "
          f"ratio {g['batch_of_one_wall_s'] / g['now_wall_s']:.1f}")  # fmt: skip
    share = max(k["write_share"], m["batched_pool_write_share"])
    print(f"results writing: {100 * share:.2f}% of sweep time (target <= 2%)")
    out = {"mujoco": m, "mujoco_ratio": rp, "kinematic": k, "gains": g, "write_share": share}
    return out


if __name__ == "__main__":
    main()
