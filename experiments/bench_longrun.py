"""Memory of a long single MuJoCo run: peak resident memory against a bound flat in t_final.

    python experiments/bench_longrun.py [--t-final 2000 6000] [--case evasion-case1]
                                        [--in-memory] [--smoke]

For each t_final (s), in a fresh process, runs CASE in MuJoCo as ``pe-mujoco run`` does
(evasion runs to t_final: no capture): the serial kernel streams its logs to a folder
(pe_mujoco.engines.mujoco.serial.LogSpill, runs above SPILL_SAMPLES control samples), then
``trajectory.npz`` is written from them. It prints the peak resident memory (ru_maxrss)
after the simulation and after the .npz, against the bound

    memory before the run + BOUND_MB

which does not depend on t_final: the kernel holds LOG_CHUNK samples of logs (and their
derived series) and PLAN_BLOCK samples of the plan's noise and opponent table, whatever
the run's length. ``--in-memory`` runs without a log folder (the logs then stay in memory
and grow linearly, about 660 B per control sample) for comparison.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Memory (MB) a streamed run may add to the process's memory before it, for any t_final:
#: the kernel's log chunk (6400 samples x ~0.5 kB, 3 MB) and its derived series (~3 MB),
#: the plan's blocks as Python lists (10,000 rows x 8 floats, ~3 MB), the plausibility
#: buffers and numpy temporaries of one chunk, with a margin for allocator slack.
BOUND_MB = 40.0


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def child(t_final: float, case: str, in_memory: bool) -> dict:
    """One measurement in this process (a fresh one: ru_maxrss only grows)."""
    from pe_mujoco.engines.mujoco import serial as mujoco_sim
    from pe_mujoco.spec.scenarios import get_scenario

    sc = get_scenario(case, {"t_final": t_final})
    mujoco_sim.simulate_mujoco(get_scenario(case, {"t_final": 0.05}))  # warm: imports
    base = max(_rss_mb(), _peak_mb())
    with tempfile.TemporaryDirectory() as tmp:
        log = None if in_memory else Path(tmp) / "log"
        t0 = time.perf_counter()
        tr = mujoco_sim.simulate_mujoco(sc, log_dir=log)
        wall = time.perf_counter() - t0
        peak_sim = _peak_mb()
        tr.save(Path(tmp) / "trajectory.npz")
        peak_save = _peak_mb()
        npz = (Path(tmp) / "trajectory.npz").stat().st_size
        # then summary.json's figures, computed on the memory-mapped series (their pages
        # count in the resident memory while read: file-backed, the kernel may drop them)
        from pe_mujoco.theory.summary import summarize

        summarize(sc, tr, "mujoco"), mujoco_sim.physical_summary(tr)
        peak_summary = _peak_mb()
    return {
        "t_final": t_final,
        "samples": int(tr.t.size),
        "status": tr.status,
        "wall_s": wall,
        "base_mb": base,
        "peak_sim_mb": peak_sim,
        "peak_save_mb": peak_save,
        "peak_summary_mb": peak_summary,
        "npz_bytes": npz,
        "streamed": log is not None and isinstance(tr.rho, __import__("numpy").memmap),
    }


def measure(t_final: float, case: str = "evasion-case1", in_memory: bool = False) -> dict:
    """:func:`child` in a fresh Python process; returns its figures."""
    cmd = [sys.executable, __file__, "--child", "--case", case, "--t-final", str(t_final)]
    if in_memory:
        cmd.append("--in-memory")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [
        str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH")]))}  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, nargs="+", default=[2000.0, 6000.0])
    ap.add_argument("--case", default="evasion-case1")
    ap.add_argument("--in-memory", action="store_true", help="no log folder (for comparison)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--smoke", action="store_true",
                    help="one 20 s run (logs in memory: below the streaming threshold), to check "
                    "the script runs; its figures say nothing of the bound")  # fmt: skip
    args = ap.parse_args(argv)
    if args.smoke:
        args.t_final = [20.0]
    if args.child:
        print(json.dumps(child(args.t_final[0], args.case, args.in_memory)))
        return []
    rows = []
    mode = "logs in memory" if args.in_memory else "logs streamed to disk"
    print(f"{args.case}, MuJoCo, {mode}; bound = memory before the run + {BOUND_MB:g} MB")
    for tf in args.t_final:
        r = measure(tf, args.case, args.in_memory)
        r["bound_mb"] = r["base_mb"] + BOUND_MB
        grow = r["peak_save_mb"] - r["base_mb"]
        verdict = "within" if r["peak_save_mb"] <= r["bound_mb"] else "ABOVE"
        print(
            f"  t_final = {tf:g} s: {r['samples']:,} samples, {r['wall_s']:.1f} s wall, "
            f"status {r['status']}; before {r['base_mb']:.0f} MB, peak {r['peak_sim_mb']:.0f} "
            f"MB after the run, {r['peak_save_mb']:.0f} MB after trajectory.npz "
            f"({r['npz_bytes'] / 2**20:.0f} MB): +{grow:.0f} MB, bound "
            f"{r['bound_mb']:.0f} MB: {verdict}; then summary.json's figures on the "
            f"memory-mapped series: peak {r['peak_summary_mb']:.0f} MB (not bounded)"
        )
        rows.append(r)
    return rows


if __name__ == "__main__":
    main()
