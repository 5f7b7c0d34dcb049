"""Cost of a MuJoCo team episode per simulated second, as a ratio to a one-pursuer episode.

Issue 21's target: a 4-pursuer episode costs at most 2.5 times a 1-pursuer one per simulated
second. Each repeat runs one episode of every team size N in turn (the order rotated from
repeat to repeat, so drift on a shared machine falls on all of them alike), each on a model
compiled beforehand, and divides its wall time by its simulated time (the episode's end: a
capture ends a team's run sooner), on the wall clock and on the process's CPU clock (which
other processes on a shared machine disturb less). The ratio of N to 1 is taken within each
repeat (paired) and its median printed, with the spread.

The scene is the serial kernel's full episode (laws, threat rule, wheel layers, logs, the
plausibility monitor, the teammate-contact check), pursuit-case2's evader and law, the team
placed evenly around the evader (``team.n``), chassis contact on (pursuers meeting are
simulated and recorded).

    python experiments/bench_team.py [--sizes 1,2,3,4] [--repeats 5] [--t-final 20] [--smoke]

``--smoke`` runs 1 s episodes of N = 1 and 4, once (used by the tests).
"""

from __future__ import annotations

import argparse
import statistics
import time

from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config
from pe_mujoco.spec.scenarios import get_scenario


def scenario(n: int, t_final: float):
    """pursuit-case2 with ``n`` pursuers evenly placed around the evader, ``t_final`` s."""
    return get_scenario("pursuit-case2", {"team.n": n, "capture_radius": 0.1,
                                          "t_final": t_final})  # fmt: skip


def cost_per_sim_second(episode: Episode) -> tuple[float, float, float]:
    """(wall seconds, CPU seconds per simulated second, simulated seconds) of one run of
    ``episode``."""
    t0, c0 = time.perf_counter(), time.process_time()
    traj = episode.run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim = max(float(traj.t[-1]), episode.plan.control_dt)
    return wall / sim, cpu / sim, sim


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,2,3,4", help="team sizes N, comma separated")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--t-final", type=float, default=20.0, help="episode limit (s)")
    ap.add_argument("--smoke", action="store_true", help="1 s episodes of N = 1, 4, once")
    args = ap.parse_args(argv)
    try:
        sizes = sorted({int(s) for s in args.sizes.split(",")})
    except ValueError:
        ap.error(f"--sizes {args.sizes!r}: allowed comma-separated integers 1..8")
    if not sizes or not all(1 <= s <= 8 for s in sizes) or 1 not in sizes:
        ap.error(f"--sizes {args.sizes!r}: allowed integers 1..8, including 1")
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: allowed an integer >= 1")
    if not args.t_final > 0:
        ap.error(f"--t-final {args.t_final}: allowed > 0 (s)")
    if args.smoke:
        sizes, args.repeats, args.t_final = [1, 4], 1, 1.0
    episodes = {}
    for n in sizes:
        sc = scenario(n, args.t_final)
        cfg = mujoco_config(sc)
        episodes[n] = Episode(sc, cfg, physics=build_physics(cfg, n))
    costs: dict[int, list[float]] = {n: [] for n in sizes}
    cpus: dict[int, list[float]] = {n: [] for n in sizes}
    sims: dict[int, list[float]] = {n: [] for n in sizes}
    for r in range(args.repeats):
        order = sizes[r % len(sizes) :] + sizes[: r % len(sizes)]
        for n in order:
            c, u, s = cost_per_sim_second(episodes[n])
            costs[n].append(c)
            cpus[n].append(u)
            sims[n].append(s)
    print(f"{'N':>2} {'sim s':>6} {'wall s/sim s':>12} {'wall ratio (median, min-max)':>29} "
          f"{'cpu s/sim s':>11} {'cpu ratio (median, min-max)':>28}")  # fmt: skip
    ratios, cpu_ratios = {}, {}
    for n in sizes:
        rs = [a / b for a, b in zip(costs[n], costs[1], strict=True)]
        us = [a / b for a, b in zip(cpus[n], cpus[1], strict=True)]
        ratios[n], cpu_ratios[n] = statistics.median(rs), statistics.median(us)
        print(f"{n:>2} {statistics.median(sims[n]):>6.2f} {statistics.median(costs[n]):>12.4f} "
              f"{ratios[n]:>13.3f} ({min(rs):.3f}-{max(rs):.3f}) "
              f"{statistics.median(cpus[n]):>11.4f} "
              f"{cpu_ratios[n]:>12.3f} ({min(us):.3f}-{max(us):.3f})")  # fmt: skip
    top = max(sizes)
    print(f"N={top} / N=1 per simulated second: wall {ratios[top]:.3f}, cpu "
          f"{cpu_ratios[top]:.3f} (target for N=4: <= 2.5; {args.repeats} paired "
          "repeats)")  # fmt: skip
    return {"ratios": ratios, "cpu_ratios": cpu_ratios, "costs": costs}


if __name__ == "__main__":
    main()
