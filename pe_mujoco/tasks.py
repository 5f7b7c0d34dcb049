"""dm_control composer tasks: pursuit (agent = pursuer) and evasion (agent = evader).

The agent's action is its unicycle command (v m/s, omega rad/s), bounded by what the wheels
can do (|v| <= r w_max, |omega| <= 2 r w_max / b); it goes through the agent's wheel layer
(IK, saturation, rate limits, zero-order hold at the control rate). The opponent follows the
scenario's scripted strategy through its own wheel layer.

Observables (float64, SI units, frames in the names):
    polar_errors     (3,) rho m, delta rad, gamma rad (unwrapped across steps, eq. (2))
    pursuer_pose     (3,) x m, y m, yaw rad (world, yaw in (-pi, pi])
    evader_pose      (3,)
    pursuer_velocity_body, evader_velocity_body  (3,) forward m/s, lateral m/s, yaw rate rad/s
    time             (1,) s

Reward per control step:
    pursuit: closing speed -d rho/dt (m/s) plus CAPTURE_BONUS on capture.
    evasion: separation beyond the margin, rho - rho_min (m), and BREACH_PENALTY on a breach.
Termination: pursuit on capture (rho <= capture radius, or chassis contact between the
robots unless pass-through), evasion on breach (rho <= rho_min) or capture; both on the time
limit (the scenario's t_final, via the Environment).

:func:`load` builds a composer Environment for any scenario, like ``suite.load``;
:func:`law_policy` returns the paper's law as a policy (time step -> action).
"""

from __future__ import annotations

import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable
from dm_env import specs

from controllers.angles import PolarTracker
from pe_mujoco import constants as C
from pe_mujoco.mujoco_sim import (
    MujocoConfig,
    effective_scenario,
    mujoco_config,
    scene_for,
)
from pe_mujoco.physics import ScenePhysics
from pe_mujoco.scenarios import get_scenario
from pe_mujoco.wheel_layer import WheelLayer

#: Reward added on capture (pursuit), dimensionless.
CAPTURE_BONUS = 100.0
#: Reward added on a safety breach or capture (evasion), dimensionless.
BREACH_PENALTY = -100.0


class _PursuitEvasionTask(composer.Task):
    """Common part of both tasks; ``agent_role`` is the robot the action drives."""

    agent_role: str = C.PURSUER

    def __init__(self, scenario, config: MujocoConfig | None = None) -> None:
        self._config = mujoco_config(scenario) if config is None else config
        self._scenario = effective_scenario(scenario, self._config)
        cfg = self._config
        self._arena, self._robots = scene_for(cfg)
        self.set_timesteps(control_timestep=cfg.control_dt, physics_timestep=C.TIMESTEP_S)
        self.opponent_role = C.EVADER if self.agent_role == C.PURSUER else C.PURSUER
        self._agent_law = scenario.make_agent()
        self._opponent = scenario.make_opponent()
        wl = cfg.wheel_layer_config()
        self._layers = {role: WheelLayer(wl) for role in C.ROLES}
        r = wl.radius
        self._v_max = r * cfg.wheel_speed_limit_rad_s
        self._omega_max = 2.0 * r * cfg.wheel_speed_limit_rad_s / wl.track
        self._polar = PolarTracker()
        self._errors = np.zeros(3)
        self._rho_prev = 0.0
        self._sp: ScenePhysics | None = None
        self._status: str | None = None
        self._task_observables = {
            "polar_errors": observable.Generic(lambda physics: self._errors.copy()),
            "pursuer_pose": observable.Generic(
                lambda physics: np.array(self._scene(physics).pose_world(C.PURSUER))
            ),
            "evader_pose": observable.Generic(
                lambda physics: np.array(self._scene(physics).pose_world(C.EVADER))
            ),
            "pursuer_velocity_body": observable.Generic(
                lambda physics: np.array(self._scene(physics).velocity_body(C.PURSUER))
            ),
            "evader_velocity_body": observable.Generic(
                lambda physics: np.array(self._scene(physics).velocity_body(C.EVADER))
            ),
            "time": observable.Generic(lambda physics: np.array([physics.data.time])),
        }
        for obs in self._task_observables.values():
            obs.enabled = True

    # --- composer.Task interface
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

    def action_spec(self, physics):
        return specs.BoundedArray(
            shape=(2,),
            dtype=np.float64,
            minimum=np.array([0.0, -self._omega_max]),
            maximum=np.array([self._v_max, self._omega_max]),
            name="v_m_s,omega_rad_s",
        )

    def initialize_episode(self, physics, random_state):
        del random_state  # deterministic initial state from the scenario
        self._scene(physics)
        sc = self._scenario
        rho, delta, gamma = sc.initial_errors
        agent_cmd = self._agent_law.command(0.0, rho, delta, gamma)
        opp_cmd = self._opponent.command(0.0, rho, delta, gamma)
        cmds = {self.agent_role: agent_cmd, self.opponent_role: opp_cmd}
        poses = {C.PURSUER: sc.pursuer.as_tuple(), C.EVADER: sc.evader.as_tuple()}
        for role in C.ROLES:
            v0, w0 = (float(c) for c in cmds[role]) if self._config.start_at_speed else (0, 0)
            self._sp.set_planar_state(role, poses[role], v0, w0)
            self._layers[role].reset(v0, w0)
        self._sp.forward()
        self._polar.reset()
        self._update_errors()
        self._rho_prev = float(self._errors[0])
        self._status = None

    def before_step(self, physics, action, random_state):
        del random_state
        sp = self._sp
        rho, delta, gamma = self._errors
        t = float(physics.data.time)
        v_o, w_o = self._opponent.command(t, rho, delta, gamma)
        a = np.asarray(action, dtype=float)
        for role, (v, w) in ((self.agent_role, (a[0], a[1])), (self.opponent_role, (v_o, w_o))):
            cmd = self._layers[role](float(v), float(w))
            sp.set_wheel_command(role, cmd.w_left, cmd.w_right)

    def after_step(self, physics, random_state):
        del random_state
        self._rho_prev = float(self._errors[0])
        self._update_errors()
        sc = self._scenario
        rho = float(self._errors[0])
        contact = (
            self._config.stop_on_contact
            and not self._config.pass_through
            and self._sp.robots_in_contact()
        )
        if rho <= sc.capture_radius or (contact and self.agent_role == C.PURSUER):
            self._status = "captured" if rho <= sc.capture_radius else "contact"
        elif contact:
            self._status = "contact"
        elif sc.role == "evasion" and sc.rho_min is not None and rho <= sc.rho_min:
            self._status = "safety_breach"

    def should_terminate_episode(self, physics):
        return self._status is not None

    def get_discount(self, physics):
        return 0.0 if self._status is not None else 1.0

    # --- helpers
    @property
    def status(self) -> str | None:
        """None while running; "captured", "contact" or "safety_breach" once ended."""
        return self._status

    def _scene(self, physics) -> ScenePhysics:
        """The ScenePhysics of ``physics`` (rebuilt when composer recompiled the model)."""
        sp = self._sp
        if sp is None or sp.model is not physics.model.ptr or sp.data is not physics.data.ptr:
            sp = self._sp = ScenePhysics(physics.model.ptr, physics.data.ptr)
        return sp

    def _update_errors(self):
        xp, yp, thp = self._sp.pose_world(C.PURSUER)
        xe, ye, the = self._sp.pose_world(C.EVADER)
        self._errors[:] = self._polar.update(xp, yp, thp, xe, ye, the)


