"""Falsification benchmark: the issue's three performance figures, and the optimiser comparison.

    python experiments/bench_falsify.py                 # all three targets
    python experiments/bench_falsify.py --only kinematic|mujoco
    python experiments/bench_falsify.py --compare       # the optimisers on the box whose worst
                                                        # case is known in closed form

Targets (issue 12): a kinematic search of 2,000 evaluations within 2 minutes on this 2-core
machine; a MuJoCo search of 300 evaluations within 10 minutes; at equal budget the search finds
a strictly worse case (lower robustness) than random sampling on study (a). Each line prints
the measured wall time, the target and their ratio (< 1 meets it). Wall times depend on the
machine's load: say whether it was shared when quoting them.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pe_mujoco.studies.falsify import load_spec  # noqa: E402
from pe_mujoco.studies.falsify.search import run_search  # noqa: E402
from pe_mujoco.studies.falsify.spec import Problem  # noqa: E402

STUDIES = ROOT / "experiments" / "studies"


def _search(spec_path: Path, model: str, optimizer: str, budget: int, workers: int, seed: int,
            out: Path, **over):  # fmt: skip
    spec = load_spec(spec_path, models=[model], budget=budget, seed=seed, **over)
    problem = Problem(spec)
    t0 = time.perf_counter()
    res = run_search(problem, model, optimizer, budget, out / f"{model}-{optimizer}-{seed}.csv",
                     workers=workers)  # fmt: skip
    return time.perf_counter() - t0, res


def bench_kinematic(workers: int, out: Path) -> None:
    spec = STUDIES / "falsify_tightness.toml"
    wall, res = _search(spec, "kinematic", "cma", 2000, workers, 0, out)
    wall_r, rnd = _search(spec, "kinematic", "random", 2000, workers, 0, out)
    best, best_r = res.ranked()[0]["robustness"], rnd.ranked()[0]["robustness"]
    print(
        f"kinematic search, 2000 evaluations, {workers} workers: {wall:.1f} s "
        f"(target 120 s, ratio {wall / 120:.2f}); {2000 / wall:.1f} evaluations/s"
    )
    print(f"random sampling,  2000 evaluations, {workers} workers: {wall_r:.1f} s")
    print(f"study (a) capture-time: best robustness 1 - T/T2: search {best:.6f}, random "
          f"{best_r:.6f} -> search {'strictly worse case' if best < best_r else 'NOT worse'} "
          f"(T/T2 {1 - best:.4f} vs {1 - best_r:.4f})")  # fmt: skip


def bench_mujoco(workers: int, out: Path) -> None:
    spec = STUDIES / "falsify_tightness_mujoco.toml"
    wall, res = _search(spec, "mujoco", "cma", 300, workers, 0, out)
    best = res.ranked()[0]["robustness"]
    print(f"MuJoCo search, 300 evaluations, {workers} workers: {wall:.1f} s (target 600 s, "
          f"ratio {wall / 600:.2f}); best robustness {best:.6f}")  # fmt: skip


def closed_form_robustness(problem: Problem) -> float:
    """Robustness 1 - T/T2 of the straight chase from the box's largest rho0 (evader fleeing
    straight away, pursuer heading at it: delta0 = gamma0 = 0, so gamma_tilde0 = 0, T1 = 0 and
    T2 = 2 rho0/(eps v_e), eq. T1; the range closes at v_p - v_e = eps v_e, eq. 3a and vp):
    T = (rho0 - r)/(eps v_e), T/T2 = (rho0 - r)/(2 rho0)."""
    rho0 = problem.spec.search["ic.rho0"][1]
    r = problem.base.capture_radius
    return 1.0 - (rho0 - r) / (2.0 * rho0)


#: The optimisers compared (pe_mujoco.studies.falsify.optimizers).
COMPARED = ("cma", "cma-centre", "cma-nocentre", "cma-restart", "nevergrad", "nevergrad-starts",
            "random")  # fmt: skip


def compare(workers: int, out: Path, budget: int, seeds: int, box: str,
            optimizers=COMPARED) -> None:  # fmt: skip
    spec_path = STUDIES / box
    problem = Problem(load_spec(spec_path))
    best_known = closed_form_robustness(problem)
    print(
        f"optimisers on {spec_path.name} (closed form 1 - T/T2 = {best_known:.7f}, T/T2 = "
        f"{1 - best_known:.7f}), budget {budget}, seeds 0..{seeds - 1}, {workers} workers:"
    )
    print(
        "| optimiser | budget | best 1 - T/T2 per seed | distance to the closed form (best - "
        "closed) | evaluations to within 1e-4 | wall (s) |"
    )
    print("|---|---|---|---|---|---|")
    for opt in optimizers:
        vals, gaps, reach, walls = [], [], [], []
        for s in range(seeds):
            wall, res = _search(spec_path, "kinematic", opt, budget, workers, s, out)
            r = res.robustness
            vals.append(res.ranked()[0]["robustness"])
            gaps.append(vals[-1] - best_known)
            hit = np.flatnonzero(r <= best_known + 1e-4)
            reach.append(str(int(hit[0]) + 1) if hit.size else "never")
            walls.append(wall)
        print(f"| {opt} | {budget} | {', '.join(f'{v:.7f}' for v in vals)} | "
              f"{', '.join(f'{g:+.1e}' for g in gaps)} | {', '.join(reach)} | "
              f"{', '.join(f'{w:.0f}' for w in walls)} |")  # fmt: skip


def ngopt_probe(budget: int = 2000, workers: int = 32, dim: int = 3) -> None:
    """What nevergrad's NGOpt does on a quadratic in the falsifier's setting (why it is not
    offered: pe_mujoco.studies.falsify.optimizers.NGOPT_NOTE)."""
    import nevergrad as ng

    param = ng.p.Array(shape=(dim,), lower=-1.0, upper=1.0)
    param.random_state = np.random.RandomState(0)
    opt = ng.optimizers.NGOpt(parametrization=param, budget=budget, num_workers=workers)
    print(f"nevergrad {ng.__version__} NGOpt selects {opt._select_optimizer_cls().__name__}")
    n, t0 = 0, time.perf_counter()
    try:
        while n < budget:
            cands = [opt.ask() for _ in range(workers)]
            for c in cands:
                opt.tell(c, float(np.sum((c.value - 0.7) ** 2)))
            n += workers
        print(f"finished {n} evaluations in {time.perf_counter() - t0:.1f} s")
    except Exception as e:  # noqa: BLE001 - what it raised is the finding
        print(f"raised after {n} evaluations ({time.perf_counter() - t0:.1f} s): "
              f"{type(e).__name__}: {e}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--only", choices=("kinematic", "mujoco"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--compare", action="store_true", help="compare the optimisers instead")
    ap.add_argument("--budget", type=int, default=600, help="--compare: budget per search")
    ap.add_argument("--seeds", type=int, default=3, help="--compare: seeds per optimiser")
    ap.add_argument(
        "--box",
        default="falsify_known_worst.toml",
        help="--compare: the study (experiments/studies/) to compare on",
    )
    ap.add_argument(
        "--optimizers", default=",".join(COMPARED), help="--compare: comma-separated subset"
    )
    ap.add_argument("--ngopt", action="store_true", help="probe nevergrad's NGOpt instead")
    ap.add_argument("--out", type=Path, default=None, help="keep the tables here")
    ap.add_argument("--smoke", action="store_true",
                    help="the optimiser comparison at a budget of 24, one seed, cma and random "
                    "only, into a temporary folder (checks the script runs)")  # fmt: skip
    a = ap.parse_args()
    if a.smoke:
        a.compare, a.budget, a.seeds, a.optimizers, a.workers = True, 24, 1, "cma,random", 1
    out = a.out or Path(tempfile.mkdtemp(prefix="bench_falsify_"))
    out.mkdir(parents=True, exist_ok=True)
    if a.ngopt:
        ngopt_probe()
        return
    if a.compare:
        compare(a.workers, out, a.budget, a.seeds, a.box, a.optimizers.split(","))
        return
    if a.only in (None, "kinematic"):
        bench_kinematic(a.workers, out)
    if a.only in (None, "mujoco"):
        bench_mujoco(a.workers, out)


if __name__ == "__main__":
    main()
