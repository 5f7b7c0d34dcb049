"""Where a driven wheel's peak load comes from: the lateral load transfer, heave, and the rest.

For each MuJoCo episode of a study (a sweep TOML, optionally filtered like
``contact_probe.py``), a per-physics-step hook reads every wheel contact with
``mujoco.mj_contactForce`` and splits each driven wheel's normal force N_i into

    N_i = N_s + heave + lateral + rest,   N_s = the wheel's static load,

* ``heave`` = (N_L + N_R) / 2 - N_s: the two wheels' common load above static (vertical
  acceleration of the robot's centre of mass, and load the casters take off or give back);
* ``lateral`` = +- F_y h / b: the quasi-static lateral load transfer of the tyres' total
  lateral force F_y (world frame, on the robot's lateral axis) at the centre-of-mass height
  h over the track b (the envelope's 1 + 2 mu h / b is this term at F_y = mu W);
* ``rest`` = the remainder, (N_L - N_R) / 2 minus the lateral term: the rate of the robot's
  roll angular momentum (the chassis rolling on its suspension) and the casters' roll arm.

It prints, per episode over the physics step of its largest wheel load: that load / N_s,
the three terms / N_s, and |F_y| / (mu (N_L + N_R)) at that step; then the same at the
worst episode, the maxima over the episodes, and how many exceed the derived bound.

    python experiments/wheel_load_budget.py experiments/studies/globality.toml \
        --where law.kind=half-global [--limit N] [--smoke] [--tyre S]

Units SI; deterministic (the study's seeds). ``--smoke``: the spec's smoke rows.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # contact_probe.py, under runpy too
from contact_probe import _keep  # noqa: E402

from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook  # noqa: E402
from pe_mujoco.engines.mujoco.plausibility import (  # noqa: E402
    caster_static_load,
    envelope_of,
    robot_geometry,
)
from pe_mujoco.engines.mujoco.serial import Episode  # noqa: E402
from pe_mujoco.spec import constants as C  # noqa: E402
from pe_mujoco.studies.sweep.resolution import iter_resolved  # noqa: E402
from pe_mujoco.studies.sweep.spec import load_spec  # noqa: E402

TERMS = ("load", "heave", "lateral", "rest", "grip")


class WheelLoadBudget(EpisodeHook):
    """The decomposition of the module docstring at each robot's largest wheel load."""

    per_physics_step = True

    def start(self, plan, sp) -> None:
        m = self.m = sp.model
        geo = robot_geometry(m, sp.robot_spec)
        self.h, self.b = geo["com_height_m"], geo["track_m"]
        self.mu = float(m.pair_friction[:, 0].max())
        self.wheel = {}
        self.chassis = []
        for ri, role in enumerate(C.ROLES):
            r = sp.robots[role]
            for j, g in enumerate(r.wheel_geoms):
                self.wheel[int(g)] = (ri, j)
            self.chassis.append(int(r.body))
        w = np.array([geo["weight_n"]] * 2)
        pre = np.array([caster_static_load(m, role) for role in C.ROLES])
        self.static = 0.5 * (w - 2.0 * pre)
        self.f6 = np.zeros(6)
        self.best = [dict.fromkeys(TERMS, 0.0) for _ in C.ROLES]

    def physics_step(self, sp) -> None:
        m, d = self.m, sp.data
        n = np.zeros((2, 2))
        fy = np.zeros(2)
        for i in range(d.ncon):
            con = d.contact[i]
            g = int(con.geom2) if int(con.geom2) in self.wheel else int(con.geom1)
            if g not in self.wheel:
                continue
            ri, j = self.wheel[g]
            mujoco.mj_contactForce(m, d, i, self.f6)
            frame = np.asarray(con.frame).reshape(3, 3)  # rows: normal, tangent 1, tangent 2
            f_world = frame.T @ self.f6[:3]  # on geom2 (the wheel, pairs' geom2) ...
            if g == int(con.geom1):  # ... or on geom1: the reaction
                f_world = -f_world
            n[ri, j] += abs(self.f6[0])
            lateral_axis = d.xmat[self.chassis[ri]].reshape(3, 3)[:, 1]  # chassis y (left)
            fy[ri] += float(f_world @ lateral_axis)
        for ri in range(2):
            s = self.static[ri]
            j = int(np.argmax(n[ri]))
            if n[ri, j] / s <= self.best[ri]["load"]:
                continue
            sign = 1.0 if j == 0 else -1.0  # left wheel (y > 0) gains load under +F_y... below
            heave = 0.5 * (n[ri].sum()) - s
            # F_y to the left (+y) at the ground, centre of mass h above: the robot rolls
            # right, loading the right wheel: left wheel gets -F_y h / b
            lateral = -sign * fy[ri] * self.h / self.b
            rest = n[ri, j] - s - heave - lateral
            grip = abs(fy[ri]) / max(1e-9, self.mu * n[ri].sum())
            self.best[ri] = {"load": n[ri, j] / s, "heave": heave / s, "lateral": lateral / s,
                             "rest": rest / s, "grip": grip}  # fmt: skip

    def finish(self, n: int) -> dict:
        ri = int(np.argmax([b["load"] for b in self.best]))
        return {"wheel_load_budget": dict(self.best[ri])}


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec", nargs="?", help="sweep TOML (default: globality.toml)")
    ap.add_argument("--where", action="append", default=[], help="KEY=VALUE or KEY~A,B")
    ap.add_argument("--limit", type=int, default=0, help="at most N episodes (0: all)")
    ap.add_argument("--smoke", action="store_true", help="the spec's smoke rows")
    ap.add_argument("--quiet", action="store_true", help="summary only")
    ap.add_argument("--tyre", type=float, default=None,
                    help="the tyre's saturation slip (m/s; 0: off); default the run's")  # fmt: skip
    args = ap.parse_args(argv)
    spec_path = args.spec or str(Path(__file__).resolve().parent / "studies" / "globality.toml")
    spec = load_spec(spec_path, smoke=args.smoke)
    rows, bound = [], None
    if not args.quiet:
        print(f"{'#':>3}  " + "  ".join(f"{t:>8}" for t in TERMS))
    for params, task in iter_resolved(spec):
        if task.model != "mujoco" or not _keep(params, args.where):
            continue
        config = task.config
        if args.tyre is not None:
            config = dataclasses.replace(config, tyre_saturation_slip_m_s=args.tyre)
        ep = Episode(task.scenario, config, seed=task.seed, hooks=[WheelLoadBudget()])
        if bound is None:
            bound = envelope_of(ep.sp.model, robot=ep.sp.robot_spec).max_wheel_load_ratio
        r = ep.run().meta["hooks"]["wheel_load_budget"]
        rows.append(r)
        if not args.quiet:
            print(f"{len(rows):3d}  " + "  ".join(f"{r[t]:8.3f}" for t in TERMS), flush=True)
        if args.limit and len(rows) >= args.limit:
            break
    if not rows:
        sys.exit("wheel_load_budget: no MuJoCo rows match")
    x = {t: np.array([r[t] for r in rows]) for t in TERMS}
    w = int(np.argmax(x["load"]))
    print(f"{len(rows)} episodes; derived bound 1 + 2 mu h / b = {bound:.3f}")
    print("  worst episode:  " + "  ".join(f"{t} {x[t][w]:+.3f}" for t in TERMS))
    print("  max over rows:  " + "  ".join(f"{t} {x[t].max():+.3f}" for t in TERMS))
    over = x["load"] > bound
    print(f"  above the bound: {int(over.sum())}; above 1.3: {int((x['load'] > 1.3).sum())}")
    if over.any():
        q = 1.0 + x["heave"][over] + x["lateral"][over]
        rest = x["rest"][over]
        print(f"  of those, 1 + heave + lateral: max {q.max():.3f}, median {np.median(q):.3f}; "
              f"rest: max {rest.max():+.3f}, median {np.median(rest):+.3f}")  # fmt: skip
    return rows


if __name__ == "__main__":
    main()
