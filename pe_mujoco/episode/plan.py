"""What one MuJoCo episode is, decided once from a scenario and a seed: :class:`EpisodePlan`.

Every runner of a MuJoCo episode (the serial kernel pe_mujoco.mujoco_sim, the batched kernel
pe_mujoco.batch_mujoco, the composer task pe_mujoco.tasks) builds its plan with
:func:`build_plan` and reads every decision from it:

* the capture radius in effect (pe_mujoco.config.capture_radius: the MuJoCo floor applied
  once) and the breach level rho_min (evasion);
* the control period (s), the physics sub-steps per control step and the number of control
  samples: sample k is at t_k = k * control_dt, k = 0 .. last_step, last_step =
  floor(t_final / control_dt) (a 20 s limit at 100 Hz is 2000 control steps);
* the agent's law and the opponent's strategy, with their plain-float forms where they exist,
  and the opponent's commands on the whole control grid when they depend on time only;
* the seeded measurement noise on (x_p, y_p, yaw_p, x_e, y_e, yaw_e) for every sample,
  ``np.random.default_rng(seed)`` of the episode, independent of any batch it runs in;
* the actuation latency (control steps) and whether the agent's law gets the opponent's
  measured planar speed;
* the start state: both robots at their scenario poses, upright, rolling at their t = 0
  commands (or at rest), wheels at the rolling speeds, servos at those set points;
  :func:`write_start` writes it into one MjData's arrays or a batch's (rows), and
  :meth:`EpisodePlan.start` resets one MjData to it and runs ``mj_forward``.

Units SI (m, s, rad, m/s, rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from pe_mujoco import constants as C
from pe_mujoco.config import MujocoConfig, capture_radius, effective_scenario, mujoco_config
from pe_mujoco.registry import OPPONENTS


@dataclass
class EpisodePlan:
    """One episode's decisions (see the module docstring); build with :func:`build_plan`.

    Attributes:
        scenario: the scenario with the capture radius in effect.
        config: its MujocoConfig.
        seed: the episode's seed (noise; seeded strategies take the scenario's own seed).
        capture_radius: capture when rho <= this (m).
        breach_level: evasion's rho_min (m); -1 when there is none (never reached).
        control_dt: control period (s); nsub: physics steps per control step.
        last_step: index of the last control sample (the time limit).
        stop_on_contact: chassis contact ends the run (stop_on_contact and not pass-through).
        agent, opponent: the law and the strategy objects.
        agent_command, opponent_command: their plain-float ``command`` (``command_scalar``
            where it exists).
        open_loop: (last_step + 1, 2) opponent (v, omega) on the control grid, or None.
        noise: (last_step + 1, 6) measurement noise (m, m, rad, m, m, rad), or None.
        start_commands: {role: (v0 m/s, omega0 rad/s)} the robots start rolling at.
    """

    scenario: Any
    config: MujocoConfig
    seed: int
    timestep: float
    capture_radius: float
    breach_level: float
    control_dt: float
    nsub: int
    last_step: int
    stop_on_contact: bool
    agent: Any
    opponent: Any
    agent_command: Any
    opponent_command: Any
    open_loop: np.ndarray | None
    noise: np.ndarray | None
    start_commands: dict[str, tuple[float, float]] = field(default_factory=dict)

    # --- roles
    @property
    def role(self) -> str:
        return self.scenario.role

    @property
    def is_pursuit(self) -> bool:
        return self.scenario.role == "pursuit"

    @property
    def agent_role(self) -> str:
        return C.PURSUER if self.is_pursuit else C.EVADER

    @property
    def opponent_role(self) -> str:
        return C.EVADER if self.is_pursuit else C.PURSUER

    @property
    def n_samples(self) -> int:
        return self.last_step + 1

    @property
    def latency_steps(self) -> int:
        return self.config.latency_steps

    @property
    def measured_opponent_speed(self) -> bool:
        return self.config.measured_opponent_speed

    def time(self, k: int) -> float:
        """Time (s) of control sample k."""
        return k * self.control_dt

    def opponent_at(self, k: int, rho: float, delta: float, gamma: float) -> tuple[float, float]:
        """The opponent's (v, omega) at sample k on the measured errors (the table if any)."""
        if self.open_loop is not None:
            v, w = self.open_loop[k]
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

    # --- the start state
    def start(self, sp, layers: dict | None = None) -> None:
        """Reset ``sp`` (a pe_mujoco.physics.ScenePhysics) to the start state, reset the
        wheel layers ({role: WheelLayer}) to the start commands, then ``mj_forward``."""
        mujoco.mj_resetData(sp.model, sp.data)
        write_start(sp.data.qpos, sp.data.qvel, sp.data.ctrl, sp.robots, [self])
        for role, layer in (layers or {}).items():
            layer.reset(*self.start_commands[role])
        mujoco.mj_forward(sp.model, sp.data)


