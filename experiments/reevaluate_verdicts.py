"""Re-evaluate a study's MuJoCo episodes with the full verdicts: how many counterexamples?

    python experiments/reevaluate_verdicts.py SPEC.toml [SPEC.toml ...] [--every K] [--smoke]

A sweep row of a MuJoCo episode carries the static check only (the gains and the opponent's
bound). This runs every K-th MuJoCo episode of each study (pe_mujoco.studies.sweep.resolution)
on the serial kernel, judges it with pe_mujoco.theory.guarantees.guarantees_block (model
hypotheses, outcomes) and prints, per study: episodes run, how many the theorem applies to,
how many met the theorem's model assumptions, and per guarantee the outcomes held /
assumption failed / counterexample, with each counterexample's episode. Seeded: each
episode runs with its own seed, as the sweep does.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections import Counter, defaultdict
from pathlib import Path

from pe_mujoco.engines.mujoco.serial import simulate_mujoco
from pe_mujoco.studies.sweep.resolution import iter_resolved
from pe_mujoco.studies.sweep.spec import load_spec
from pe_mujoco.theory.guarantees import guarantees_block, static_applies, theorem_bounds


def evaluate(path: str, every: int, smoke: bool) -> dict:
    spec = load_spec(path, smoke=smoke)
    tasks = [t for _, t in iter_resolved(spec) if t.model == "mujoco"]
    tasks = [t for t in tasks[::every] if static_applies(t.scenario)]
    out = {"study": spec.name, "episodes": 0, "applies": 0, "assumptions_met": 0,
           "outcomes": defaultdict(Counter), "counterexamples": []}  # fmt: skip
    t0 = time.perf_counter()
    for t in tasks:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            traj = simulate_mujoco(t.scenario, seed=t.seed, config=t.config)
        g = guarantees_block(t.scenario, traj, theorem_bounds(t.scenario))
        out["episodes"] += 1
        out["applies"] += bool(g["applies"])
        out["assumptions_met"] += bool(g["assumptions_met"])
        for name, o in g["outcomes"].items():
            out["outcomes"][name][o] += 1
        for name in g["counterexamples"]:
            out["counterexamples"].append((t.episode_id, name))
    out["wall_s"] = time.perf_counter() - t0
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("specs", nargs="*", help="sweep TOMLs (--smoke alone: slip.toml's smoke)")
    ap.add_argument("--every", type=int, default=1, help="every K-th MuJoCo episode (>= 1)")
    ap.add_argument("--smoke", action="store_true", help="the specs' [smoke] variants")
    args = ap.parse_args(argv)
    if not args.specs:
        if not args.smoke:
            ap.error("give at least one sweep spec (or --smoke)")
        args.specs = [str(Path(__file__).resolve().parent / "studies" / "slip.toml")]
    if args.every < 1:
        print(f"pe-mujoco: error: --every={args.every}: allowed >= 1", file=sys.stderr)
        return 2
    print("| study | MuJoCo episodes run | theorem applies | assumptions met | "
          "guarantee: held / assumption failed / counterexample | counterexamples |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for path in args.specs:
        r = evaluate(path, args.every, args.smoke)
        per = "; ".join(
            f"{n}: {c['held']} / {c['assumption_failed']} / {c['counterexample']}"
            for n, c in r["outcomes"].items()
        )
        print(f"| {r['study']} (every {args.every}) | {r['episodes']} | {r['applies']} | "
              f"{r['assumptions_met']} | {per or '-'} | {len(r['counterexamples'])} |",
              flush=True)  # fmt: skip
        for eid, name in r["counterexamples"]:
            print(f"  counterexample: episode {eid}: {name}", flush=True)
        print(f"  ({r['wall_s']:.0f} s)", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
