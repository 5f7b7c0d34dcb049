"""Envelope study: for which omega_M and epsilon do Theorem-2 gains keep the pursuer's
demanded (v, omega) inside the default robot's envelope, from starts on the whole circle, and
what happens to the verdicts in MuJoCo on either side of that line.

    python experiments/studies/envelope.py [--out experiments/studies/figures/envelope]
        [--grid 8] [--mujoco 6] [--smoke]

Part 1 (kinematic, batched RK4 with an observer): for each (omega_M, epsilon) the gains are
the least that satisfy Theorem 2 with a 1.5x margin (c0 = max(1, c0*), k = 1.5 c0 omega_M /
eta_max(eps), c = 1.5 eps v_e; v_e = 1 m/s, random evader |omega_e| <= omega_M); the starts
are a grid of (delta0, gamma0) over the whole circle at rho0 = 3 m. Each run's peak wheel-speed
demand max_t (|v| + |omega| b/2)/r is compared with the wheel-speed limit (25 rad/s: top
speed 2.5 m/s, 12.5 rad/s on the spot), over the run up to capture (0.1 m) or 15 s.
Part 2 (MuJoCo): seeded random starts on the whole circle at one point inside and one outside
the line; the guarantees broken per run (pe_mujoco.theory.guarantees) and their measured causes.
Writes envelope.png and results.json in --out.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from controllers.conditions import c0_star, eta_max
from pe_mujoco.engines.kinematic import simulate_batch
from pe_mujoco.spec.robots import robot
from pe_mujoco.spec.scenarios import OpponentConfig, Pose, get_scenario
from pe_mujoco.theory.guarantees import robot_envelope

R = robot()  # the default robot (pe_mujoco.spec.robots)

OMEGA_M = (0.1, 0.25, 0.5, 1.0, 2.0)
EPSILON = (0.2, 0.5, 1.0)
RHO0 = 3.0


def scenario(omega_M: float, eps: float, seed: int = 0):
    base = get_scenario("pursuit-case1")
    c0 = max(1.0, c0_star(eps))
    law = dataclasses.replace(base.law, epsilon=eps, c0=c0, c=1.5 * eps,
                              k=1.5 * c0 * omega_M / eta_max(eps))  # fmt: skip
    opp = OpponentConfig(kind="random", speed=1.0, omega_bound=omega_M)
    mj = dataclasses.replace(base.mujoco, pass_through=True)
    return dataclasses.replace(base, name=f"envelope-w{omega_M:g}-e{eps:g}", law=law,
                               opponent=opp, omega_max=omega_M, capture_radius=0.1,
                               t_final=15.0, seed=seed, mujoco=mj)  # fmt: skip


def starts(n: int):
    """Evader at the origin heading +x; pursuer placed so that (rho0, delta0, gamma0) runs
    over an n x n grid of the circle (eq. 2)."""
    d = np.linspace(-math.pi, math.pi, n, endpoint=False) + math.pi / n
    D, G = np.meshgrid(d, d, indexing="ij")
    lam = D.ravel() - math.pi  # delta = lambda + pi - theta_e, theta_e = 0
    P = np.stack([RHO0 * np.cos(lam), RHO0 * np.sin(lam), lam + math.pi - G.ravel()], axis=1)
    E = np.zeros_like(P)
    return P, E, D.ravel(), G.ravel()


#: The approach phase: rho above this (m); below it the terminal c/rho terms dominate.
APPROACH_M = 0.5


def peak_demand(sc, P, E) -> tuple[np.ndarray, np.ndarray]:
    """Per start: peak wheel-speed demand (rad/s) over the run, and over rho >= APPROACH_M."""
    env = robot_envelope(sc)
    peak = np.zeros(len(P))
    approach = np.zeros(len(P))

    def observer(idx, t, rho, delta, gamma, cp, ce):
        wd = np.broadcast_to(env.wheel_demand(np.asarray(cp[0], float),
                                              np.asarray(cp[1], float)), idx.shape)  # fmt: skip
        np.maximum.at(peak, idx, wd)
        far = np.asarray(rho) >= APPROACH_M
        np.maximum.at(approach, idx[far], wd[far])

    with np.errstate(all="ignore"):
        simulate_batch(sc, P, E, observer=observer)
    return peak, approach


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/studies/figures/envelope"))
    ap.add_argument("--grid", type=int, default=8, help="starts per angle (grid x grid)")
    ap.add_argument("--mujoco", type=int, default=6, help="MuJoCo starts on each side")
    ap.add_argument("--smoke", action="store_true",
                    help="a 2 x 2 grid and one MuJoCo start a side, written to a temporary "
                    "folder (checks the script runs; not the study)")  # fmt: skip
    args = ap.parse_args(argv)
    if args.smoke:
        import tempfile

        args.grid, args.mujoco = 2, 1
        args.out = Path(tempfile.mkdtemp(prefix="envelope-smoke-"))
    args.out.mkdir(parents=True, exist_ok=True)
    w_max = R.wheel_speed_limit_rad_s
    P, E, D, G = starts(args.grid)
    table = []
    for eps in EPSILON:
        for wM in OMEGA_M:
            sc = scenario(wM, eps)
            pk, ap = peak_demand(sc, P, E)
            table.append({"omega_M": wM, "epsilon": eps, "k": sc.law.k,
                          "inside_fraction": float(np.mean(pk <= w_max)),
                          "approach_inside_fraction": float(np.mean(ap <= w_max)),
                          "peak_wheel_demand_max": float(np.max(pk)),
                          "approach_peak_wheel_demand_max": float(np.max(ap))})  # fmt: skip
            r = table[-1]
            print(f"eps {eps:g} omega_M {wM:g}: k {sc.law.k:.3g}, inside {r['inside_fraction']:.2f}"
                  f" (approach {r['approach_inside_fraction']:.2f}), worst peak demand "
                  f"{r['peak_wheel_demand_max']:.3g} (approach "
                  f"{r['approach_peak_wheel_demand_max']:.3g}) rad/s", file=sys.stderr)  # fmt: skip
    # MuJoCo on either side of the line (eps = 0.5): the largest omega_M with every start
    # inside, and the next one up
    from pe_mujoco.studies.runs import run_model

    rows05 = [r for r in table if r["epsilon"] == 0.5]
    inside = [r["omega_M"] for r in rows05 if r["approach_inside_fraction"] == 1.0]
    outside = [r["omega_M"] for r in rows05 if r["approach_inside_fraction"] < 1.0]
    sides = {}
    rng = np.random.default_rng(9)
    if inside and outside:
        labels = ("inside", "outside")
        picks = [max(inside), min(w for w in outside if w > max(inside))]
    else:  # no line inside the grid: the two ends of the omega_M axis
        labels = ("lowest omega_M", "highest omega_M")
        picks = [min(OMEGA_M), max(OMEGA_M)]
    for label, wM in zip(labels, picks, strict=True):
        if wM is None:
            continue
        runs = []
        for i in range(args.mujoco):
            a, thp, the = rng.uniform(-math.pi, math.pi, 3)
            sc = dataclasses.replace(scenario(wM, 0.5, seed=i),
                                     pursuer=Pose(RHO0 * math.cos(a), RHO0 * math.sin(a), thp),
                                     evader=Pose(0.0, 0.0, the))  # fmt: skip
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                _, s = run_model(sc, "mujoco", seed=i)
            g = s["guarantees"]
            runs.append({"applies": g["applies"], "broken": g["broken"], "status": s["status"],
                         "peak_wheel_demand": g["realisability"]["pursuer"][
                             "peak_wheel_speed_demand"],
                         "saturated_fraction": g["realisability"]["pursuer"][
                             "saturated_fraction"],
                         "causes": sorted({e["effect"] for c in g["causes"].values()
                                           for e in c["effects"]})})  # fmt: skip
        sides[label] = {"omega_M": wM, "epsilon": 0.5, "runs": runs}
        nb = sum(bool(r["broken"]) for r in runs)
        print(f"MuJoCo {label} (omega_M {wM:g}): {nb}/{len(runs)} runs break a guarantee",
              file=sys.stderr)  # fmt: skip
    (args.out / "results.json").write_text(json.dumps({"grid": table, "mujoco": sides},
                                                      indent=1) + "\n")  # fmt: skip
    _figure(table, sides, args.out / "envelope.png", w_max)
    print(f"-> {args.out / 'envelope.png'}, {args.out / 'results.json'}")
    return 0


def _figure(table, sides, path: Path, w_max: float) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    for eps in EPSILON:
        rows = [r for r in table if r["epsilon"] == eps]
        w = [r["omega_M"] for r in rows]
        (ln,) = ax1.plot(
            w,
            [r["approach_peak_wheel_demand_max"] for r in rows],
            "o-",
            label=f"ε = {eps:g}, ρ ≥ {APPROACH_M:g} m",
        )
        ax1.plot(
            w,
            [r["peak_wheel_demand_max"] for r in rows],
            "x:",
            color=ln.get_color(),
            label=f"ε = {eps:g}, whole run",
        )
        ax2.plot(
            w,
            [r["approach_inside_fraction"] for r in rows],
            "o-",
            color=ln.get_color(),
            label=f"ε = {eps:g}, ρ ≥ {APPROACH_M:g} m",
        )
        ax2.plot(
            w,
            [r["inside_fraction"] for r in rows],
            "x:",
            color=ln.get_color(),
            label=f"ε = {eps:g}, whole run",
        )
    ax1.axhline(w_max, color="k", ls="--", lw=1, label=f"wheel-speed limit {w_max:g} rad/s")
    ax1.set(xscale="log", yscale="log", xlabel="ω_M (rad/s)",
            ylabel="worst peak wheel-speed demand (rad/s)",
            title="Theorem-2 gains (1.5x the least k), ρ0 = 3 m")  # fmt: skip
    ax2.set(xscale="log", xlabel="ω_M (rad/s)", ylim=(-0.05, 1.05),
            ylabel="starts whose demand stays inside",
            title="fraction of (δ0, γ0) on the circle inside the envelope")  # fmt: skip
    for s in sides.values():
        nb = sum(bool(r["broken"]) for r in s["runs"])
        ax2.annotate(f"MuJoCo: {nb}/{len(s['runs'])} break", (s["omega_M"], 0.5),
                     rotation=90, fontsize=8, ha="center",
                     color="tab:red" if nb else "tab:green")  # fmt: skip
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
