"""dm_control composer tasks: pursuit (agent = pursuer) and evasion (agent = evader).

A third user of the episode definition (pe_mujoco.engines.mujoco.episode): the plan (start state,
control
grid, capture radius, seeded noise, latency, opponent table) and the end rules of the serial
kernel, so ``law_policy`` in an Environment reproduces ``simulate_mujoco`` step for step.

Action: the agent's (v m/s, omega rad/s) at the control rate, through its wheel layer and the
latency FIFO; wrong shape, not finite or outside the spec raises
:class:`pe_mujoco.spec.errors.ActionError`. The spec is what the wheels reach alone (0 <= v <=
r w_max, |omega| <= 2 r w_max / b; with r w_max raised to the opponent's speed where the robot
is slower than its opponent) widened by :data:`ACTION_MARGIN`: the laws' commands near capture
exceed the wheels' reach and the wheel layer saturates them, as in every runner.

Observables (float64, SI; poses and errors *measured*, i.e. with the [mujoco] pose noise):
``polar_errors`` (rho, delta, gamma; unwrapped, eq. (2)), ``pursuer_pose``, ``evader_pose``
(x, y, yaw), ``pursuer_velocity_body``, ``evader_velocity_body`` (forward, lateral, yaw
rate), ``opponent_speed`` (planar, for measured_opponent_speed), ``time`` (k * control period).

A team (N > 1 pursuers, issue 21) is :class:`TeamTask`: N + 1 agents with one action spec
each, as dm_control's soccer.

Reward per control step: pursuit, the closing speed -d rho/dt (m/s) plus CAPTURE_BONUS on
capture; evasion, rho - rho_min (m) plus BREACH_PENALTY when it ends before the time limit.
Termination: the episode rules on the true state; the time limit after the plan's last
control step, with discount 1.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable
from dm_env import specs

from controllers.angles import PolarTracker
from pe_mujoco.engines.mujoco.episode import rules
from pe_mujoco.engines.mujoco.episode.controller import Controller
from pe_mujoco.engines.mujoco.episode.plan import build_plan
from pe_mujoco.engines.mujoco.episode.scene import scene_for
from pe_mujoco.engines.mujoco.episode.teammates import TeammateContacts
from pe_mujoco.engines.mujoco.physics import ScenePhysics
from pe_mujoco.engines.mujoco.tyre import TyreHook
from pe_mujoco.engines.mujoco.wheel_layer import WheelLayer, wheel_layer_config
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.config import MujocoConfig
from pe_mujoco.spec.errors import ActionError
from pe_mujoco.spec.scenarios import get_scenario

#: Reward added on capture (pursuit), dimensionless.
CAPTURE_BONUS = 100.0
#: Reward added on a safety breach or capture (evasion), dimensionless.
BREACH_PENALTY = -100.0
#: The action spec's bounds as a multiple of what the wheels reach alone (see above).
ACTION_MARGIN = 10.0


def _tyre(previous: TyreHook | None, sp: ScenePhysics, plan) -> TyreHook:
    """The episode's tyre (pe_mujoco.engines.mujoco.tyre), as the kernels run it: the
    previous episode's restores the model's own friction rows first."""
    if previous is not None:
        previous.finish(0)
    tyre = TyreHook()
    tyre.attach(sp, plan.config.tyre_saturation_slip_m_s)
    return tyre


class _ScenarioTask(composer.Task):
    """What every task of a scenario exposes (the one-on-one tasks and :class:`TeamTask`): its
    arena, observables, scenario, MuJoCo options and episode plan."""

    @property
    def root_entity(self):
        return self._arena

    @property
    def task_observables(self):
        return self._task_observables

    @property
    def scenario(self):
        return self._scenario

    @property
    def config(self) -> MujocoConfig:
        return self._config

    @property
    def plan(self):
        return self._plan


class _PursuitEvasionTask(_ScenarioTask):
    """Common part of both tasks; ``agent_role`` is the robot the action drives."""

    agent_role: str = C.PURSUER

    def __init__(self, scenario, config: MujocoConfig | None = None, seed: int = 0) -> None:
        self._plan = plan = build_plan(scenario, config, seed)
        cfg = self._config = plan.config
        self._scenario = plan.scenario
        self._arena, self._robots = scene_for(cfg)
        self.set_timesteps(control_timestep=plan.control_dt, physics_timestep=plan.timestep)
        self.opponent_role = plan.opponent_role
        wl = wheel_layer_config(cfg)
        self._layers = {role: WheelLayer(wl) for role in C.ROLES}
        # the laws' commands scale with the opponent's speed, not with this robot's reach: a
        # robot slower than its opponent gets the spec of one that can match it
        v_scale = max(wl.radius * cfg.wheel_speed_limit_rad_s, self._scenario.opponent.speed)
        self._v_max = ACTION_MARGIN * v_scale
        self._omega_max = ACTION_MARGIN * 2.0 * v_scale / wl.track
        self._sp: ScenePhysics | None = None
        self._k = 0
        self._true = (0.0, 0.0, 0.0)
        self._meas = np.zeros(3)
        self._poses = {C.PURSUER: np.zeros(3), C.EVADER: np.zeros(3)}
        self._rho_prev = 0.0
        self._status: str | None = None
        self._needs_forward = False
        self._task_observables = {
            "polar_errors": observable.Generic(lambda physics: self._meas.copy()),
            "pursuer_pose": observable.Generic(lambda physics: self._poses[C.PURSUER].copy()),
            "evader_pose": observable.Generic(lambda physics: self._poses[C.EVADER].copy()),
            "pursuer_velocity_body": observable.Generic(
                lambda physics: np.array(self._scene(physics).velocity_body(C.PURSUER))
            ),
            "evader_velocity_body": observable.Generic(
                lambda physics: np.array(self._scene(physics).velocity_body(C.EVADER))
            ),
            "opponent_speed": observable.Generic(
                lambda physics: np.array([self._scene(physics).speed_world(self.opponent_role)])
            ),
            "time": observable.Generic(lambda physics: np.array([self._plan.time(self._k)])),
        }
        for obs in self._task_observables.values():
            obs.enabled = True

    # --- composer.Task interface
    def action_spec(self, physics):
        return specs.BoundedArray(
            shape=(2,),
            dtype=np.float64,
            minimum=np.array([0.0, -self._omega_max]),
            maximum=np.array([self._v_max, self._omega_max]),
            name="v_m_s,omega_rad_s",
        )

    def initialize_episode(self, physics, random_state):
        del random_state  # the plan's seed draws the noise; the start state is the scenario's
        sp = self._scene(physics)
        self._plan.start(sp, self._layers)
        self._tyre = _tyre(getattr(self, "_tyre", None), sp, self._plan)
        # dm_control's reset context ends with a forward pass with actuation disabled, which
        # leaves actuator_velocity at 0 while the wheels roll: redo it before the first step
        # (else the servos' first sub-step sees a full speed error, a torque kick).
        self._needs_forward = True
        d = sp.data
        self._fifo = [tuple(d.ctrl[self._ctrl_cols])] * (self._plan.latency_steps + 1)
        self._polar, self._polar_meas = PolarTracker(), PolarTracker()
        self._k = 0
        self._status = None
        self._measure()
        self._rho_prev = self._true[0]

    def before_step(self, physics, action, random_state):
        del random_state
        a = np.asarray(action, dtype=float)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ActionError(f"action {action!r}: expected 2 finite numbers (v m/s, omega rad/s)")
        if not (0.0 <= a[0] <= self._v_max and abs(a[1]) <= self._omega_max):
            raise ActionError(
                f"action (v, omega) = ({a[0]:g}, {a[1]:g}): allowed 0 <= v <= {self._v_max:g} "
                f"m/s, |omega| <= {self._omega_max:g} rad/s"
            )
        plan, sp, k = self._plan, self._sp, self._k
        if self._needs_forward:
            mujoco.mj_forward(sp.model, sp.data)
            self._needs_forward = False
        vo, wo = plan.opponent_at(k, *self._meas)
        ca = self._layers[self.agent_role](float(a[0]), float(a[1]))
        co = self._layers[self.opponent_role](vo, wo)
        lat = plan.latency_steps
        setpoints = (ca.w_left, ca.w_right, co.w_left, co.w_right)
        if lat:
            self._fifo[k % (lat + 1)] = setpoints
            setpoints = self._fifo[(k - lat) % (lat + 1)]
        ctrl = sp.data.ctrl
        for col, value in zip(self._ctrl_cols, setpoints, strict=True):
            ctrl[col] = value
        self._tyre.control_step(k, sp)

    def after_step(self, physics, random_state):
        del random_state
        self._rho_prev = self._true[0]
        self._k += 1
        self._measure()
        plan, sp, k = self._plan, self._sp, self._k
        d = sp.data
        bad = rules.diverged(
            math.isfinite(sum(self._true)), [d.warning[w].number for w in rules.DIVERGENCE_WARNINGS]
        )
        self._status, _ = rules.end_status(plan, k, [self._true[0]], bad, sp.robots_in_contact)

    def should_terminate_episode(self, physics):
        return self._status is not None

    def get_discount(self, physics):
        return 0.0 if self._status not in (None, rules.TIME_LIMIT) else 1.0

    # --- helpers
    @property
    def status(self) -> str | None:
        """None while running, else the rules' end status
        (pe_mujoco.engines.mujoco.episode.rules)."""
        return self._status

    @property
    def steps(self) -> int:
        """Control steps taken in this episode."""
        return self._k

    @property
    def true_polar_errors(self) -> tuple[float, float, float]:
        """(rho, delta, gamma) of the true poses (the rules' input), unwrapped."""
        return self._true

    def _scene(self, physics) -> ScenePhysics:
        """The ScenePhysics of ``physics`` (rebuilt when composer recompiled the model)."""
        sp = self._sp
        if sp is None or sp.model is not physics.model.ptr or sp.data is not physics.data.ptr:
            sp = self._sp = ScenePhysics(
                physics.model.ptr, physics.data.ptr, self._config.robot_spec
            )
            a, o = sp.robots[self.agent_role], sp.robots[self.opponent_role]
            self._ctrl_cols = [*a.actuators.tolist(), *o.actuators.tolist()]
        return sp

    def _measure(self):
        """True and measured (noisy) polar errors and poses at the current sample."""
        sp = self._sp
        p, e = sp.pose_world(C.PURSUER), sp.pose_world(C.EVADER)
        self._true = self._polar.update(*p, *e)
        noise = self._plan.noise_row(self._k)
        if noise is not None:
            z = noise.tolist()
            p = (p[0] + z[0], p[1] + z[1], p[2] + z[2])
            e = (e[0] + z[3], e[1] + z[4], e[2] + z[5])
            self._meas[:] = self._polar_meas.update(*p, *e)
        else:
            self._meas[:] = self._true
        self._poses[C.PURSUER][:] = p
        self._poses[C.EVADER][:] = e


class PursuitTask(_PursuitEvasionTask):
    """The agent is the pursuer; the evader runs the scenario's strategy."""

    agent_role = C.PURSUER

    def get_reward(self, physics):
        closing = (self._rho_prev - self._true[0]) / self.control_timestep
        captured, _ = rules.outcome(self._status, "pursuit")
        return float(closing + (CAPTURE_BONUS if captured else 0.0))


class EvasionTask(_PursuitEvasionTask):
    """The agent is the evader; the pursuer runs the scenario's strategy."""

    agent_role = C.EVADER

    def get_reward(self, physics):
        sep = self._true[0] - float(self._scenario.rho_min or 0.0)
        ended = self._status not in (None, rules.TIME_LIMIT)
        return float(sep + (BREACH_PENALTY if ended else 0.0))


class TeamTask(_ScenarioTask):
    """A team of N pursuers against one evader (issue 21): N + 1 agents, one action spec each,
    as dm_control's soccer (``action_spec`` is a list), in the order :attr:`agents`:
    pursuer 1 .. pursuer N, then the evader; ``step`` takes a list of N + 1 (v m/s, omega
    rad/s) actions, each through its robot's wheel layer and the latency FIFO (the spec of
    one robot as in the one-on-one task). The team's end rules (capture by any pursuer,
    a breach by any in evasion, rules.end_status); teammate chassis contacts are recorded
    after every physics step while two pursuers are near (:attr:`teammate_contacts`,
    pe_mujoco.engines.mujoco.episode.teammates), which needs the Environment built with
    ``legacy_step=False`` (mj_step per physics step, as the kernels; :func:`load` does).

    Observables (measured, as the one-on-one task's): ``polar_errors`` (N, 3), every
    robot's ``<name>_pose`` and ``<name>_velocity_body`` (names: pursuer, evader, pursuer2
    ..), ``time``. Rewards, one per agent (a list): pursuer i the closing speed of its pair
    -d rho_i/dt (m/s) plus CAPTURE_BONUS when the team captures; the evader its least range
    min_i rho_i less rho_min (m; rho_min 0 in pursuit) plus BREACH_PENALTY when the run ends
    before the time limit. :func:`law_policy` gives every agent the scenario's command (the
    serial kernel's controller: each pursuer's law or strategy, the evader's through the
    threat rule), so an Environment run reproduces ``simulate_mujoco`` step for step.
    """

    def __init__(self, scenario, config: MujocoConfig | None = None, seed: int = 0) -> None:
        self._plan = plan = build_plan(scenario, config, seed)
        cfg = self._config = plan.config
        self._scenario = plan.scenario
        self._n = n = plan.n_pursuers
        self._arena, self._robots = scene_for(cfg, n)
        self.set_timesteps(control_timestep=plan.control_dt, physics_timestep=plan.timestep)
        wl = wheel_layer_config(cfg)
        self._layers = {name: WheelLayer(wl) for name in plan.robot_names}
        v_scale = max(wl.radius * cfg.wheel_speed_limit_rad_s, self._scenario.opponent.speed)
        self._v_max = ACTION_MARGIN * v_scale
        self._omega_max = ACTION_MARGIN * 2.0 * v_scale / wl.track
        #: the agents, in the order of the action and reward lists
        self.agents = (*plan.pursuer_names, C.EVADER)
        self._order = [plan.robot_names.index(a) for a in self.agents]  # agent -> scene
        self._sp: ScenePhysics | None = None
        self._k = 0
        self._true: list = [(0.0, 0.0, 0.0)] * n
        self._meas = np.zeros((n, 3))
        self._poses = {name: np.zeros(3) for name in plan.robot_names}
        self._rho_prev = [0.0] * n
        self._status: str | None = None
        self._by: int | None = None
        self._near = False
        self._needs_forward = False
        obs = {
            "polar_errors": observable.Generic(lambda physics: self._meas.copy()),
            "time": observable.Generic(lambda physics: np.array([self._plan.time(self._k)])),
        }
        for name in plan.robot_names:
            obs[f"{name}_pose"] = observable.Generic(
                lambda physics, name=name: self._poses[name].copy()
            )
            obs[f"{name}_velocity_body"] = observable.Generic(
                lambda physics, name=name: np.array(self._scene(physics).velocity_body(name))
            )
        self._task_observables = obs
        for o in obs.values():
            o.enabled = True

    def action_spec(self, physics):
        return [
            specs.BoundedArray(
                shape=(2,),
                dtype=np.float64,
                minimum=np.array([0.0, -self._omega_max]),
                maximum=np.array([self._v_max, self._omega_max]),
                name=f"{a}/v_m_s,omega_rad_s",
            )  # fmt: skip
            for a in self.agents
        ]

    def get_reward_spec(self):
        return [specs.Array(shape=(), dtype=np.float64, name=f"{a}/reward") for a in self.agents]

    def initialize_episode(self, physics, random_state):
        del random_state  # the plan's seed draws the noise; the start state is the scenario's
        if getattr(physics, "legacy_step", False):
            raise ValueError("TeamTask needs composer.Environment(..., legacy_step=False): "
                             "teammate contact forces are read after each mj_step")  # fmt: skip
        sp = self._scene(physics)
        plan = self._plan
        plan.start(sp, self._layers)
        self._tyre = _tyre(getattr(self, "_tyre", None), sp, plan)
        self._needs_forward = True  # as the one-on-one task (its initialize_episode)
        start = tuple(float(c) for c in sp.data.ctrl)
        qvel = {name: sp.robots[name].qvel for name in plan.robot_names}
        self._ctl = Controller(plan, self._layers, start, qvel)
        self._polars = [PolarTracker().update for _ in range(self._n)]
        self._polars_meas = [PolarTracker().update for _ in range(self._n)]
        self._mates = TeammateContacts(plan, sp)
        self._k = 0
        self._status = self._by = None
        self._measure()
        self._rho_prev = [e[0] for e in self._true]

    def before_step(self, physics, action, random_state):
        del random_state
        if not isinstance(action, list | tuple) or len(action) != len(self.agents):
            raise ActionError(f"action: expected a list of {len(self.agents)} (v, omega) "
                              f"pairs, one per agent {self.agents}")  # fmt: skip
        cmds = [0.0] * (2 * len(self.agents))
        for agent, j, a in zip(self.agents, self._order, action, strict=True):
            a = np.asarray(a, dtype=float)
            if a.shape != (2,) or not np.all(np.isfinite(a)):
                raise ActionError(f"action of {agent} {a!r}: expected 2 finite numbers "
                                  "(v m/s, omega rad/s)")  # fmt: skip
            if not (0.0 <= a[0] <= self._v_max and abs(a[1]) <= self._omega_max):
                raise ActionError(
                    f"action of {agent} (v, omega) = ({a[0]:g}, {a[1]:g}): allowed 0 <= v <= "
                    f"{self._v_max:g} m/s, |omega| <= {self._omega_max:g} rad/s"
                )
            cmds[2 * j], cmds[2 * j + 1] = float(a[0]), float(a[1])
        sp = self._sp
        if self._needs_forward:
            mujoco.mj_forward(sp.model, sp.data)
            self._needs_forward = False
        out, _ = self._ctl.set_points(self._k, cmds)
        sp.data.ctrl[:] = out
        self._tyre.control_step(self._k, sp)
        q = sp.data.qpos
        self._near = self._mates.near([(q[r.qpos], q[r.qpos + 1]) for r in sp.pursuers])

    def after_substep(self, physics, random_state):
        del random_state
        if self._near:
            self._mates.read(self._sp.model, self._sp.data)

    def after_step(self, physics, random_state):
        del random_state
        self._rho_prev = [e[0] for e in self._true]
        self._k += 1
        self._measure()
        plan, sp, k = self._plan, self._sp, self._k
        d = sp.data
        finite = math.isfinite(sum(sum(e) for e in self._true))
        bad = rules.diverged(finite, [d.warning[w].number for w in rules.DIVERGENCE_WARNINGS])
        rhos = [e[0] for e in self._true]
        self._status, self._by = rules.end_status(plan, k, rhos, bad, sp.robots_in_contact)

    def should_terminate_episode(self, physics):
        return self._status is not None

    def get_discount(self, physics):
        return 0.0 if self._status not in (None, rules.TIME_LIMIT) else 1.0

    def get_reward(self, physics):
        captured, _ = rules.outcome(self._status, "pursuit")
        dt = self.control_timestep
        out = [(p - e[0]) / dt + (CAPTURE_BONUS if captured else 0.0)
               for p, e in zip(self._rho_prev, self._true, strict=True)]  # fmt: skip
        ended = self._status not in (None, rules.TIME_LIMIT)
        sep = min(e[0] for e in self._true) - float(self._scenario.rho_min or 0.0)
        out.append(sep + (BREACH_PENALTY if ended else 0.0))
        return [float(r) for r in out]

    # --- helpers
    @property
    def status(self) -> str | None:
        """None while running, else the rules' end status."""
        return self._status

    @property
    def ended_by(self) -> int | None:
        """The pursuer (0-based) whose pair ended the episode (rules.end_status), or None."""
        return self._by

    @property
    def steps(self) -> int:
        return self._k

    @property
    def true_polar_errors(self) -> list[tuple[float, float, float]]:
        """Every pair's (rho, delta, gamma) of the true poses (the rules' input), unwrapped."""
        return list(self._true)

    @property
    def teammate_contacts(self) -> list[dict]:
        """The teammate contacts so far (pe_mujoco.engines.mujoco.episode.teammates), those
        still going on included."""
        done = list(self._mates.events)
        done += [self._mates.record(key) for key in sorted(self._mates.open)]
        return sorted(done, key=lambda e: (e["t"], e["pair"]))

    def law_actions(self) -> list[np.ndarray]:
        """Every agent's (v, omega) of the scenario at the present sample (agent order): the
        serial kernel's controller on the measured errors. Call once per step."""
        sp = self._sp
        meas = [tuple(row) for row in self._meas.tolist()]
        flat = self._ctl.laws(self._k, self._plan.time(self._k), meas, sp.data.qvel)
        return [np.array([float(flat[2 * j]), float(flat[2 * j + 1])]) for j in self._order]

    def _scene(self, physics) -> ScenePhysics:
        sp = self._sp
        if sp is None or sp.model is not physics.model.ptr or sp.data is not physics.data.ptr:
            sp = self._sp = ScenePhysics(
                physics.model.ptr, physics.data.ptr, self._config.robot_spec
            )
        return sp

    def _measure(self):
        """Every pair's true and measured (noisy) errors and every robot's measured pose."""
        sp, plan = self._sp, self._plan
        poses = [sp.pose_world(name) for name in plan.robot_names]
        e = poses[1]
        pursuers = [poses[0], *poses[2:]]
        self._true = [pol(*p, *e) for pol, p in zip(self._polars, pursuers, strict=True)]
        noise = plan.noise_row(self._k)
        if noise is not None:
            z = noise.tolist()
            poses = [(p[0] + z[3 * r], p[1] + z[3 * r + 1], p[2] + z[3 * r + 2])
                     for r, p in enumerate(poses)]  # fmt: skip
            e = poses[1]
            pursuers = [poses[0], *poses[2:]]
            self._meas[:] = [pol(*p, *e) for pol, p in
                             zip(self._polars_meas, pursuers, strict=True)]  # fmt: skip
        else:
            self._meas[:] = self._true
        for name, p in zip(plan.robot_names, poses, strict=True):
            self._poses[name][:] = p


def make_task(scenario, config: MujocoConfig | None = None, seed: int = 0):
    """The task of the scenario's role; a team's (N > 1 pursuers): :class:`TeamTask`."""
    if scenario.n_pursuers > 1:
        return TeamTask(scenario, config, seed)
    cls = PursuitTask if scenario.role == "pursuit" else EvasionTask
    return cls(scenario, config, seed)


def load(name: str, overrides: dict | None = None, seed: int | None = 0, **kw):
    """A composer Environment for scenario ``name`` (built-in name or TOML path).

    Overrides are dotted keys (``{"mujoco.pass_through": True}``) or keyword arguments with
    ``__`` for the dot (``mujoco__pass_through=True``, ``capture_radius=0.1``). ``seed``
    draws the measurement noise (None: the scenario's seed) like ``simulate_mujoco``'s. The
    episode ends by the task's rules, the time limit included (the plan's last control step).
    """
    ov = dict(overrides or {})
    ov.update({k.replace("__", "."): v for k, v in kw.items()})
    scenario = get_scenario(name, ov or None)
    seed = scenario.seed if seed is None else int(seed)
    task = make_task(scenario, seed=seed)
    return composer.Environment(
        task,
        random_state=seed,
        strip_singleton_obs_buffer_dim=True,
        raise_exception_on_physics_error=True,
        # a team reads contact forces after each physics step: mj_step, not the legacy
        # step2 + step1 split (a one-on-one run keeps the default; the same numbers)
        legacy_step=not isinstance(task, TeamTask),
    )


def law_policy(env):
    """The scenario's law for the agent as a policy: time step -> action (v, omega).

    The same call the serial kernel makes (the plan's plain-float law, on the measured errors,
    with the opponent's planar speed when ``mujoco.measured_opponent_speed``). For a
    :class:`TeamTask`, every agent's action (a list, :meth:`TeamTask.law_actions`)."""
    if isinstance(env.task, TeamTask):
        return lambda time_step: env.task.law_actions()
    plan = env.task.plan

    def policy(time_step) -> np.ndarray:
        obs = time_step.observation
        rho, delta, gamma = obs["polar_errors"].tolist()
        k = env.task.steps
        speed = float(np.asarray(obs["opponent_speed"]).reshape(-1)[0])
        v, w = plan.agent_at(k, rho, delta, gamma, opponent_speed=speed)
        return np.array([float(v), float(w)])

    return policy