def build_plan(
    scenario, config: MujocoConfig | None = None, seed: int = 0, timestep: float = C.TIMESTEP_S
) -> EpisodePlan:
    """The plan of ``scenario`` (its ``mujoco`` options unless ``config`` is given) and seed."""
    cfg = mujoco_config(scenario) if config is None else config
    sc = effective_scenario(scenario, cfg)
    nsub = cfg.substeps(timestep)
    dt_c = nsub * timestep
    last = int(math.floor(sc.t_final / dt_c + 1e-9))
    agent, opponent = sc.make_agent(), sc.make_opponent()
    rho0, d0, g0 = sc.initial_errors
    cmds = {
        C.PURSUER: agent.command(0.0, rho0, d0, g0),
        C.EVADER: opponent.command(0.0, rho0, d0, g0),
    }
    if sc.role == "evasion":
        cmds = {C.PURSUER: cmds[C.EVADER], C.EVADER: cmds[C.PURSUER]}
    start = {
        r: ((float(v), float(w)) if cfg.start_at_speed else (0.0, 0.0))
        for r, (v, w) in cmds.items()
    }
    return EpisodePlan(
        scenario=sc,
        config=cfg,
        seed=int(seed),
        timestep=float(timestep),
        capture_radius=capture_radius(sc, cfg),
        breach_level=(
            float(sc.rho_min) if (sc.role == "evasion" and sc.rho_min is not None) else -1.0
        ),
        control_dt=dt_c,
        nsub=nsub,
        last_step=last,
        stop_on_contact=cfg.stop_on_contact and not cfg.pass_through,
        agent=agent,
        opponent=opponent,
        # Plain-float versions of the laws where they exist (numpy scalars cost ~5 us a call).
        agent_command=getattr(agent, "command_scalar", agent.command),
        opponent_command=getattr(opponent, "command_scalar", opponent.command),
        open_loop=_open_loop(sc, opponent, cfg, last + 1, dt_c),
        noise=_noise(cfg, int(seed), last + 1),
        start_commands=start,
    )


def _open_loop(sc, opponent, cfg: MujocoConfig, n: int, dt_c: float) -> np.ndarray | None:
    """Opponent commands (v, omega) on the control grid for a time-only strategy, else None.

    Evaluated once, vectorised, by the strategy itself (numpy over the whole grid costs less
    than a tenth of a millisecond); its wheel layer still runs in the loop.
    """
    if not OPPONENTS[sc.opponent.kind].time_only or cfg.measured_opponent_speed:
        return None
    t = np.arange(n) * dt_c
    zeros = np.zeros(n)
    v, w = opponent.command(t, zeros + 1.0, zeros, zeros)
    v = np.broadcast_to(np.asarray(v, dtype=float), t.shape)
    w = np.broadcast_to(np.asarray(w, dtype=float), t.shape)
    return np.stack([v, w], axis=1)


def _noise(cfg: MujocoConfig, seed: int, n: int) -> np.ndarray | None:
    """Gaussian noise (n, 6) on (x_p, y_p, yaw_p, x_e, y_e, yaw_e), or None when off."""
    if not (cfg.pose_noise_m > 0 or cfg.heading_noise_rad > 0):
        return None
    std = np.tile([cfg.pose_noise_m, cfg.pose_noise_m, cfg.heading_noise_rad], 2)
    return np.random.default_rng(seed).normal(size=(n, 6)) * std


def write_start(qpos, qvel, ctrl, robots: dict, plans: list[EpisodePlan]) -> None:
    """Write the plans' start states into MuJoCo state arrays.

    ``qpos``, ``qvel``, ``ctrl`` are one MjData's arrays (one plan) or a batch's (one row per
    plan); ``robots`` is ScenePhysics.robots (cached addresses). Each robot: pose at the
    settled axle height, upright, body velocity (v0, omega0), wheels at the rolling speeds
    (v0 -+ omega0 b/2) / r with the calibrated rolling radius, servos at those set points.
    """
    for role, rob in robots.items():
        pose = np.array([getattr(p.scenario, role).as_tuple() for p in plans])
        v0 = np.array([p.start_commands[role][0] for p in plans])
        w0 = np.array([p.start_commands[role][1] for p in plans])
        if qpos.ndim == 1:  # one MjData: scalars
            pose, v0, w0 = pose[0], v0[0], w0[0]
        x, y, yaw = pose[..., 0], pose[..., 1], pose[..., 2]
        a, dv = rob.qpos, rob.qvel
        qpos[..., a] = x
        qpos[..., a + 1] = y
        qpos[..., a + 2] = C.SETTLED_AXLE_HEIGHT_M
        qpos[..., a + 3] = np.cos(yaw / 2)
        qpos[..., a + 4] = 0.0
        qpos[..., a + 5] = 0.0
        qpos[..., a + 6] = np.sin(yaw / 2)
        qvel[..., dv] = v0 * np.cos(yaw)
        qvel[..., dv + 1] = v0 * np.sin(yaw)
        qvel[..., dv + 2 : dv + 5] = 0.0
        qvel[..., dv + 5] = w0
        half = 0.5 * C.TRACK_M * w0
        wl, wr = (v0 - half) / C.ROLLING_RADIUS_M, (v0 + half) / C.ROLLING_RADIUS_M
        qvel[..., rob.wheel_qvel[0]] = wl
        qvel[..., rob.wheel_qvel[1]] = wr
        qpos[..., rob.wheel_qpos[0]] = 0.0
        qpos[..., rob.wheel_qpos[1]] = 0.0
        ctrl[..., rob.actuators[0]] = wl
        ctrl[..., rob.actuators[1]] = wr
