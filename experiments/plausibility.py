"""Contact plausibility of MuJoCo runs: the monitor's figures and an independent check.

For each scenario (and floor friction) prints the figures of
:class:`pe_mujoco.engines.mujoco.plausibility.PlausibilityMonitor` (sensor histories, every physics
step)
and, with ``--check``, the same figures measured independently: the run is replayed one
physics step at a time with the episode's own wheel set points, reading ``data.contact`` and
``mj_contactForce`` after every step (wheel and caster normal forces, contact-point
velocities from ``mj_objectVelocity``).

    python experiments/plausibility.py [--cases pursuit-case1 ...] [--mu 1 0.3 0.15]
        [--at-rest] [--check] [--set KEY=VALUE ...]

Units: N, m/s, J; fractions of physics steps.
"""

from __future__ import annotations

import argparse

from pe_mujoco.engines.mujoco.plausibility import figures_of, replay_contacts
from pe_mujoco.engines.mujoco.serial import Episode, mujoco_config
from pe_mujoco.spec.scenarios import get_scenario


def _row(label, fig) -> str:
    return (
        f"{label:<34} unloaded {fig['unloaded_fraction']:7.2%}  "
        f"peak/static {fig['peak_wheel_load_ratio']:6.2f}  "
        f"caster {fig['peak_caster_load_n']:7.1f} N ({fig['caster_contact_fraction']:6.2%})  "
        f"slip {fig['peak_contact_slip_m_s']:5.2f} m/s  "
        f"inj {fig['contact_energy_injected_j']:7.3f} J"
    )


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["pursuit-case1"])
    ap.add_argument("--mu", nargs="+", type=float, default=[1.0])
    ap.add_argument("--at-rest", action="store_true", help="mujoco.start_at_speed = false")
    ap.add_argument("--check", action="store_true", help="also replay with mj_contactForce")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    ap.add_argument("--smoke", action="store_true", help="one 1 s run (checks the script runs)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.set = [*args.set, "t_final=1.0"]
    rows = []
    for case in args.cases:
        for mu in args.mu:
            over = {"capture_radius": 0.1, "mujoco.pass_through": True,
                    "mujoco.floor_friction": mu}  # fmt: skip
            if args.at_rest:
                over["mujoco.start_at_speed"] = False
            for kv in args.set:
                key, value = kv.split("=", 1)
                try:
                    over[key] = float(value)
                except ValueError:
                    over[key] = {"true": True, "false": False}.get(value, value)
            sc = get_scenario(case, over)
            ep = Episode(sc, mujoco_config(sc))
            traj = ep.run()
            fig = figures_of(traj)
            print(_row(f"{case} mu={mu:g} [{traj.status}]", fig))
            row = {"case": case, "mu": mu, "status": traj.status, **fig}
            if args.check:
                ref = replay_contacts(ep, traj)
                print(_row("   replay (mj_contactForce)", ref))
                row["replay"] = ref
            rows.append(row)
    return rows


if __name__ == "__main__":
    main()
