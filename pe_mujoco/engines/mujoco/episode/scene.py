"""The compiled scene of a MujocoConfig: arena and its N + 1 robots, as every runner builds it."""

from __future__ import annotations

from dm_control import mjcf

from pe_mujoco.engines.mujoco.arena import build_scene
from pe_mujoco.engines.mujoco.physics import ScenePhysics
from pe_mujoco.spec.config import MujocoConfig


def scene_for(config: MujocoConfig, n_pursuers: int = 1):
    """(arena, robots) of :func:`pe_mujoco.engines.mujoco.arena.build_scene` for ``config``
    with ``n_pursuers`` pursuers (a scenario's ``n_pursuers``)."""
    return build_scene(
        floor_friction=config.floor_friction,
        patches=config.low_friction_patches,
        pass_through=config.pass_through,
        motor_kv=config.motor_kv,
        torque_limit_nm=config.torque_limit_nm,
        wheel_speed_limit_rad_s=config.wheel_speed_limit_rad_s,
        history_samples=config.substeps(),  # plausibility sensors see every physics step
        robot=config.robot,
        n_pursuers=n_pursuers,
    )


def build_physics(config: MujocoConfig, n_pursuers: int = 1) -> tuple[mjcf.Physics, ScenePhysics]:
    """Compile the scene of ``config`` with ``n_pursuers`` pursuers; returns (dm_control
    Physics, ScenePhysics)."""
    arena, _ = scene_for(config, n_pursuers)
    physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
    return physics, ScenePhysics(physics.model.ptr, physics.data.ptr, config.robot_spec)
