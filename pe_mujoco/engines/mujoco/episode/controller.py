"""One episode's controller step, shared by the serial and the batched kernel.

At every control sample k the kernels sample the true poses and every pair's errors
themselves (and run the end checks of :mod:`pe_mujoco.engines.mujoco.episode.rules`); then
:class:`Controller` does the rest, in this order, on Python floats:

1. the measured errors of every pair: the plan's seeded pose noise added to the sampled
   poses, through a second PolarTracker per pair (or the true errors without noise);
2. the laws: each pursuer's and the evader's. In pursuit pursuer i runs its law
   (``command_scalar`` where it exists, with the evader's measured speed if the plan says
   so) on pair i's errors and the evader its strategy (or open-loop table) through the
   team's threat rule (:mod:`pe_mujoco.engines.mujoco.episode.threat`); in evasion the
   evader runs its law through the threat rule and pursuer i its strategy on pair i's
   errors. One pursuer: the threat rule is the identity, the one-on-one game;
3. the wheel layers (inverse kinematics, saturation, rate limits) of every robot;
4. the latency ring: the set points applied are those of ``latency_steps`` samples ago.

Robots are in scene order throughout (pe_mujoco.spec.constants.scene_robots: pursuer,
evader, pursuer2 ..): the poses, the commands, the set points (two per robot, the order of
``ctrl``) and the saturation flags.

Both kernels calling this one step is what makes a batched episode's set points equal the
serial kernel's to the bit (numpy's vectorised atan2, tanh, hypot... differ from the math
module's by an ulp, and the half-global law's branches turn an ulp into another run).

This is the Python path: by default both kernels run the compiled form of this step
(pe_mujoco.engines.mujoco.episode.compiled, equal to it to the bit, tests/test_compiled.py);
this one runs a scenario with no compiled form (a user's own law or opponent class: every
registered one has one), the composer task,
and every run under ``PE_MUJOCO_COMPILED=0``.
"""

from __future__ import annotations

import math

from controllers.angles import PolarTracker
from pe_mujoco.engines.mujoco.episode.plan import PLAN_BLOCK
from pe_mujoco.engines.mujoco.episode.threat import evader_command


