"""Memory of a long single MuJoCo run: peak resident memory against a bound flat in t_final.

    python experiments/bench_longrun.py [--t-final 2000 6000] [--case evasion-case1]
                                        [--in-memory] [--bounded] [--smoke]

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

``--bounded`` is the same measurement at a smaller scale, in seconds rather than minutes
(what tests/test_longrun.py runs): the kernel's sizes scaled down (:data:`BOUNDED_SIZES`:
streaming above 6,250 samples, log chunks of 1,600, plan blocks of 2,500), runs of 150 s
and 300 s (15,000 / 30,000 samples), and besides ru_maxrss the bytes in use in the C heap
(glibc ``mallinfo2``: every numpy buffer and Python allocation above 512 B, to the byte,
at no cost), read at every control step and after the .npz. Measured (2026-12-20, shared
machine): +15.7 MB at both lengths streamed; with ``--in-memory`` +22.6 MB and +30.6 MB,
8 MB apart, where :data:`BOUNDED_FLAT_MB` allows 2.
"""

from __future__ import annotations

import argparse
import json
import math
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
#: --bounded: the kernel's sizes (streaming threshold, log chunk, plan block: a sixteenth
#: of SPILL_SAMPLES, a quarter of LOG_CHUNK and PLAN_BLOCK); the run lengths (s); the bound
#: (MB) on the C-heap bytes a streamed run adds at its peak (its fixed buffers, ~16 MB
#: measured, and one chunk of logs at these sizes), for both lengths; and how far apart
#: (MB) the two lengths' peaks may be (a kernel that kept its logs: 8 MB apart).
BOUNDED_SIZES = {"spill_samples": 6_250, "log_chunk": 1_600, "plan_block": 2_500}
BOUNDED_T_FINAL = (150.0, 300.0)
BOUNDED_HEAP_MB = 20.0
BOUNDED_FLAT_MB = 2.0


def heap_mb() -> float:
    """Bytes in use in the C heap (MB): glibc's mallinfo2 in-use arena and mmapped chunks;
    NaN where there is no glibc."""
    import ctypes

    names = "arena ordblks smblks hblks hblkhd usmblks fsmblks uordblks fordblks keepcost"

    class _Info(ctypes.Structure):
        _fields_ = [(n, ctypes.c_size_t) for n in names.split()]

    try:
        f = ctypes.CDLL(None).mallinfo2
    except (AttributeError, OSError):
        return float("nan")
    f.restype = _Info
    m = f()
    return (m.uordblks + m.hblkhd) / 2**20


class _HeapPeak:
    """An episode hook: the largest :func:`heap_mb` over the run's control steps."""

    per_physics_step = False

    def __init__(self) -> None:
        self.peak = -math.inf

    def start(self, plan, sp) -> None:
        self.peak = max(self.peak, heap_mb())

    def control_step(self, k: int, sp) -> None:
        h = heap_mb()
        if h > self.peak:
            self.peak = h

    def physics_step(self, sp) -> None:
        pass

    def finish(self, n: int) -> dict:
        return {}


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _scale_kernel(sizes: dict[str, int]) -> None:
    """Set the kernel's streaming threshold, log chunk and plan block (this process only)."""
    from pe_mujoco.engines.mujoco import serial as mujoco_sim
    from pe_mujoco.engines.mujoco.episode import controller, plan

    mujoco_sim.SPILL_SAMPLES = sizes["spill_samples"]
    mujoco_sim.LOG_CHUNK = sizes["log_chunk"]
    plan.PLAN_BLOCK = controller.PLAN_BLOCK = sizes["plan_block"]


def child(t_final: float, case: str, in_memory: bool, bounded: bool = False) -> dict:
    """One measurement in this process (a fresh one: ru_maxrss only grows). ``bounded``:
    the kernel at BOUNDED_SIZES."""
    from pe_mujoco.engines.mujoco import serial as mujoco_sim
    from pe_mujoco.spec.scenarios import get_scenario

    if bounded:
        _scale_kernel(BOUNDED_SIZES)
    sc = get_scenario(case, {"t_final": t_final})
    mujoco_sim.simulate_mujoco(get_scenario(case, {"t_final": 0.05}))  # warm: imports
    base = max(_rss_mb(), _peak_mb())
    heap_base, heap = heap_mb(), _HeapPeak()
    with tempfile.TemporaryDirectory() as tmp:
        log = None if in_memory else Path(tmp) / "log"
        t0 = time.perf_counter()
        tr = mujoco_sim.simulate_mujoco(sc, log_dir=log, hooks=[heap])
        wall = time.perf_counter() - t0
        peak_sim = _peak_mb()
        tr.save(Path(tmp) / "trajectory.npz")
        peak_save = _peak_mb()
        heap_saved = heap_mb()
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
        "heap_growth_mb": max(heap.peak, heap_saved) - heap_base,
        "streamed": log is not None and isinstance(tr.rho, __import__("numpy").memmap),
    }


def measure(
    t_final: float, case: str = "evasion-case1", in_memory: bool = False, bounded: bool = False
) -> dict:
    """:func:`child` in a fresh Python process; returns its figures."""
    cmd = [sys.executable, __file__, "--child", "--case", case, "--t-final", str(t_final)]
    cmd += ["--in-memory"] * in_memory + ["--bounded"] * bounded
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
    ap.add_argument(
        "--bounded", action="store_true", help="the kernel's sizes / 16, runs of 150 s and 300 s"
    )
    args = ap.parse_args(argv)
    if args.smoke:
        args.t_final = [20.0]
    if args.bounded and not args.child and args.t_final == ap.get_default("t_final"):
        args.t_final = list(BOUNDED_T_FINAL)
    if args.child:
        print(json.dumps(child(args.t_final[0], args.case, args.in_memory, args.bounded)))
        return []
    rows = []
    mode = "logs in memory" if args.in_memory else "logs streamed to disk"
    print(f"{args.case}, MuJoCo, {mode}; bound = memory before the run + {BOUND_MB:g} MB")
    for tf in args.t_final:
        r = measure(tf, args.case, args.in_memory, args.bounded)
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
        ok = "within" if r["heap_growth_mb"] <= BOUNDED_HEAP_MB else "ABOVE"
        print(f"    C heap in use at the peak (run and .npz): +{r['heap_growth_mb']:.2f} MB"
              + (f", bound {BOUNDED_HEAP_MB:g} MB: {ok}" if args.bounded else ""))  # fmt: skip
        rows.append(r)
    return rows


if __name__ == "__main__":
    main()