class PursuitTask(_PursuitEvasionTask):
    """The agent is the pursuer; the evader runs the scenario's strategy."""

    agent_role = C.PURSUER

    def get_reward(self, physics):
        closing = (self._rho_prev - float(self._errors[0])) / self.control_timestep
        bonus = CAPTURE_BONUS if self._status in ("captured", "contact") else 0.0
        return float(closing + bonus)


class EvasionTask(_PursuitEvasionTask):
    """The agent is the evader; the pursuer runs the scenario's strategy."""

    agent_role = C.EVADER

    def get_reward(self, physics):
        sep = float(self._errors[0]) - float(self._scenario.rho_min or 0.0)
        penalty = BREACH_PENALTY if self._status is not None else 0.0
        return float(sep + penalty)


def make_task(scenario, config: MujocoConfig | None = None) -> _PursuitEvasionTask:
    """The task of the scenario's role."""
    cls = PursuitTask if scenario.role == "pursuit" else EvasionTask
    return cls(scenario, config)


def load(name: str, overrides: dict | None = None, seed: int | None = 0, **kw):
    """A composer Environment for scenario ``name`` (built-in name or TOML path).

    Overrides are dotted keys (``{"mujoco.pass_through": True}``) or keyword arguments with
    ``__`` for the dot (``mujoco__pass_through=True``, ``capture_radius=0.1``). The time
    limit is the scenario's t_final (s).
    """
    ov = dict(overrides or {})
    ov.update({k.replace("__", "."): v for k, v in kw.items()})
    scenario = get_scenario(name, ov or None)
    task = make_task(scenario)
    return composer.Environment(
        task,
        time_limit=scenario.t_final,
        random_state=seed,
        strip_singleton_obs_buffer_dim=True,
        raise_exception_on_physics_error=True,
    )


def law_policy(env):
    """The scenario's law for the agent as a policy: time step -> action (v, omega)."""
    task = env.task
    law = task.scenario.make_agent()
    spec = env.action_spec()

    def policy(time_step) -> np.ndarray:
        obs = time_step.observation
        rho, delta, gamma = (float(x) for x in obs["polar_errors"])
        t = float(np.asarray(obs["time"]).reshape(-1)[0])
        v, w = law.command(t, rho, delta, gamma)
        return np.clip(np.array([float(v), float(w)]), spec.minimum, spec.maximum)

    return policy
