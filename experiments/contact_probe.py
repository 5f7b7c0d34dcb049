"""Independent contact probe: every contact read with ``mujoco.mj_contactForce`` each step.

Runs the MuJoCo episodes of a study (a sweep TOML, optionally filtered) one at a time in the
serial kernel with a per-physics-step hook that reads ``data.contact`` and
``mujoco.mj_contactForce`` after every physics step (not the touch sensors the plausibility
monitor uses), and prints, per episode and as a summary over the episodes:

* ``load``: peak driven-wheel normal force / its static load (the weight less what the
  casters carry at rest, halved; the worse robot);
* ``unl%``: share of physics steps with a driven wheel below 1 % of its static load;
* ``caster/W``: peak caster normal force / robot weight m g;
* ``pitch mrad``: largest |chassis pitch| (rad x 1e3) of either robot;
* ``inj J``: largest net work of the wheels' normal contact forces over any interval (J);
* ``dE J``: largest rise of the robots' kinetic + potential energy over any 2 ms step, J
  (a contact that throws a wheel up shows here).

    python experiments/contact_probe.py experiments/studies/slip_patches.toml \
        --where "mujoco.low_friction_patches~0.02,0.05"
    python experiments/contact_probe.py experiments/studies/globality.toml \
        --where "law.kind=half-global" [--limit 20] [--smoke]
    python experiments/contact_probe.py SPEC --friction-timeconst 0.05 --fidelity

``--fidelity`` first prints the paper cases' nominal fidelity (tests/test_fidelity.py's
setting); ``--friction-timeconst`` scans the wheel-ground friction rows' time constant;
``--tyre S`` sets the tyre's saturation slip speed (m/s; ``--tyre 0``: the model without
the tyre, pe_mujoco.engines.mujoco.tyre).

``--where KEY=VALUE`` keeps rows whose swept value equals VALUE; ``KEY~A,B`` keeps rows whose
value's text contains A or B (patches are lists). Units SI. Deterministic (the study's seeds).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook
from pe_mujoco.engines.mujoco.plausibility import caster_static_load
from pe_mujoco.engines.mujoco.serial import Episode
from pe_mujoco.spec import constants as C
from pe_mujoco.studies.sweep.resolution import iter_resolved
from pe_mujoco.studies.sweep.spec import load_spec

#: Probe columns (header, key, format).
COLUMNS = (
    ("load", "load", "{:7.2f}"),
    ("unl%", "unloaded_pct", "{:7.3f}"),
    ("caster/W", "caster", "{:8.3f}"),
    ("pitch mrad", "pitch_mrad", "{:10.1f}"),
    ("inj J", "inject_j", "{:7.3f}"),
    ("dE J", "energy_rise_j", "{:7.3f}"),
)


class ContactProbe(EpisodeHook):
    """Reads every contact with mj_contactForce after each physics step (SI units)."""

    per_physics_step = True

    def start(self, plan, sp) -> None:
        m = sp.model
        self.m = m
        self.wheel, self.caster = {}, {}
        for ri, role in enumerate(C.ROLES):
            r = sp.robots[role]
            for j, g in enumerate(r.wheel_geoms):
                self.wheel[int(g)] = (ri, j)
            for j, g in enumerate(r.caster_geoms):
                self.caster[int(g)] = (ri, j)
        g = float(np.linalg.norm(m.opt.gravity))
        self.weight = np.array(
            [float(m.body_subtreemass[sp.robots[role].frame_body]) * g for role in C.ROLES]
        )
        # the wheels' static load: the weight less what the casters carry at rest
        preload = np.array([caster_static_load(m, role) for role in C.ROLES])
        self.static = 0.5 * (self.weight - 2.0 * preload)
        self.qadr = [int(sp.robots[role].qpos) for role in C.ROLES]  # freejoint qpos address
        self.wheel_body = {g: int(m.geom_bodyid[g]) for g in self.wheel}
        self.f6 = np.zeros(6)
        self.vel = np.zeros(6)
        self.steps = 0
        self.unloaded = 0
        self.peak_wheel = np.zeros(2)
        self.peak_caster = np.zeros(2)
        self.peak_pitch = 0.0
        self.work = np.zeros(2)
        self.work_min = np.zeros(2)
        self.inject = np.zeros(2)
        self.energy_prev = None
        self.energy_rise = 0.0

    def physics_step(self, sp) -> None:
        m, d = self.m, sp.data
        fw = np.zeros((2, 2))
        fc = np.zeros((2, 2))
        power = np.zeros(2)
        for i in range(d.ncon):
            con = d.contact[i]
            for gid in (int(con.geom1), int(con.geom2)):
                if gid in self.wheel:
                    mujoco.mj_contactForce(m, d, i, self.f6)
                    ri, j = self.wheel[gid]
                    fn = abs(self.f6[0])
                    fw[ri, j] += fn
                    mujoco.mj_objectVelocity(
                        m, d, mujoco.mjtObj.mjOBJ_BODY, self.wheel_body[gid], self.vel, 0
                    )
                    power[ri] += fn * self.vel[5]  # axle's vertical speed (world frame)
                elif gid in self.caster:
                    mujoco.mj_contactForce(m, d, i, self.f6)
                    ri, j = self.caster[gid]
                    fc[ri, j] += abs(self.f6[0])
        self.steps += 1
        self.unloaded += int((fw < 0.01 * self.static[:, None]).any())
        self.peak_wheel = np.maximum(self.peak_wheel, fw.max(axis=1) / self.static)
        self.peak_caster = np.maximum(self.peak_caster, fc.max(axis=1) / self.weight)
        for a in self.qadr:
            w, x, y, z = d.qpos[a + 3 : a + 7]
            pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
            self.peak_pitch = max(self.peak_pitch, abs(pitch))
        self.work += power * m.opt.timestep
        self.work_min = np.minimum(self.work_min, self.work)
        self.inject = np.maximum(self.inject, self.work - self.work_min)
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        e = float(d.energy[0] + d.energy[1])
        if self.energy_prev is not None:
            self.energy_rise = max(self.energy_rise, e - self.energy_prev)
        self.energy_prev = e

    def finish(self, n: int) -> dict:
        return {
            "contact_probe": {
                "load": float(self.peak_wheel.max()),
                "unloaded_pct": 100.0 * self.unloaded / max(1, self.steps),
                "caster": float(self.peak_caster.max()),
                "pitch_mrad": 1e3 * self.peak_pitch,
                "inject_j": float(self.inject.max()),
                "energy_rise_j": self.energy_rise,
                "steps": self.steps,
            }
        }


def _keep(params: dict, where: list[str]) -> bool:
    for cond in where:
        if "~" in cond:
            key, alts = cond.split("~", 1)
            text = str(params.get(key))
            if not any(a in text for a in alts.split(",")):
                return False
        else:
            key, value = cond.split("=", 1)
            if str(params.get(key)) != value:
                return False
    return True


#: Model overrides of a scan (``--friction-timeconst``, ``--impratio``); None keeps the model's.
IMPRATIO = None
NORMAL_TIMECONST = None


def _episode(scenario, config=None, seed=0, hooks=(), friction_timeconst=None):
    """A serial Episode; ``friction_timeconst`` (s) overrides the wheel-ground pairs'
    solreffriction time constant on its compiled model (a scan; None keeps the model's),
    :data:`IMPRATIO` the friction-to-normal impedance ratio."""
    ep = Episode(scenario, config, seed=seed, hooks=list(hooks))
    if IMPRATIO is not None:
        ep.sp.model.opt.impratio = IMPRATIO
    if NORMAL_TIMECONST is not None:  # the pairs' normal rows (friction rows keep theirs)
        m = ep.sp.model
        if friction_timeconst is None:
            m.pair_solreffriction[:] = m.pair_solref
        m.pair_solref[:, 0] = NORMAL_TIMECONST
    if friction_timeconst is not None:
        ep.sp.model.pair_solreffriction[:, 0] = friction_timeconst
        ep.sp.model.pair_solreffriction[:, 1] = 1.0
    return ep


def fidelity(friction_timeconst=None) -> list[dict]:
    """The nominal fidelity figures of the paper's four cases (tests/test_fidelity.py's
    setting): capture time ratio MuJoCo / kinematic, path maxima (m), min range difference."""
    from pe_mujoco.engines.kinematic import simulate
    from pe_mujoco.spec.scenarios import get_scenario
    from pe_mujoco.theory.compare import compare

    out = []
    for name in ("pursuit-case1", "pursuit-case2", "evasion-case1", "evasion-case2"):
        over = {"capture_radius": 0.1, "mujoco.pass_through": True}
        if TYRE is not None:
            over["mujoco.tyre_saturation_slip_m_s"] = TYRE
        sc = get_scenario(name, over)
        ep = _episode(sc, friction_timeconst=friction_timeconst)
        c = compare(simulate(sc), ep.run())
        row = {
            "case": name,
            "capture_time_ratio": c.get("capture_time_ratio") or math.nan,
            "pursuer_path_max_m": c["pursuer_path_max_m"],
            "evader_path_max_m": c["evader_path_max_m"],
            "min_range_diff_m": c.get("min_range_diff_m", math.nan),
        }
        print(
            f"{name:<14} capture {100 * (row['capture_time_ratio'] - 1):+.2f} %  "
            f"paths {row['pursuer_path_max_m']:.3f} / {row['evader_path_max_m']:.3f} m  "
            f"min range diff {row['min_range_diff_m']:+.4f} m",
            flush=True,
        )
        out.append(row)
    return out


#: ``--tyre``: the tyre's saturation slip speed (m/s, 0: off); None keeps the run's.
TYRE = None


def probe(task, friction_timeconst=None) -> dict:
    """Probe figures of one resolved MuJoCo task (pe_mujoco.studies.sweep EpisodeTask)."""
    hook = ContactProbe()
    config = task.config
    if TYRE is not None:
        config = dataclasses.replace(config, tyre_saturation_slip_m_s=TYRE)
    ep = _episode(task.scenario, config, task.seed, [hook], friction_timeconst)
    traj = ep.run()
    out = dict(traj.meta["hooks"]["contact_probe"])
    out["status"] = traj.meta.get("status", "")
    out["monitor"] = traj.meta["hooks"]["plausibility"]
    return out


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec", nargs="?", help="sweep TOML (none: --fidelity only)")
    ap.add_argument("--where", action="append", default=[], help="KEY=VALUE or KEY~A,B")
    ap.add_argument("--limit", type=int, default=0, help="at most N episodes (0: all)")
    ap.add_argument("--smoke", action="store_true",
                    help="the spec's smoke variant (no spec: slip_patches.toml's)")  # fmt: skip
    ap.add_argument("--quiet", action="store_true", help="summary only")
    ap.add_argument(
        "--friction-timeconst", type=float, default=None,
        help="override the wheel-ground pairs' solreffriction time constant (s)",
    )  # fmt: skip
    ap.add_argument(
        "--fidelity", action="store_true", help="also the four paper cases' nominal fidelity"
    )
    ap.add_argument("--impratio", type=float, default=None, help="override opt.impratio")
    ap.add_argument(
        "--normal-timeconst", type=float, default=None,
        help="override the wheel-ground pairs' normal solref time constant (s)",
    )  # fmt: skip
    ap.add_argument(
        "--tyre", type=float, default=None,
        help="the tyre's saturation slip speed (m/s; 0: off, MuJoCo's plain soft friction)",
    )  # fmt: skip
    args = ap.parse_args(argv)
    global IMPRATIO, NORMAL_TIMECONST, TYRE
    IMPRATIO, NORMAL_TIMECONST, TYRE = args.impratio, args.normal_timeconst, args.tyre
    if args.fidelity:
        fidelity(args.friction_timeconst)
    if args.spec is None and args.smoke:  # --smoke alone: the slip-patch study's smoke rows
        args.spec = str(Path(__file__).resolve().parent / "studies" / "slip_patches.toml")
    if args.spec is None:
        return []
    spec = load_spec(args.spec, smoke=args.smoke)
    rows = []
    head = "  ".join(h for h, _, _ in COLUMNS)
    if not args.quiet:
        print(f"{'#':>3}  {'row':<40} {head}  monitor load / caster")
    t0 = time.perf_counter()
    for params, task in iter_resolved(spec):
        if task.model != "mujoco" or not _keep(params, args.where):
            continue
        r = probe(task, args.friction_timeconst)
        r["row"] = {k: params[k] for k in spec.axes if k in params}
        rows.append(r)
        if not args.quiet:
            label = ",".join(f"{v}" for v in r["row"].values())[:40]
            vals = "  ".join(f.format(r[k]) for _, k, f in COLUMNS)
            mon = r["monitor"]
            print(
                f"{len(rows):3d}  {label:<40} {vals}  "
                f"{mon['peak_wheel_load_ratio']:.2f} / {mon['peak_caster_load_fraction']:.3f}",
                flush=True,
            )
        if args.limit and len(rows) >= args.limit:
            break
    if not rows:
        sys.exit("contact_probe: no MuJoCo rows match")
    print(f"summary over {len(rows)} episodes ({time.perf_counter() - t0:.0f} s):")
    for h, k, f in COLUMNS:
        x = np.array([r[k] for r in rows])
        top, mid = f.format(x.max()).strip(), f.format(np.median(x)).strip()
        print(f"  {h:<11} max {top:>9}  median {mid}")
    load = np.array([r["load"] for r in rows])
    cast = np.array([r["caster"] for r in rows])
    unl = np.array([r["unloaded_pct"] for r in rows])
    print(
        f"  rows with load > 1.3x: {int((load > 1.3).sum())}, > 2x: {int((load > 2).sum())}, "
        f"> 3x: {int((load > 3).sum())}; caster > 0.5 W: {int((cast > 0.5).sum())}; "
        f"any unloaded step: {int((unl > 0).sum())}"
    )
    return rows


if __name__ == "__main__":
    main()
