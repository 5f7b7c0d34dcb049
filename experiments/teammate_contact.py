"""What a collision between two pursuers does in MuJoCo: forces, impulse, tipping, wheel lift.

Two pursuers mirrored about an evader's straight path, facing it (the evader drives between
them; both turn after it onto the line behind it and meet there), chassis contact on. The
serial kernel records each teammate contact (pe_mujoco.engines.mujoco.episode.teammates);
this script reads the same physics independently, after every physics step, with a hook:
the normal force between the two chassis from ``mujoco.mj_contactForce`` on ``data.contact``,
each pursuer's chassis roll and pitch, its driven wheels' and casters' normal loads (touch
sensors). It prints, per recorded contact event:

* ``t s``, ``dur s``: start and length; ``J N s``: the recorded normal impulse and ``J_probe``
  the probe's (the same sum, read independently); ``peak N``: largest normal force;
* ``m v N s``: each pursuer's momentum m |v| just before the contact, the impulse's scale;
* ``|roll|, |pitch| mrad``: the largest chassis tilt of either pursuer during the event
  (tipping over needs tens of degrees); ``min wheel/static``: the smallest driven-wheel load
  over its static load (0: a wheel off the floor); ``caster/W``: the largest caster load over
  the robot's weight;

then the largest push moment about the centre-of-mass height (the events'
``peak_moment_n_m``), the wheel bound with and without the collision allowance it gives
(models/README.md, "Collisions") and the run's plausibility verdict per pursuer
(pe_mujoco.engines.mujoco.plausibility).

    python experiments/teammate_contact.py [--x 3.0] [--y 1.0] [--t-final 4.0] [--smoke]

``--x``, ``--y``: the pursuers' start (x, +-y) in m, facing -x; the evader starts at the origin
heading +x at 1 m/s. ``--smoke`` runs to 2 s (the first contact is at about 1.5 s).
"""

from __future__ import annotations

import argparse
import math

import mujoco
import numpy as np

from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook
from pe_mujoco.engines.mujoco.plausibility import (
    caster_static_load,
    collision_moment,
    envelope_of,
    robot_geometry,
)
from pe_mujoco.engines.mujoco.serial import Episode
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.scenarios import scenario_from_dict


def scenario(x: float, y: float, t_final: float):
    """The mirrored pair: pursuers at (x, +-y) facing -x, the evader at the origin heading +x."""
    return scenario_from_dict({
        "name": "teammate-contact", "role": "pursuit", "omega_max": 1.0, "t_final": t_final,
        "capture_radius": 0.1, "evader": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "pursuers": [{"x": x, "y": y, "theta": "pi"}, {"x": x, "y": -y, "theta": "pi"}],
        "opponent": {"kind": "constant", "speed": 1.0, "omega0": 0.0},
    })  # fmt: skip


