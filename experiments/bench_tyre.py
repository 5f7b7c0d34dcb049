"""Cost of the tyre (pe_mujoco.engines.mujoco.tyre): physics steps per second with it and
without it (``mujoco.tyre_saturation_slip_m_s = 0``: the hook returns at once), in one
process, paired and interleaved (``experiments/paired.py``; ratio = with / without, target
>= 0.9):

* serial: pursuit-case2 (nominal, 10 s) and a slip-patch row (mu_patch 0.02, 10 s), one
  ``Episode.run`` each on a compiled model reused;
* batched: 8 slip-patch episodes (``run_batch``, 10 s).

    python experiments/bench_tyre.py [--repeats 7] [--smoke]

Units: physics steps per second of this process's CPU time (``time.process_time``: the
other engineers' load on the shared machine moves wall time by tens of per cent from one
round to the next, CPU time much less). ``--smoke``: 1 s episodes, 2 rounds.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # paired.py, also under runpy
from paired import paired_ratios, print_table  # noqa: E402

from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch  # noqa: E402
from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config  # noqa: E402
from pe_mujoco.spec.scenarios import get_scenario  # noqa: E402

PATCH = [[0.0, 0.0, 2.0, 2.0, 0.02]]


def _with(scenario, s_sat: float):
    return dataclasses.replace(mujoco_config(scenario), tyre_saturation_slip_m_s=s_sat)


def serial(scenario, physics, s_sat: float):
    """A () -> (physics steps, wall s) of one Episode.run with the tyre at ``s_sat``."""
    cfg = _with(scenario, s_sat)

    def run():
        ep = Episode(scenario, cfg, physics=physics)
        t0 = time.process_time()
        traj = ep.run()
        return (len(traj.t) - 1) * ep.nsub, time.process_time() - t0

    return run


def batched(scenarios, s_sat: float):
    """A () -> (physics steps, wall s) of one run_batch of ``scenarios``."""
    eps = [BatchEpisode(s, _with(s, s_sat)) for s in scenarios]

    def run():
        t0 = time.process_time()
        rows = run_batch(eps)
        wall = time.process_time() - t0
        return sum(round(r["end_time"] / 0.002) for r in rows), wall

    return run


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--smoke", action="store_true", help="1 s episodes, 2 rounds")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: allowed an integer >= 1")
    t_final = 1.0 if args.smoke else 10.0
    repeats = 2 if args.smoke else args.repeats
    nominal = get_scenario(
        "pursuit-case2",
        {"capture_radius": 0.1, "mujoco.pass_through": True, "t_final": t_final},
    )
    patch = {"capture_radius": 0.1, "t_final": t_final, "omega_max": 1.0,
             "mujoco.start_at_speed": False, "mujoco.low_friction_patches": PATCH}  # fmt: skip
    patches = [get_scenario("pursuit-case2", {**patch, "evader.y": -2.5 - 0.5 * i})
               for i in range(8)]  # fmt: skip
    out = {}
    for label, variants in (
        ("serial nominal", (serial, nominal)),
        ("serial patch", (serial, patches[0])),
    ):
        fn, sc = variants
        physics = build_physics(mujoco_config(sc))
        stats = paired_ratios(
            {"without": fn(sc, physics, 0.0), "with": fn(sc, physics, 0.1)},
            baseline="without",
            repeats=repeats,
        )
        print(f"{label} ({sc.name}, {t_final:g} s):")
        print_table(stats, notes={"with": "(tyre on; target >= 0.9)"})
        out[label] = stats["with"].median_ratio
    stats = paired_ratios(
        {"without": batched(patches, 0.0), "with": batched(patches, 0.1)},
        baseline="without",
        repeats=repeats,
    )
    print(f"batched patch (8 episodes, {t_final:g} s):")
    print_table(stats, notes={"with": "(tyre on; target >= 0.9)"})
    out["batched patch"] = stats["with"].median_ratio
    return out


if __name__ == "__main__":
    main()
