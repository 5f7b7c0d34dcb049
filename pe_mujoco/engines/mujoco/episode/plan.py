"""What one MuJoCo episode is, decided once from a scenario and a seed: :class:`EpisodePlan`.

Every runner of a MuJoCo episode (the serial kernel pe_mujoco.engines.mujoco.serial, the batched
kernel
pe_mujoco.engines.mujoco.batch, the composer task pe_mujoco.engines.mujoco.tasks) builds its plan
with
:func:`build_plan` and reads every decision from it:

* the capture radius in effect (pe_mujoco.spec.config.capture_radius: the MuJoCo floor applied
  once) and the breach level rho_min (evasion);
* the control period (s), the physics sub-steps per control step and the number of control
  samples: sample k is at t_k = k * control_dt, k = 0 .. last_step, last_step =
  floor(t_final / control_dt) (a 20 s limit at 100 Hz is 2000 control steps);
* the agent's law and the opponent's strategy, with their plain-float forms where they exist,
  and the opponent's commands on the control grid when they depend on time only
  (:meth:`EpisodePlan.opponent_block`);
* the seeded measurement noise on (x_p, y_p, yaw_p, x_e, y_e, yaw_e) for every sample,
  ``np.random.default_rng(seed)`` of the episode, independent of any batch it runs in
  (:meth:`EpisodePlan.noise_block`);
* the actuation latency (control steps) and whether the agent's law gets the opponent's
  measured planar speed;
* the start state: every robot at its scenario pose (a team's pursuers at
  ``Scenario.pursuer_poses()``), upright, rolling at its t = 0 command (the evader's through
  the team's threat rule) or at rest, wheels at the rolling speeds, servos at those set
  points;
  :func:`write_start` writes it into one MjData's arrays or a batch's (rows), and
  :meth:`EpisodePlan.start` resets one MjData to it and runs ``mj_forward``.

Nothing in a plan is sized to t_final: the opponent table and the noise are generated in
blocks of steps on request (:data:`PLAN_BLOCK` rows at a time for :meth:`EpisodePlan.noise_row`
and :meth:`EpisodePlan.opponent_at`), the same numbers as one draw over the whole grid (the
generator is sequential: rows k0..k1 of ``rng.normal(size=(n, 6))`` are the draws after the
first k0 rows), so a t_final of 1e7 s costs nothing before the run. ``open_loop`` and
``noise`` still give the whole grid at once, computed on each access, for short episodes.

Units SI (m, s, rad, m/s, rad/s).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from pe_mujoco.engines.mujoco.episode.rules import CONTACT_MARGIN_M
from pe_mujoco.engines.mujoco.episode.threat import evader_command
from pe_mujoco.engines.mujoco.physics import planar_start
from pe_mujoco.engines.mujoco.wheel_layer import steady_command, wheel_layer_config
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.config import MujocoConfig, capture_radius, effective_scenario, mujoco_config
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.registry import OPPONENTS


class EpisodePlan:
    """One episode's decisions (see the module docstring), from ``scenario`` (its ``mujoco``
    options unless ``config`` is given), ``seed`` and the physics ``timestep`` (s).

    Attributes: scenario (the capture radius in effect), config, seed, timestep;
    capture_radius and breach_level (m; breach_level -1 when there is none); control_dt (s),
    nsub (physics steps per control step), last_step, n_samples; role, is_pursuit,
    agent_role, opponent_role; stop_on_contact (and not pass-through), contact_range (m: below
    it a chassis contact is looked for), latency_steps,
    measured_opponent_speed; agent and opponent (the law and strategy objects),
    agent_command and opponent_command (their ``command_scalar`` where it exists);
    has_open_loop and has_noise (bools), open_loop ((n_samples, 2) opponent (v, omega) or
    None) and noise ((n_samples, 6) or None) on the whole grid, computed on each access (use
    :meth:`opponent_block` / :meth:`noise_block` for a block of steps); start_commands
    ({name: (v0 m/s, omega0 rad/s)}). A team (issue 21) adds n_pursuers, pairs (each
    pursuer's one-on-one Scenario), robot_names and pursuer_names (attachment names, scene
    order), evader_rule and hysteresis, agents / opponents and agent_commands /
    opponent_commands per pair (pair 0's are agent and opponent), open_loop_pairs,
    noise_width (3 (N + 1)) and teammate_range (m, None without chassis contact); a team
    whose pursuers start with overlapping chassis is refused (:func:`check_start_overlap`).
    """

    def __init__(
        self, scenario, config: MujocoConfig | None = None, seed: int = 0,
        timestep: float = C.TIMESTEP_S,
    ) -> None:  # fmt: skip
        cfg = self.config = mujoco_config(scenario) if config is None else config
        sc = self.scenario = effective_scenario(scenario, cfg)
        self.seed, self.timestep = int(seed), float(timestep)
        self.capture_radius = capture_radius(sc, cfg)
        evasion = sc.role == "evasion" and sc.rho_min is not None
        self.breach_level = float(sc.rho_min) if evasion else -1.0
        self.nsub = cfg.substeps(timestep)
        self.control_dt = dt_c = self.nsub * self.timestep
        self.last_step = int(math.floor(sc.t_final / dt_c + 1e-9))
        self.n_samples = self.last_step + 1
        self.role, self.is_pursuit = sc.role, sc.role == "pursuit"
        self.agent_role = C.PURSUER if self.is_pursuit else C.EVADER
        self.opponent_role = C.EVADER if self.is_pursuit else C.PURSUER
        self.stop_on_contact = cfg.stop_on_contact and not cfg.pass_through
        self.contact_range = cfg.robot_spec.contact_distance_m + CONTACT_MARGIN_M  # m
        self.latency_steps = cfg.latency_steps
        self.measured_opponent_speed = cfg.measured_opponent_speed
        self.agent, self.opponent = agent, opponent = sc.make_agent(), sc.make_opponent()
        # Plain-float versions of the laws where they exist (numpy scalars cost ~5 us a call).
        self.agent_command = getattr(agent, "command_scalar", agent.command)
        self.opponent_command = getattr(opponent, "command_scalar", opponent.command)
        # --- a team (issue 21): pair i is pursuer i against the evader (Scenario.pair)
        self.n_pursuers = n = sc.n_pursuers
        self.pairs = sc.pairs()
        #: attachment names in scene order (qpos, ctrl): pursuer, evader, pursuer2 ..
        self.robot_names = C.scene_robots(n)
        self.pursuer_names = tuple(C.pursuer_name(i) for i in range(n))
        self.evader_rule, self.hysteresis = sc.team.evader_rule, float(sc.team.hysteresis)
        #: pair i's agent law and opponent strategy (pair 0's are ``agent``, ``opponent``):
        #: in pursuit pursuer i's law and the evader's strategy against it; in evasion the
        #: evader's law against pursuer i and pursuer i's strategy
        self.agents = [agent] + [p.make_agent() for p in self.pairs[1:]]
        self.opponents = [opponent] + [p.make_opponent() for p in self.pairs[1:]]
        self.agent_commands = [getattr(a, "command_scalar", a.command) for a in self.agents]
        self.opponent_commands = [getattr(o, "command_scalar", o.command) for o in self.opponents]
        errors0 = [p.initial_errors for p in self.pairs]
        # At speed: the command the wheel layer realises (saturated by its policy at the
        # wheel speed limit), never a raw command beyond the robot's envelope.
        wl_cfg = wheel_layer_config(cfg)
        laws = self.agents if not self.is_pursuit else self.opponents  # the evader's
        team = self.opponents if not self.is_pursuit else self.agents  # the pursuers'
        v, w, _ = evader_command(
            self.evader_rule, self.hysteresis,
            lambda i: laws[i].command(0.0, *errors0[i]), [e[0] for e in errors0], None,
        )  # fmt: skip
        cmds = {C.EVADER: (v, w)}
        for i, name in enumerate(self.pursuer_names):
            cmds[name] = team[i].command(0.0, *errors0[i])
        if n == 1:  # the one-on-one order: agent, then opponent
            cmds = {r: cmds[r] for r in (self.agent_role, self.opponent_role)}
        self.start_commands = {
            r: (steady_command(wl_cfg, float(v), float(w)) if cfg.start_at_speed else (0.0, 0.0))
            for r, (v, w) in cmds.items()
        }
        #: per pair: the opponent's strategy depends on time only (its commands are a table)
        self.open_loop_pairs = [
            bool(OPPONENTS[p.opponent.kind].time_only and not cfg.measured_opponent_speed)
            for p in self.pairs
        ]
        self.has_open_loop = self.open_loop_pairs[0]
        self.has_noise = bool(cfg.pose_noise_m > 0 or cfg.heading_noise_rad > 0)
        #: noise on (x, y, yaw) of every robot in scene order: (x_p, y_p, yaw_p, x_e, y_e,
        #: yaw_e) one-on-one, then pursuer2 .. pursuerN's
        self.noise_width = 3 * (n + 1)
        self._std = np.tile([cfg.pose_noise_m, cfg.pose_noise_m, cfg.heading_noise_rad], n + 1)
        self.teammate_range = None if cfg.pass_through or n == 1 else (
            self.contact_range + 2.0 * cfg.wheel_speed_limit_rad_s
            * cfg.robot_spec.wheel_radius_m * self.control_dt
        )  # fmt: skip
        if n > 1 and not cfg.pass_through:
            check_start_overlap(self.start_poses(), cfg.robot_spec)
        self._rng = None  # the noise generator, at row self._rng_row
        self._rng_row = 0
        self._noise_cache = self._opp_cache = (0, None)  # (first row, block) of *_row

    def start_pose(self, name: str) -> tuple[float, float, float]:
        """Start pose (x m, y m, yaw rad) of the robot attached as ``name``."""
        if name == C.EVADER:
            return self.scenario.evader.as_tuple()
        if self.n_pursuers == 1:
            return self.scenario.pursuer.as_tuple()
        return self.scenario.pursuer_poses()[self.pursuer_names.index(name)].as_tuple()

    def start_poses(self) -> dict[str, tuple[float, float, float]]:
        """{name: start pose} of every robot, scene order."""
        return {name: self.start_pose(name) for name in self.robot_names}

    @property
    def open_loop(self) -> np.ndarray | None:
        """The opponent's (v, omega) on the whole control grid, (n_samples, 2), or None when
        its strategy reads the errors (computed on each access: short episodes only)."""
        return self.opponent_block(0, self.n_samples)

    @property
    def noise(self) -> np.ndarray | None:
        """The measurement noise of every sample, (n_samples, 6), or None without noise
        (computed on each access: short episodes only)."""
        return self.noise_block(0, self.n_samples)

    def opponent_block(self, k0: int, k1: int, i: int = 0) -> np.ndarray | None:
        """The time-only opponent's (v m/s, omega rad/s) of pair i at samples k0 .. k1 - 1
        (clipped to the grid), (rows, 2), evaluated by the strategy itself on t = k *
        control_dt (numpy over the block, under a tenth of a millisecond per thousand rows);
        None when the opponent reads the errors."""
        if not self.open_loop_pairs[i]:
            return None
        k1 = min(int(k1), self.n_samples)
        m = max(0, k1 - int(k0))
        t = np.arange(k0, k0 + m) * self.control_dt
        v, w = self.opponents[i].command(t, np.ones(m), np.zeros(m), np.zeros(m))
        return np.stack(np.broadcast_arrays(v, w, t)[:2], axis=1).astype(float)

    def noise_block(self, k0: int, k1: int) -> np.ndarray | None:
        """The seeded noise on (x_p, y_p, yaw_p, x_e, y_e, yaw_e) (m, rad) at samples
        k0 .. k1 - 1 (clipped to the grid), (rows, 6), or None without noise; a team's rows
        continue with pursuer2 .. pursuerN's (x, y, yaw) (rows, 3 (N + 1)). Sequential
        blocks continue one generator; a block before the last one restarts it from the
        seed and skips ahead, so any block equals those rows of one draw over the grid."""
        if not self.has_noise:
            return None
        k0, k1 = int(k0), min(int(k1), self.n_samples)
        if self._rng is None or k0 < self._rng_row:
            self._rng, self._rng_row = np.random.default_rng(self.seed), 0
        while self._rng_row < k0:  # skip ahead in bounded blocks
            skip = min(k0 - self._rng_row, PLAN_BLOCK * 16)
            self._rng.normal(size=(skip, self.noise_width))
            self._rng_row += skip
        m = max(0, k1 - k0)
        z = self._rng.normal(size=(m, self.noise_width)) * self._std
        self._rng_row += m
        return z

    def noise_row(self, k: int) -> np.ndarray | None:
        """The noise of sample k, (6,), or None (from a cached block of PLAN_BLOCK rows)."""
        if not self.has_noise:
            return None
        k0, block = self._noise_cache
        if block is None or not k0 <= k < k0 + len(block):
            block = self.noise_block(k, k + PLAN_BLOCK)
            self._noise_cache = (k0 := k, block)
        return block[k - k0]

    def time(self, k: int) -> float:
        """Time (s) of control sample k."""
        return k * self.control_dt

    def opponent_at(self, k: int, rho: float, delta: float, gamma: float) -> tuple[float, float]:
        """The opponent's (v, omega) at sample k on the measured errors (the table if any)."""
        if self.has_open_loop:
            k0, block = self._opp_cache
            if block is None or not k0 <= k < k0 + len(block):
                block = self.opponent_block(k, k + PLAN_BLOCK)
                self._opp_cache = (k0 := k, block)
            v, w = block[k - k0]
            return float(v), float(w)
        return self.opponent_command(self.time(k), rho, delta, gamma)

    def agent_at(self, k, rho, delta, gamma, opponent_speed=None) -> tuple[float, float]:
        """The agent's law at sample k on the measured errors (with the opponent's measured
        planar speed, m/s, when ``mujoco.measured_opponent_speed``)."""
        if self.measured_opponent_speed:
            return self.agent_command(
                self.time(k), rho, delta, gamma, opponent_speed=opponent_speed
            )
        return self.agent_command(self.time(k), rho, delta, gamma)

    def start(self, sp, layers: dict | None = None) -> None:
        """Reset ``sp`` (a pe_mujoco.engines.mujoco.physics.ScenePhysics) to the start state, reset
        the
        wheel layers ({role: WheelLayer}) to the start commands, then ``mj_forward``."""
        mujoco.mj_resetData(sp.model, sp.data)
        write_start(sp.data.qpos, sp.data.qvel, sp.data.ctrl, sp.robots, [self])
        for role, layer in (layers or {}).items():
            layer.reset(*self.start_commands[role])
        mujoco.mj_forward(sp.model, sp.data)


#: Rows of the opponent table and the noise generated at a time (100 s at 100 Hz, 48 kB of
#: noise), by the serial kernel and by :meth:`EpisodePlan.noise_row` / ``opponent_at``.
PLAN_BLOCK = 10_000

#: The plan of a scenario and seed: ``build_plan(scenario, config=None, seed=0, timestep)``.
build_plan = EpisodePlan


def write_start(qpos, qvel, ctrl, robots: dict, plans: list[EpisodePlan]) -> None:
    """Write the plans' start states into MuJoCo state arrays.

    ``qpos``, ``qvel``, ``ctrl`` are one MjData's arrays (one plan) or a batch's (one row per
    plan); ``robots`` is ScenePhysics.robots (cached addresses). Each robot gets
    :func:`pe_mujoco.engines.mujoco.physics.planar_start`: pose upright at the ride height,
    suspension at its
    static equilibrium, wheels at the rolling speeds of (v0, omega0) brought within the
    wheel-speed limit by the plan's saturation policy (no braking jolt at t = 0), the body at
    the speed those wheels roll it, servos at those set points.
    """
    rows = [()] if qpos.ndim == 1 else [(i,) for i in range(len(plans))]
    for name, rob in robots.items():
        for row, p in zip(rows, plans, strict=True):
            v0, w0 = p.start_commands[name]
            qp, qv, (wl, wr) = planar_start(
                p.start_pose(name), v0, w0,
                w_max=p.config.wheel_speed_limit_rad_s, policy=p.config.saturation_policy,
                robot=p.config.robot_spec,
            )  # fmt: skip
            q, v, c = qpos[row], qvel[row], ctrl[row]
            q[rob.qpos : rob.qpos + 7] = qp
            v[rob.qvel : rob.qvel + 6] = qv
            q[rob.suspension_qpos] = 0.0
            v[rob.suspension_qvel] = 0.0
            q[rob.wheel_qpos] = 0.0
            v[rob.wheel_qvel] = (wl, wr)
            c[rob.actuators] = (wl, wr)


def chassis_overlap(a, b, half_extents) -> bool:
    """True when the chassis footprints (rectangles of half sizes ``half_extents`` (hx, hy)
    m, centred on the axle midpoints) of two robots at poses ``a`` and ``b`` (x m, y m, yaw
    rad) overlap: no separating axis among the four edge normals."""
    hx, hy = half_extents[0], half_extents[1]
    dx, dy = b[0] - a[0], b[1] - a[1]
    axes = [(math.cos(p[2]), math.sin(p[2])) for p in (a, b)]
    axes += [(-s, c) for c, s in axes]
    for ux, uy in axes:
        ra = sum(abs(h * (ux * c + uy * s)) for h, (c, s) in
                 ((hx, axes[0]), (hy, axes[2])))  # fmt: skip
        rb = sum(abs(h * (ux * c + uy * s)) for h, (c, s) in ((hx, axes[1]), (hy, axes[3])))
        if abs(dx * ux + dy * uy) > ra + rb:
            return False
    return True


def check_start_overlap(poses: dict, robot) -> None:
    """UserError (one line naming the two pursuers and their distance) when two pursuers of a
    team start with overlapping chassis (MuJoCo would push them apart at t = 0). A pursuer
    overlapping the evader is a chassis contact at sample 0, as one-on-one (rules.end_status).
    ``poses``: {name: (x, y, yaw)}; ``robot``: the RobotSpec."""
    names = [n for n in poses if n != C.EVADER]
    for j, b in enumerate(names):
        for a in names[:j]:
            if chassis_overlap(poses[a], poses[b], robot.chassis_half_extents_m):
                pa, pb = poses[a], poses[b]
                dist = math.hypot(pb[0] - pa[0], pb[1] - pa[1])
                ia, ib = names.index(a) + 1, j + 1
                raise UserError(
                    f"pursuers {ia} and {ib} start with overlapping chassis ({dist:.3g} m "
                    f"apart): allowed starts whose chassis footprints "
                    f"({2 * robot.chassis_half_extents_m[0]:.3g} x "
                    f"{2 * robot.chassis_half_extents_m[1]:.3g} m) do not overlap"
                )