class Probe(EpisodeHook):
    """Per physics step: the two pursuers' chassis normal force (N), roll and pitch (rad),
    driven-wheel and caster loads (N), planar speed (m/s)."""

    per_physics_step = True

    def start(self, plan, sp) -> None:
        m = sp.model
        self.sp = sp
        self.names = plan.pursuer_names
        self.chassis = {int(sp.robots[n].chassis_geom) for n in self.names}

        def adr(name, sensor):
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, C.scoped(name, sensor))
            return int(m.sensor_adr[i])

        self.wheel = {n: [adr(n, s) for s in C.WHEEL_LOAD_SENSORS] for n in self.names}
        self.caster = {n: [adr(n, s) for s in C.CASTER_LOAD_SENSORS] for n in self.names}
        self.rows = []
        self.f6 = np.zeros(6)

    def physics_step(self, sp) -> None:
        d = sp.data
        force = 0.0
        for c in range(d.ncon):
            if {int(d.contact.geom1[c]), int(d.contact.geom2[c])} == self.chassis:
                mujoco.mj_contactForce(sp.model, d, c, self.f6)
                force += abs(float(self.f6[0]))
        row = [float(d.time) - sp.timestep, force]
        for n in self.names:
            roll, pitch = sp.roll_pitch(n)
            row += [
                roll,
                pitch,
                *(float(d.sensordata[a]) for a in self.wheel[n]),
                *(float(d.sensordata[a]) for a in self.caster[n]),
                sp.speed_world(n),
            ]
        self.rows.append(row)

    def finish(self, n: int) -> dict:
        return {}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--x", type=float, default=3.0, help="pursuers' start x (m)")
    ap.add_argument("--y", type=float, default=1.0, help="pursuers' start |y| (m)")
    ap.add_argument("--t-final", type=float, default=4.0, help="run length (s)")
    ap.add_argument("--smoke", action="store_true", help="2 s only")
    args = ap.parse_args(argv)
    if not args.t_final > 0:
        ap.error(f"--t-final {args.t_final}: allowed > 0 (s)")
    if args.smoke:
        args.t_final = 2.0
    probe = Probe()
    ep = Episode(scenario(args.x, args.y, args.t_final), hooks=[probe])
    tr = ep.run()
    sp = ep.sp
    R = np.array(probe.rows)  # (steps, 2 + 7 per pursuer)
    t, force = R[:, 0], R[:, 1]
    dt = sp.timestep
    g = float(np.linalg.norm(sp.model.opt.gravity))
    mass = float(sp.model.body_subtreemass[sp.pursuer.frame_body])
    static = 0.5 * (mass * g - 2.0 * caster_static_load(sp.model))
    events = tr.meta["teammate_contacts"]
    print(f"run: {tr.status} at t = {tr.t[-1]:.2f} s; {len(events)} teammate contact(s); "
          f"pursuer mass {mass:.2f} kg, static wheel load {static:.1f} N")  # fmt: skip
    print(
        f"{'t s':>7} {'dur s':>6} {'J N s':>8} {'J_probe':>8} {'peak N':>8} {'m v N s':>12} "
        f"{'|roll| mrad':>11} {'|pitch| mrad':>12} {'min wheel/static':>16} {'caster/W':>8}"
    )
    out = []
    for e in events:
        inside = (t >= e["t"] - 1e-9) & (t < e["t"] + e["duration_s"] - 1e-9)
        before = np.flatnonzero(t < e["t"] - 1e-9)
        k0 = before[-1] if before.size else 0
        cols = [2 + 7 * i for i in range(2)]
        roll = max(np.abs(R[inside, c]).max() for c in cols)
        pitch = max(np.abs(R[inside, c + 1]).max() for c in cols)
        wheel = min(R[inside, c + 2 : c + 4].min() for c in cols) / static
        caster = max(R[inside, c + 4 : c + 6].max() for c in cols) / (mass * g)
        mv = [mass * R[k0, c + 6] for c in cols]
        j_probe = float(force[inside].sum() * dt)
        print(f"{e['t']:>7.3f} {e['duration_s']:>6.3f} {e['impulse_n_s']:>8.3f} {j_probe:>8.3f} "
              f"{e['peak_force_n']:>8.1f} {mv[0]:>5.1f},{mv[1]:>5.1f} {1e3 * roll:>11.1f} "
              f"{1e3 * pitch:>12.1f} {wheel:>16.3f} {caster:>8.3f}")  # fmt: skip
        out.append({**e, "impulse_probe_n_s": j_probe, "max_roll_rad": float(roll),
                    "max_pitch_rad": float(pitch), "min_wheel_load_ratio": float(wheel),
                    "max_caster_load_fraction": float(caster)})  # fmt: skip
    figures = tr.meta["hooks"]["plausibility"]
    for name in sp.robots:
        if name == C.EVADER:
            continue
        keys = ("unloaded_fraction", "peak_wheel_load_ratio", "peak_caster_load_fraction",
                "contact_energy_injected_j")  # fmt: skip
        vals = ", ".join(f"{k} {figures[f'{name}_{k}']:.3g}" for k in keys)
        print(f"{name}: {vals}")
    base = envelope_of(sp.model, robot=sp.robot_spec)
    geo = robot_geometry(sp.model, sp.robot_spec)
    moment = collision_moment(events)
    allowed = base.with_collision(moment, geo["weight_n"], geo["track_m"])
    print(f"largest push moment about the centre-of-mass height: {moment:.1f} N m; wheel bound "
          f"{base.max_wheel_load_ratio:.3f} without the push, {allowed.max_wheel_load_ratio:.3f} "
          "with it (1 + 2 (mu W h + M) / (W b))")  # fmt: skip
    print(f"run plausible: {figures['plausible']} {figures['implausible']}".rstrip())
    tilt = max((o["max_roll_rad"] for o in out), default=0.0)
    print(f"largest chassis roll during a contact: {math.degrees(tilt):.2f} deg")
    return {"events": out, "figures": figures}


if __name__ == "__main__":
    main()