def true_sample(q, adr, polars) -> tuple[list, list, list, float]:
    """One control sample's true state, the same in the serial and the batched kernel.

    Args:
        q: the simulation's qpos as a list of floats.
        adr: each robot's free-joint qpos address, in scene order (pursuer, evader, pursuer2..).
        polars: each pair's PolarTracker update (controllers.angles), pursuer 1 first.
    Returns:
        (poses, errors, rhos, check): every robot's planar pose flattened (x m, y m, yaw rad;
        yaw from the chassis quaternion), each pair's unwrapped (rho m, delta, gamma rad),
        the ranges, and the sum of every rho and gamma (non-finite when the state is: the
        divergence check). Python floats and the math module only (the hot loop).
    """
    atan2 = math.atan2
    poses = []
    for a in adr:
        w, x, y, z = q[a + 3], q[a + 4], q[a + 5], q[a + 6]
        poses += (q[a], q[a + 1], atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
    xe, ye, the = poses[3], poses[4], poses[5]
    err = polars[0](poses[0], poses[1], poses[2], xe, ye, the)
    errors, rhos, check = [err], [err[0]], err[0] + err[2]
    for j in range(1, len(polars)):
        o = 3 * (j + 1)
        e_j = polars[j](poses[o], poses[o + 1], poses[o + 2], xe, ye, the)
        errors.append(e_j)
        rhos.append(e_j[0])
        check += e_j[0] + e_j[2]
    return poses, errors, rhos, check


class Controller:
    """The controller of one episode, built from its plan.

    ``layers``: {name: WheelLayer} of every robot, already reset to the plan's start
    commands; ``start_set_points``: the wheel set points (rad/s) at the start, (left, right)
    per robot in scene order, which fill the latency ring; ``qvel``: {name: index of the
    robot's planar velocity in qvel} (for the measured opponent speed). :attr:`polars`
    track each pair's true errors (the kernels call them on the sampled poses; ``polar`` is
    pair 0's). :attr:`target` is the pursuer the evader reacted to at the last sample (-1
    under the weighted rule). The noise and the opponents' tables are drawn from the plan
    :data:`PLAN_BLOCK` samples at a time, for consecutive k.
    """

    __slots__ = (
        "plan", "polars", "polar", "meas", "n", "pursuit", "agents", "opponents", "measured",
        "layers", "fifo", "lat", "depth", "v_e", "v_p", "kb", "noise", "tables", "target",
        "rule", "hyst",
    )  # fmt: skip

    def __init__(self, plan, layers: dict, start_set_points: tuple, qvel: dict) -> None:
        self.plan = plan
        self.n = n = plan.n_pursuers
        self.polars = [PolarTracker().update for _ in range(n)]
        self.polar = self.polars[0]
        self.meas = [PolarTracker().update for _ in range(n)] if plan.has_noise else None
        self.pursuit = plan.is_pursuit
        self.agents, self.opponents = plan.agent_commands, plan.opponent_commands
        self.measured = plan.measured_opponent_speed
        self.layers = [layers[name] for name in plan.robot_names]
        self.lat = plan.latency_steps
        self.depth = self.lat + 1
        self.fifo = [tuple(start_set_points)] * self.depth
        self.v_e = int(qvel[plan.robot_names[1]])
        self.v_p = [int(qvel[name]) for name in plan.pursuer_names]
        self.rule, self.hyst = plan.evader_rule, plan.hysteresis
        self.target = None
        self.kb = 0
        self._draw(0)

    def _draw(self, k0: int) -> None:
        plan = self.plan
        self.kb = k0
        k1 = k0 + PLAN_BLOCK
        self.noise = plan.noise_block(k0, k1).tolist() if plan.has_noise else None
        self.tables = [
            plan.opponent_block(k0, k1, i).tolist() if table else None
            for i, table in enumerate(plan.open_loop_pairs)
        ]

    def commands(self, k, t, poses, errors, qvel) -> tuple:
        """(v m/s, omega rad/s) of every robot, flat in scene order (v_p1, omega_p1, v_e,
        omega_e, v_p2, ...), at control sample k (time t, s).

        ``poses``: the sampled (x m, y m, yaw rad) of every robot, flat, scene order;
        ``errors``: every pair's true (rho, delta, gamma); ``qvel`` is indexed for the
        measured opponent speed (only where the plan measures it)."""
        i = k - self.kb
        if i == PLAN_BLOCK:
            self._draw(k)
            i = 0
        n = self.n
        if self.noise is not None:
            z = self.noise[i]
            xe, ye, the = poses[3] + z[3], poses[4] + z[4], poses[5] + z[5]
            meas = [self.meas[0](poses[0] + z[0], poses[1] + z[1], poses[2] + z[2], xe, ye, the)]
            for j in range(1, n):
                a = 3 * (j + 1)
                meas.append(self.meas[j](poses[a] + z[a], poses[a + 1] + z[a + 1],
                                         poses[a + 2] + z[a + 2], xe, ye, the))  # fmt: skip
        else:
            meas = errors
        return self._laws(i, t, meas, qvel)

    def laws(self, k, t, meas, qvel) -> tuple:
        """:meth:`commands` from every pair's measured errors ``meas`` (the composer task
        measures them itself, pe_mujoco.engines.mujoco.tasks)."""
        i = k - self.kb
        if i == PLAN_BLOCK:
            self._draw(k)
            i = 0
        return self._laws(i, t, meas, qvel)

    def _laws(self, i, t, meas, qvel) -> tuple:
        n = self.n
        tables = self.tables
        if self.pursuit:  # the pursuers' laws; the evader's strategy through the threat rule
            laws = self.agents
            if self.measured:
                o_v = self.v_e
                speed = math.hypot(qvel[o_v], qvel[o_v + 1])
                team = [laws[j](t, *meas[j], opponent_speed=speed) for j in range(n)]
            else:
                team = [laws[j](t, *meas[j]) for j in range(n)]
            if n == 1:  # the threat rule of one pursuer: pair 0's command
                table = tables[0]
                ve, we = self.opponents[0](t, *meas[0]) if table is None else table[i]
                self.target = 0
            else:
                ve, we, self.target = evader_command(
                    self.rule, self.hyst, _Strategy(self.opponents, tables, t, i, meas),
                    [m[0] for m in meas], self.target)  # fmt: skip
        else:  # the pursuers' strategies; the evader's law through the threat rule
            strategies = self.opponents
            team = [
                strategies[j](t, *meas[j]) if tables[j] is None else tables[j][i] for j in range(n)
            ]
            law = _Law(self.agents, t, meas, qvel, self.v_p if self.measured else None)
            if n == 1:
                ve, we = law(0)
                self.target = 0
            else:
                ve, we, self.target = evader_command(
                    self.rule, self.hyst, law, [m[0] for m in meas], self.target)  # fmt: skip
        out = (*team[0], ve, we)
        for j in range(1, n):
            out += tuple(team[j])
        return out

    def set_points(self, k, cmds) -> tuple[tuple, list]:
        """(set points, saturated): every robot's (left, right) wheel set points (rad/s),
        flat in scene order, to hold over the next interval, after the wheel layers and the
        latency ring, from the flat commands of :meth:`commands`; and whether each robot's
        layer saturated its command (scene order)."""
        out, sat = [], []
        for r, layer in enumerate(self.layers):
            c = layer(cmds[2 * r], cmds[2 * r + 1])  # plain floats (command_scalar, table)
            out.append(c.w_left)
            out.append(c.w_right)
            sat.append(c.saturated)
        out = tuple(out)
        if self.lat:
            self.fifo[k % self.depth] = out
            out = self.fifo[(k - self.lat) % self.depth]
        return out, sat


class _Strategy:
    """The evader's strategy against pair j at one sample (role pursuit): its table row or
    its command on pair j's measured errors."""

    __slots__ = ("fns", "tables", "t", "i", "meas")

    def __init__(self, fns, tables, t, i, meas) -> None:
        self.fns, self.tables, self.t, self.i, self.meas = fns, tables, t, i, meas

    def __call__(self, j: int):
        table = self.tables[j]
        return self.fns[j](self.t, *self.meas[j]) if table is None else table[self.i]


class _Law:
    """The evader's law against pair j at one sample (role evasion), with pursuer j's
    measured planar speed when the plan measures it (``v_p``: the pursuers' qvel indices)."""

    __slots__ = ("fns", "t", "meas", "qvel", "v_p")

    def __init__(self, fns, t, meas, qvel, v_p) -> None:
        self.fns, self.t, self.meas, self.qvel, self.v_p = fns, t, meas, qvel, v_p

    def __call__(self, j: int):
        if self.v_p is None:
            return self.fns[j](self.t, *self.meas[j])
        a = self.v_p[j]
        speed = math.hypot(self.qvel[a], self.qvel[a + 1])
        return self.fns[j](self.t, *self.meas[j], opponent_speed=speed)
