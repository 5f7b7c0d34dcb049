"""Chassis contacts between teammates (issue 21): recorded, never an end.

Pursuers converging on one evader meet each other; the ideal model has no such effect. A
MuJoCo team run records each contact between two pursuers' chassis as one event:

    {"t": s, "pair": [i, j], "impulse_n_s": N s, "duration_s": s, "peak_force_n": N,
     "peak_moment_n_m": N m}

``t`` is the time of the state in which the two chassis first touch, ``pair`` the two
pursuers (0-based, i < j), ``impulse_n_s`` the normal impulse: the normal contact force
(``mujoco.mj_contactForce``, summed over the contact points between the two chassis boxes)
integrated over every physics step of the contact (force times the timestep), ``duration_s``
the contact's length (physics steps times the timestep), ``peak_force_n`` the largest
summed normal force of one step, ``peak_moment_n_m`` the largest moment of one step's
contact forces about the robots' centre-of-mass height h (sum over the contact points of
|F_c| |z_c - h|: the roll or pitch moment a horizontal push at bumper height puts on each
robot; pe_mujoco.engines.mujoco.plausibility's collision allowance). An event ends at the
first physics step without a contact between the two; a contact that lasts to the end of
the run ends there.

Contacts are read after every physics step, but only while two pursuers are near: at each
control sample :meth:`TeammateContacts.near` tests every pair's centre distance against the
plan's ``teammate_range`` (the chassis contact distance, the contact margin, and twice the
top speed times the control period, the most two robots close in one interval); while any
pair is near the kernel steps that interval one physics step at a time and calls
:meth:`TeammateContacts.read` after each (the same physics: ``mj_step(m, d, n)`` is n
single steps). Pass-through runs have no chassis contacts at all (``teammate_range`` None).
Contacts between the evader and a pursuer keep their one-on-one meaning
(rules.end_status, ``stop_on_contact``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from pe_mujoco.engines.mujoco.physics import robot_geometry


def event(t0: float, pair, impulse: float, steps: int, dt: float, peak: float,
          moment: float) -> dict:  # fmt: skip
    """One teammate contact's record (the module docstring's keys, SI units)."""
    return {"t": t0, "pair": [int(pair[0]), int(pair[1])], "impulse_n_s": impulse,
            "duration_s": steps * dt, "peak_force_n": peak, "peak_moment_n_m": moment}  # fmt: skip


class TeammateContacts:
    """The teammate contacts of one episode (see the module docstring).

    Args:
        plan: the EpisodePlan (its ``teammate_range``, m, or None).
        sp: the ScenePhysics (its pursuers' chassis geoms and the timestep).
    """

    def __init__(self, plan, sp) -> None:
        self.range = plan.teammate_range
        self.geoms = {int(r.chassis_geom): i for i, r in enumerate(sp.pursuers)}
        self.ids = np.array(sorted(self.geoms), dtype=np.intp)
        self.dt = float(sp.timestep)
        self.n = len(sp.pursuers)
        #: the robots' centre-of-mass height above the floor at the ride height (m)
        self.h = robot_geometry(sp.model, sp.robot_spec)["com_height_m"]
        # pair -> [t0, impulse, peak, steps, peak moment]
        self.open: dict[tuple[int, int], list] = {}
        self.events: list[dict] = []
        self._f6 = np.zeros(6)

    def near(self, xy) -> bool:
        """True when two pursuers are within ``teammate_range`` at this control sample
        (``xy``: each pursuer's (x, y), m); closes every open event when none is."""
        r = self.range
        if r is None:
            return False
        n = self.n
        for j in range(1, n):
            xj, yj = xy[j]
            for i in range(j):
                xi, yi = xy[i]
                if math.hypot(xj - xi, yj - yi) < r:
                    return True
        if self.open:
            self.close()
        return False

    def read(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """After one physics step: add each touching pair's normal force times the timestep
        (the force of the step just taken: mj_step computes the contacts at the state it
        starts from); end the events of pairs no longer touching."""
        n = data.ncon
        forces: dict[tuple[int, int], float] = {}
        moments: dict[tuple[int, int], float] = {}
        if n:
            g1 = data.contact.geom1[:n]
            g2 = data.contact.geom2[:n]
            hits = np.flatnonzero(np.isin(g1, self.ids) & np.isin(g2, self.ids))
            z = data.contact.pos[:n, 2]
            for c in hits.tolist():
                a, b = self.geoms[int(g1[c])], self.geoms[int(g2[c])]
                mujoco.mj_contactForce(model, data, c, self._f6)
                key = (a, b) if a < b else (b, a)
                f = abs(float(self._f6[0]))
                forces[key] = forces.get(key, 0.0) + f
                moments[key] = moments.get(key, 0.0) + f * abs(float(z[c]) - self.h)
        t = float(data.time) - self.dt  # the state the step started from
        for key in [k for k in self.open if k not in forces]:
            self._end(key)
        for key, f in forces.items():
            ev = self.open.get(key)
            if ev is None:
                ev = self.open[key] = [t, 0.0, 0.0, 0, 0.0]
            ev[1] += f * self.dt
            ev[2] = max(ev[2], f)
            ev[3] += 1
            ev[4] = max(ev[4], moments[key])

    def record(self, key) -> dict:
        """The record of the open event of ``key`` (pair), as it stands."""
        t0, impulse, peak, steps, moment = self.open[key]
        return event(t0, key, impulse, steps, self.dt, peak, moment)

    def _end(self, key) -> None:
        self.events.append(self.record(key))
        del self.open[key]

    def close(self) -> list[dict]:
        """End every open event; every event so far, by start time (then pair)."""
        for key in sorted(self.open):
            self._end(key)
        self.events.sort(key=lambda e: (e["t"], e["pair"]))
        return self.events
