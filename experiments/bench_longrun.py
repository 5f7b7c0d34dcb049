"""Memory of a long single MuJoCo run (the logs grow in chunks, not preallocated for t_final).

    python experiments/bench_longrun.py [--t-final 2000] [--case evasion-case1]

Runs CASE with t_final seconds in MuJoCo (evasion runs to t_final: no capture), in a fresh
process, and prints the peak resident memory against a stated bound: the memory before the
run, plus twice the kernel's logs at their final capacity (the logs and one doubling copy),
plus the returned Trajectory's series; memory is linear in the samples logged (no streaming
to disk), independent of t_final only where the run ends early.
"""

from __future__ import annotations

import argparse
import resource
import time


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=2000.0)
    ap.add_argument("--case", default="evasion-case1")
    args = ap.parse_args(argv)

    from pe_mujoco import mujoco_sim
    from pe_mujoco.scenarios import get_scenario

    sc = get_scenario(args.case, {"t_final": args.t_final})
    mujoco_sim.simulate_mujoco(get_scenario(args.case, {"t_final": 0.05}))  # warm: imports
    base = _rss_mb()
    t0 = time.perf_counter()
    tr = mujoco_sim.simulate_mujoco(sc)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    n = tr.t.size
    log_bytes = (
        sum(a.nbytes for a in (tr.t, tr.rho, tr.delta, tr.gamma))
        + sum(a.nbytes for a in tr.extra.values())
        + tr.pursuer_pose.nbytes
        + tr.evader_pose.nbytes
        + tr.cmd_pursuer.nbytes
    )
    per_sample = log_bytes / n
    m = mujoco_sim.Episode(sc).sp.model
    kernel_per_sample = (3 + m.nq + m.nv + 4 + m.nu + 2) * 8  # POL, QPOS, QVEL, CMD, CTRL, SAT
    cap = mujoco_sim.LOG_CHUNK
    while cap < n:
        cap *= 2
    kernel_bytes = kernel_per_sample * cap
    bound = base + (2 * kernel_bytes + log_bytes) / 2**20
    verdict = "within" if peak <= bound else "ABOVE"
    print(f"{args.case}, MuJoCo, t_final = {args.t_final:g} s: {n:,} control samples, "
          f"{wall:.1f} s wall, status {tr.status}")  # fmt: skip
    print(
        f"  memory before the run {base:.0f} MB; peak {peak:.0f} MB "
        f"(bound {bound:.0f} MB = before + 2 x kernel logs + trajectory); kernel logs "
        f"{kernel_per_sample} B/sample, {kernel_bytes / 2**20:.0f} MB at capacity {cap:,}; "
        f"trajectory {per_sample:.0f} B/sample, {log_bytes / 2**20:.0f} MB: {verdict}"
    )
    return {"samples": n, "peak_mb": peak, "bound_mb": bound, "base_mb": base, "wall_s": wall}


if __name__ == "__main__":
    main()
