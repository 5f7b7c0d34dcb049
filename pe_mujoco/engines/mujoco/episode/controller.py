"""One episode's controller step, shared by the serial and the batched kernel.

At every control sample k the kernels sample the true poses and errors themselves (and run
the end checks of :mod:`pe_mujoco.engines.mujoco.episode.rules`); then :class:`Controller` does the
rest,
in this order, on Python floats:

1. the measured errors: the plan's seeded pose noise added to the sampled poses, through
   a second PolarTracker (or the true errors without noise);
2. the laws: the agent's (``command_scalar`` where it exists, with the opponent's measured
   speed if the plan says so) and the opponent's strategy, or its open-loop table;
3. the wheel layers (inverse kinematics, saturation, rate limits) of both robots;
4. the latency ring: the set points applied are those of ``latency_steps`` samples ago.

Both kernels calling this one step is what makes a batched episode's set points equal the
serial kernel's to the bit (numpy's vectorised atan2, tanh, hypot... differ from the math
module's by an ulp, and the half-global law's branches turn an ulp into another run).
"""

from __future__ import annotations

import math

from controllers.angles import PolarTracker
from pe_mujoco.engines.mujoco.episode.plan import PLAN_BLOCK


class Controller:
    """The controller of one episode, built from its plan.

    ``layers``: {role: WheelLayer}, already reset to the plan's start commands;
    ``start_set_points``: (agent left, right, opponent left, right) wheel set points (rad/s)
    at the start, which fill the latency ring; ``opponent_qvel``: index of the opponent's
    planar velocity in qvel (for the measured opponent speed). :attr:`polar` tracks the true
    errors (the kernels call it on the sampled poses). The noise and the opponent's table
    are drawn from the plan :data:`PLAN_BLOCK` samples at a time, for consecutive k.
    """

    __slots__ = (
        "plan", "polar", "polar_meas", "agent", "opponent", "measured", "layer_a", "layer_o",
        "fifo", "lat", "depth", "o_v", "kb", "noise", "table",
    )  # fmt: skip

    def __init__(self, plan, layers: dict, start_set_points: tuple, opponent_qvel: int) -> None:
        self.plan = plan
        self.polar = PolarTracker().update
        self.polar_meas = PolarTracker().update if plan.has_noise else None
        self.agent, self.opponent = plan.agent_command, plan.opponent_command
        self.measured = plan.measured_opponent_speed
        self.layer_a, self.layer_o = layers[plan.agent_role], layers[plan.opponent_role]
        self.lat = plan.latency_steps
        self.depth = self.lat + 1
        self.fifo = [tuple(start_set_points)] * self.depth
        self.o_v = int(opponent_qvel)
        self.kb = 0
        self._draw(0)

    def _draw(self, k0: int) -> None:
        plan = self.plan
        self.kb = k0
        k1 = k0 + PLAN_BLOCK
        self.noise = plan.noise_block(k0, k1).tolist() if plan.has_noise else None
        self.table = plan.opponent_block(k0, k1).tolist() if plan.has_open_loop else None

    def commands(self, k, t, xp, yp, thp, xe, ye, the, rho, delta, gamma, qvel):
        """(v_a m/s, omega_a rad/s, v_o, omega_o): the agent's and the opponent's commands at
        control sample k (time t, s) from the sampled poses (m, rad) and true errors; ``qvel``
        is indexed for the opponent's measured speed (only where the plan measures it)."""
        i = k - self.kb
        if i == PLAN_BLOCK:
            self._draw(k)
            i = 0
        if self.noise is not None:
            z = self.noise[i]
            rho_m, delta_m, gamma_m = self.polar_meas(
                xp + z[0], yp + z[1], thp + z[2], xe + z[3], ye + z[4], the + z[5]
            )
        else:
            rho_m, delta_m, gamma_m = rho, delta, gamma
        if self.measured:
            o_v = self.o_v
            speed = math.hypot(qvel[o_v], qvel[o_v + 1])
            va, wa = self.agent(t, rho_m, delta_m, gamma_m, opponent_speed=speed)
        else:
            va, wa = self.agent(t, rho_m, delta_m, gamma_m)
        if self.table is None:
            vo, wo = self.opponent(t, rho_m, delta_m, gamma_m)
        else:
            vo, wo = self.table[i]
        return va, wa, vo, wo

    def set_points(self, k, va, wa, vo, wo):
        """(agent left, right, opponent left, right) wheel set points (rad/s) to hold over
        the next interval, after the wheel layers and the latency ring, and whether the
        agent's and the opponent's layer saturated: (wl_a, wr_a, wl_o, wr_o, sat_a, sat_o)."""
        ca = self.layer_a(va, wa)  # plain floats already (command_scalar, the table)
        co = self.layer_o(vo, wo)
        out = (ca.w_left, ca.w_right, co.w_left, co.w_right)
        if self.lat:
            self.fifo[k % self.depth] = out
            out = self.fifo[(k - self.lat) % self.depth]
        return (*out, ca.saturated, co.saturated)
