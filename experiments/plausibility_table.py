"""The before/after table of contact plausibility (issue 10): one line per situation.

Runs, serially, each situation the issue measured on the old model and prints the
:class:`pe_mujoco.engines.mujoco.plausibility.PlausibilityMonitor` figures (every physics step):

* the four paper cases, nominal (mu = 1, robots at speed, pass-through, 0.1 m capture);
* pursuit-case1 with the paper's gains at speed, floor friction mu = 0.3 ... 0.05;
* the slip study's setting (pursuit-case2, Theorem 2 gains eps = 0.5: c0 = 1, c = 0.75 m/s,
  k = 18 1/s, eta = 1/12; robots at rest), mu = 1 ... 0.02;
* straight driving at 1 m/s across a patch of the floor's own friction (mu = 1) and
  starting on a mu = 0.3 patch (peak wheel load over static, peak torque).

    python experiments/plausibility_table.py [--quick]

Figures: unloaded = share of physics steps with a driven wheel below 1 % of its static load
(83.4 N); peak/static = largest wheel normal force over the static load; caster = largest
caster load (N) and share of steps with a caster above 1 % of the weight.
"""

from __future__ import annotations

import argparse

import numpy as np

from pe_mujoco.engines.mujoco.plausibility import drive_straight, figures_of
from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.robots import robot
from pe_mujoco.spec.scenarios import get_scenario

R = robot()  # the default robot (pe_mujoco.spec.robots)

THEOREM2 = {"law.epsilon": 0.5, "law.c0": 1.0, "law.c": 0.75, "law.k": 18.0,
            "law.eta": 0.5 / 6.0, "omega_max": 1.0, "t_final": 60.0,
            "mujoco.start_at_speed": False}  # fmt: skip


def _line(label, fig, tr) -> str:
    ct = "" if tr.capture_time is None else f" T={tr.capture_time:.2f}s"
    return (
        f"| {label} | {tr.status}{ct} | {fig['unloaded_fraction']:.2%} "
        f"({fig['pursuer_unloaded_fraction']:.2%}) | {fig['peak_wheel_load_ratio']:.2f} | "
        f"{fig['peak_caster_load_n']:.1f} N ({fig['caster_contact_fraction']:.1%}) | "
        f"{fig['peak_contact_slip_m_s']:.2f} | {fig['contact_energy_injected_j']:.3f} |"
    )


#: overrides of every run (--smoke: 1 s runs)
_SHORTER: dict = {}


def _run(case, over):
    sc = get_scenario(
        case, {"capture_radius": 0.1, "mujoco.pass_through": True, **over, **_SHORTER}
    )
    tr = Episode(sc, mujoco_config(sc)).run()
    return figures_of(tr), tr


def _straight(patches, x0, seconds):
    from pe_mujoco.spec.config import MujocoConfig

    _, sp = build_physics(MujocoConfig(pass_through=True, low_friction_patches=patches))
    sp.set_planar_state(C.PURSUER, (x0, 0.0, 0.0), 1.0, 0.0)
    sp.set_planar_state(C.EVADER, (0.0, 30.0, 0.0))
    sp.forward()
    loads, tau = drive_straight(sp, 1.0, seconds)
    return np.max(loads), np.max(tau)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer situations")
    ap.add_argument(
        "--smoke",
        action="store_true",
        help="the --quick situations, each 1 s long (checks the script runs)",
    )
    args = ap.parse_args(argv)
    if args.smoke:
        args.quick = True
        _SHORTER["t_final"] = 1.0
    print("| situation | end | unloaded (pursuer) | peak/static | caster peak (loaded) "
          "| contact slip m/s | injected J |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    cases = ["pursuit-case1"] if args.quick else ["pursuit-case1", "pursuit-case2",
                                                  "evasion-case1", "evasion-case2"]  # fmt: skip
    for case in cases:
        print(_line(f"{case}, nominal", *_run(case, {})), flush=True)
    mus = [0.2, 0.1] if args.quick else [0.3, 0.2, 0.15, 0.1, 0.05]
    for mu in mus:
        print(_line(f"pursuit-case1 at speed, mu {mu:g}",
                    *_run("pursuit-case1", {"mujoco.floor_friction": mu})), flush=True)  # fmt: skip
    mus = [1.0, 0.15] if args.quick else [1.0, 0.3, 0.15, 0.05, 0.02]
    for mu in mus:
        over = {**THEOREM2, "mujoco.floor_friction": mu}
        print(_line(f"slip-study setting at rest, mu {mu:g}", *_run("pursuit-case2", over)),
              flush=True)  # fmt: skip
    static = 0.5 * R.mass_kg * 9.81
    peak, tau = _straight([[1.0, 0.0, 0.5, 1.0, 1.0]], 0.0, 2.0)
    ref_peak, ref_tau = _straight((), 0.0, 2.0)
    print(
        f"| straight 1 m/s across a mu 1 patch | - | - | {peak / static:.2f} (no patch "
        f"{ref_peak / static:.2f}) | peak torque {tau:.3f} N m (no patch {ref_tau:.3f}) | - | - |"
    )
    peak, tau = _straight([[0.0, 0.0, 0.5, 0.5, 0.3]], 0.0, 0.2)
    print(
        f"| start on a mu 0.3 patch (first 0.2 s) | - | - | {peak / static:.2f} | "
        f"peak torque {tau:.3f} N m | - | - |"
    )


if __name__ == "__main__":
    main()
