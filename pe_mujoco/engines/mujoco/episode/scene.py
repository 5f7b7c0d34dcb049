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


#: The MJCF text and assets of the scenes built in this process, by the fields of the
#: config that :func:`scene_for` reads and the pursuer count: building the dm_control
#: entities and writing their XML is ~80 % of a build (~0.6 s), compiling the text the
#: rest. Each call still compiles its own model (callers change model fields), from the
#: same text: the same model.
_XML: dict[tuple, tuple[str, dict]] = {}
_XML_KEPT = 8


def _scene_key(config: MujocoConfig, n_pursuers: int) -> tuple:
    return (config.floor_friction, tuple(config.low_friction_patches), config.pass_through,
            config.motor_kv, config.torque_limit_nm, config.wheel_speed_limit_rad_s,
            config.substeps(), config.robot, int(n_pursuers))  # fmt: skip


def build_physics(config: MujocoConfig, n_pursuers: int = 1) -> tuple[mjcf.Physics, ScenePhysics]:
    """Compile the scene of ``config`` with ``n_pursuers`` pursuers; returns (dm_control
    Physics, ScenePhysics)."""
    key = _scene_key(config, n_pursuers)
    if key not in _XML:
        arena, _ = scene_for(config, n_pursuers)
        if len(_XML) >= _XML_KEPT:
            _XML.pop(next(iter(_XML)))
        _XML[key] = (arena.mjcf_model.to_xml_string(), arena.mjcf_model.get_assets())
    xml, assets = _XML[key]
    physics = mjcf.Physics.from_xml_string(xml, assets=assets)
    return physics, ScenePhysics(physics.model.ptr, physics.data.ptr, config.robot_spec)
