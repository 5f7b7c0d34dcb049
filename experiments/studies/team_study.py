"""Teams of pursuers (issue 21): capture time and team-bound tightness against N, and an
evader against several pursuers with both threat rules.

Part A, pursuit (Theorem 2 for every pair): N = 1, 2, 3, 4 pursuers with the gains of
``experiments/studies/falsify_known_worst.toml``'s box (epsilon 0.5, c0 1, c 1, k 15 1/s,
omega_M 1 rad/s, v_e 1 m/s), placed at random (range uniform in [3, 8] m, bearing and heading
uniform) or evenly / clustered (pursuer 1 random, the team rotated copies, controllers.team),
against an evader turning at a random smooth rate within omega_M ("random" strategy) that
reacts to no one. Per episode: the team's capture time T (s), the team bound min_i T2_i (s),
the tightness T / min_i T2_i, which pursuer captured, and whether every pair's guarantees and
the team guarantee held.

Part B, evasion (no theorem): the Theorem-3 evader of ``evasion-theorem3-10s`` (c 4, k 15,
rho_min 5 m; its gains meet Theorem 3 against one pursuer) against N = 1, 2, 3 tanh-los
pursuers at random bearings, range uniform in [6, 8] m, each rule (nearest with hysteresis
0.05, range-weighted): the share of episodes in which rho_i > rho_min held against every
pursuer over 10 s.

Part C, MuJoCo (``--mujoco-episodes M``, default 8): the robots inside their envelope
(gains of ``pursuit-theorem2-envelope``: epsilon 1, c0 1, c 1, k 1 1/s, omega_M 0.05 rad/s,
v_e 0.5 m/s, random evader), N = 1..4 pursuers clustered within pi/4 at 3..5 m so that
teammates converge and meet; chassis collide (``pass_through`` false) and a capture radius of
0.6 m ends the run before a pursuer's chassis reaches the evader's (0.3-0.52 m). Each start
runs in both models: capture time in each, the team guarantee's outcome in MuJoCo (held /
assumption failed / counterexample), teammate contacts per episode (count, impulse) and the
capture-time ratio MuJoCo / kinematic with and without them.

    python experiments/studies/team_study.py [--episodes 40] [--mujoco-episodes 8] [--seed 0]
        [--smoke] [--out experiments/studies/figures/team_study.png] [--csv FILE]

Prints three tables (median and range over the episodes); writes the figure and, with --csv,
one row per episode. Deterministic: the episodes come from ``--seed``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.spec.scenarios import ScenarioError, get_scenario, scenario_from_dict
from pe_mujoco.theory.summary import summarize

GAINS = {"kind": "global", "epsilon": 0.5, "c0": 1.0, "c": 1.0, "k": 15.0}
PLACEMENTS = ("random", "even", "cluster")


def _pursuit(n: int, placement: str, rng: np.random.Generator, seed: int):
    """One Part-A scenario (module docstring)."""

    def pose():
        r, b = rng.uniform(3.0, 8.0), rng.uniform(-math.pi, math.pi)
        return {"x": r * math.cos(b), "y": r * math.sin(b),
                "theta": float(rng.uniform(-math.pi, math.pi))}  # fmt: skip

    data = {
        "name": f"team-{placement}-{n}", "role": "pursuit", "omega_max": 1.0, "t_final": 60.0,
        "capture_radius": 0.1, "seed": seed, "evader": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "law": dict(GAINS), "opponent": {"kind": "random", "speed": 1.0},
    }  # fmt: skip
    first = pose()
    if placement == "random":
        data["pursuers"] = [first] + [pose() for _ in range(n - 1)]
    else:
        data["pursuer"] = first
        data["team"] = {"n": n, "placement": placement, "spread": math.pi / 3}
    return scenario_from_dict(data)


def _evasion(n: int, rule: str, rng: np.random.Generator, seed: int):
    base = get_scenario("evasion-theorem3-10s").to_dict()
    base.pop("pursuer")
    base.pop("teammates", None)
    pursuers = []
    for _ in range(n):
        r, b = rng.uniform(6.0, 8.0), rng.uniform(-math.pi, math.pi)
        pursuers.append({"x": r * math.cos(b), "y": r * math.sin(b),
                         "theta": float(b + math.pi + rng.uniform(-0.5, 0.5))})  # fmt: skip
    base.update(name=f"evade-{rule}-{n}", seed=seed, pursuers=pursuers,
                evader={"x": 0.0, "y": 0.0, "theta": float(rng.uniform(-math.pi, math.pi))},
                team={"evader_rule": rule})  # fmt: skip
    return scenario_from_dict(base)


ENVELOPE = {"kind": "global", "epsilon": 1.0, "c0": 1.0, "c": 1.0, "k": 1.0}


def _physical(n: int, rng: np.random.Generator, seed: int):
    """One Part-C scenario (module docstring)."""
    r, b = rng.uniform(3.0, 5.0), rng.uniform(-math.pi, math.pi)
    data = {
        "name": f"team-mujoco-{n}", "role": "pursuit", "omega_max": 0.05, "t_final": 40.0,
        "capture_radius": 0.6, "seed": seed,
        "evader": {"x": 0.0, "y": 0.0, "theta": float(rng.uniform(-math.pi, math.pi))},
        "pursuer": {"x": r * math.cos(b), "y": r * math.sin(b),
                    "theta": float(b + math.pi + rng.uniform(-1.0, 1.0))},
        "law": dict(ENVELOPE), "opponent": {"kind": "random", "speed": 0.5},
        "team": {"n": n, "placement": "cluster", "spread": math.pi / 4},
        "mujoco": {"pass_through": False},
    }  # fmt: skip
    return scenario_from_dict(data)


def _physical_row(sc) -> dict:
    from pe_mujoco.studies.runs import run_model

    kin, _ = run_model(sc, "kinematic")
    tr, s = run_model(sc, "mujoco")
    if sc.n_pursuers == 1:
        g = s["guarantees"]
        outcome = g["outcomes"].get("capture_by_T2")
        contacts = []
    else:
        v = s["team"]["team_guarantee"]["verdict"]
        outcome = v.get("outcome")
        contacts = s["team"]["teammate_contacts"]
    tk = kin.capture_time if kin.captured else math.nan
    tm = tr.capture_time if tr.captured else math.nan
    return {"n": sc.n_pursuers, "T_kinematic": tk, "T_mujoco": tm, "status_mujoco": tr.status,
            "outcome": outcome or "", "contacts": len(contacts),
            "impulse_n_s": float(sum(c["impulse_n_s"] for c in contacts)),
            "ratio": tm / tk if tk > 0 else math.nan,
            "peak_wheel_load_ratio": float(s.get("peak_wheel_load_ratio", math.nan)),
            "push_moment_n_m": float(max((c.get("peak_moment_n_m", 0.0) for c in contacts),
                                         default=0.0)),
            "implausible": s.get("implausible", "") or ""}  # fmt: skip


def _pursuit_row(sc) -> dict:
    tr = simulate(sc)
    s = summarize(sc, tr, "kinematic")
    if sc.n_pursuers == 1:
        t2 = s["bounds_evaluated"]["T2"]
        held = not s["guarantees"]["broken"]
        by, team_held = (1 if tr.captured else None), held and tr.captured
        pairs_held = held
    else:
        block = s["team"]
        t2 = block["team_guarantee"]["bound_s"]
        by = block["captured_by"]
        team_held = block["team_guarantee"]["verdict"]["holds"] is True
        pairs_held = all(not p["guarantees"]["broken"] for p in block["pairs"])
    T = tr.capture_time if tr.captured else math.nan
    return {"n": sc.n_pursuers, "captured": tr.captured, "T": T, "bound": t2,
            "tightness": T / t2 if t2 else math.nan, "captured_by": by,
            "team_held": team_held, "pairs_held": pairs_held}  # fmt: skip


def _evasion_row(sc) -> dict:
    tr = simulate(sc)
    s = summarize(sc, tr, "kinematic")
    if sc.n_pursuers == 1:
        kept = not tr.safety_violated and float(np.min(tr.rho)) > sc.rho_min
        closest = float(np.min(tr.rho))
    else:
        kept = s["team"]["safety"]["kept"]
        closest = min(p["min_range_m"] for p in s["team"]["safety"]["per_pursuer"])
    return {"n": sc.n_pursuers, "rule": sc.team.evader_rule, "kept": kept,
            "closest_m": closest, "status": tr.status}  # fmt: skip


def _q(x) -> str:
    x = np.asarray([v for v in x if math.isfinite(v)], float)
    if x.size == 0:
        return "-"
    return f"{np.median(x):.3f} [{x.min():.3f}, {x.max():.3f}]"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    ap.add_argument("--episodes", type=int, default=40,
                    help="episodes per (N, placement) and per (N, rule) (default 40)")  # fmt: skip
    ap.add_argument("--mujoco-episodes", type=int, default=8,
                    help="Part C: MuJoCo episodes per N (default 8; 0: none)")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0, help="seed of the placements (default 0)")
    ap.add_argument("--smoke", action="store_true", help="2 episodes each, N <= 2 (a test)")
    ap.add_argument(
        "--parts", default="ABC", help="parts to run, e.g. C (default ABC; the figure: A and B)"
    )
    ap.add_argument("--out", type=Path, default=Path("experiments/studies/figures/team_study.png"))
    ap.add_argument("--csv", type=Path, default=None, help="one row per episode")
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.seed < 0 or a.mujoco_episodes < 0:
        ap.error("--episodes: allowed >= 1; --mujoco-episodes, --seed: allowed >= 0")
    parts = set(a.parts.upper())
    if not parts or parts - set("ABC"):
        ap.error(f"--parts={a.parts!r}: allowed letters A, B, C")
    m = 2 if a.smoke else a.episodes
    ns = (1, 2) if a.smoke else (1, 2, 3, 4)
    t0 = time.perf_counter()
    rows_a, rows_b = [], []
    try:
        for placement in PLACEMENTS if "A" in parts else ():
            for n in ns:
                if n == 1 and placement != "random":
                    continue
                rng = np.random.default_rng([a.seed, n, PLACEMENTS.index(placement)])
                for k in range(m):
                    r = _pursuit_row(_pursuit(n, placement, rng, a.seed * 1000 + k))
                    rows_a.append({"part": "pursuit", "placement": placement, **r})
        for rule in ("nearest", "weighted") if "B" in parts else ():
            for n in (1, 2) if a.smoke else (1, 2, 3):
                rng = np.random.default_rng([a.seed, n, 7 + (rule == "weighted")])
                for k in range(m):
                    rows_b.append({"part": "evasion", **_evasion_row(_evasion(n, rule, rng, k))})
        rows_c = []
        for n in ((1, 2) if a.smoke else (1, 2, 3, 4)) if "C" in parts else ():
            rng = np.random.default_rng([a.seed, n, 11])
            for k in range(1 if a.smoke and a.mujoco_episodes else a.mujoco_episodes):
                rows_c.append({"part": "mujoco", **_physical_row(_physical(n, rng, k))})
    except ScenarioError as e:
        print(f"team_study: error: {e}", file=sys.stderr)
        return 2
    print(f"Part A, pursuit: capture time T (s) and team bound min_i T2_i (s), median "
          f"[min, max] over {m} episodes")  # fmt: skip
    print(f"{'placement':9} {'N':>2} {'captured':>8} {'T (s)':>26} {'min T2_i (s)':>26} "
          f"{'T / min T2_i':>22} {'held':>5}")  # fmt: skip
    groups = sorted({(r["placement"], r["n"]) for r in rows_a},
                    key=lambda g: (PLACEMENTS.index(g[0]), g[1]))  # fmt: skip
    for g in groups:
        rs = [r for r in rows_a if (r["placement"], r["n"]) == g]
        held = sum(r["team_held"] and r["pairs_held"] for r in rs)
        print(f"{g[0]:9} {g[1]:>2} {sum(r['captured'] for r in rs):>5}/{len(rs):<2} "
              f"{_q([r['T'] for r in rs]):>26} {_q([r['bound'] for r in rs]):>26} "
              f"{_q([r['tightness'] for r in rs]):>22} {held:>2}/{len(rs)}")  # fmt: skip
    print()
    print("Part B, evasion (no theorem for N > 1): episodes keeping rho_i > rho_min = 5 m "
          "against every pursuer over 10 s")  # fmt: skip
    print(f"{'rule':8} {'N':>2} {'kept':>7} {'closest range (m)':>26}")
    for rule in ("nearest", "weighted"):
        for n in sorted({r["n"] for r in rows_b}):
            rs = [r for r in rows_b if r["rule"] == rule and r["n"] == n]
            print(f"{rule:8} {n:>2} {sum(r['kept'] for r in rs):>4}/{len(rs):<2} "
                  f"{_q([r['closest_m'] for r in rs]):>26}")  # fmt: skip
    if rows_c:
        print()
        print("Part C, MuJoCo (envelope gains, clustered pursuers, chassis collide): capture "
              "time (s) in both models, teammate contacts per episode")  # fmt: skip
        print(f"{'N':>2} {'T kinematic':>24} {'T MuJoCo':>24} {'team outcome':>22} "
              f"{'contacts':>9} {'MuJoCo/kin, contact':>20} {'no contact':>11}")  # fmt: skip
        for n in sorted({r["n"] for r in rows_c}):
            rs = [r for r in rows_c if r["n"] == n]
            outs = {}
            for r in rs:
                outs[r["outcome"] or "-"] = outs.get(r["outcome"] or "-", 0) + 1
            with_c = [r["ratio"] for r in rs if r["contacts"]]
            without = [r["ratio"] for r in rs if not r["contacts"]]
            print(f"{n:>2} {_q([r['T_kinematic'] for r in rs]):>24} "
                  f"{_q([r['T_mujoco'] for r in rs]):>24} "
                  f"{', '.join(f'{k} {v}' for k, v in sorted(outs.items())):>22} "
                  f"{sum(r['contacts'] > 0 for r in rs):>4}/{len(rs):<4} "
                  f"{_q(with_c):>20} {_q(without):>11}")  # fmt: skip
        flagged = [r for r in rows_c if r["implausible"]]
        print(f"implausible contact in {len(flagged)}/{len(rows_c)} MuJoCo episodes"
              + (f" ({', '.join(sorted({r['implausible'] for r in flagged}))})" if flagged
                 else ""))  # fmt: skip
    if rows_a and rows_b:
        _figure(rows_a, rows_b, a.out)
        print(f"figure -> {a.out}")
    print(f"({time.perf_counter() - t0:.1f} s)")
    if a.csv:
        keys = sorted({k for r in rows_a + rows_b + rows_c for k in r})
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(rows_a + rows_b + rows_c)
    return 0


def _figure(rows_a, rows_b, out: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(10, 3.6))
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    colors = {"random": "#0072B2", "even": "#009E73", "cluster": "#D55E00"}
    for placement in PLACEMENTS:
        ns = sorted({r["n"] for r in rows_a if r["placement"] == placement})
        med_t = [np.nanmedian([r["T"] for r in rows_a if r["placement"] == placement
                               and r["n"] == n]) for n in ns]  # fmt: skip
        med_k = [np.nanmedian([r["tightness"] for r in rows_a if r["placement"] == placement
                               and r["n"] == n]) for n in ns]  # fmt: skip
        ax1.plot(ns, med_t, "o-", color=colors[placement], label=placement)
        ax2.plot(ns, med_k, "o-", color=colors[placement], label=placement)
    for r in rows_a:
        ax1.plot(r["n"] + 0.08 * (PLACEMENTS.index(r["placement"]) - 1), r["T"], ".",
                 color=colors[r["placement"]], alpha=0.25, ms=3)  # fmt: skip
    ax1.set(xlabel="pursuers N", ylabel="capture time T (s), median", title="pursuit")
    ax2.set(xlabel="pursuers N", ylabel="T / min_i T2_i, median", title="team-bound tightness")
    ax2.set_ylim(bottom=0)
    for rule, c in (("nearest", "#CC79A7"), ("weighted", "#E69F00")):
        ns = sorted({r["n"] for r in rows_b if r["rule"] == rule})
        share = [np.mean([r["kept"] for r in rows_b if r["rule"] == rule and r["n"] == n])
                 for n in ns]  # fmt: skip
        ax3.plot(ns, share, "o-", color=c, label=rule)
    ax3.set(xlabel="pursuers N", ylabel="share keeping rho > rho_min", ylim=(-0.05, 1.05),
            title="evasion (no theorem for N > 1)")  # fmt: skip
    for ax in (ax1, ax2, ax3):
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
