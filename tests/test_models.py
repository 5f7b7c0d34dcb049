"""The MJCF models (every robot folder of models/, discovered) compile, step without MuJoCo
warnings and match what pe_mujoco.spec.robots reads from them."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from pe_mujoco.engines.mujoco.arena import FrictionPatch, build_scene
from pe_mujoco.engines.mujoco.physics import ScenePhysics
from pe_mujoco.engines.mujoco.serial import MujocoConfig, build_physics
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.robots import DEFAULT_ROBOT, ROBOTS, robot


def _step_scene(sp: ScenePhysics, seconds: float, seed: int = 0) -> None:
    """Random in-range wheel commands, changed every 0.1 s (Menagerie model_test style)."""
    rng = np.random.default_rng(seed)
    lo, hi = sp.model.actuator_ctrlrange.T
    n = int(round(seconds / sp.timestep))
    for i in range(n):
        if i % 50 == 0:
            sp.data.ctrl[:] = rng.uniform(0.3 * lo, 0.3 * hi)
        sp.step()


SCENES = {
    "default": MujocoConfig(),
    "pass_through": MujocoConfig(pass_through=True),
    "low_friction": MujocoConfig(floor_friction=0.05),
    "patches": MujocoConfig(low_friction_patches=(FrictionPatch((1.0, 0.0), (2.0, 2.0), 0.05),)),
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_steps_without_warnings(name):
    _, sp = build_physics(SCENES[name])
    sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0), 1.0, 0.0)
    sp.set_planar_state(C.EVADER, (0.0, 3.0, 0.0), 1.0, 0.5)
    sp.forward()
    _step_scene(sp, 2.0)
    assert sp.warnings() == {}
    assert np.all(np.isfinite(sp.data.qpos))


def test_every_robot_folder_is_discovered():
    """Every folder of models/ with a robot.xml is a robot (it needs its robot.toml too)."""
    xmls = sorted(p.parent.name for p in C.MODELS_DIR.glob("*/robot.xml"))
    assert list(ROBOTS) == xmls and {"jackal_class", "turtlebot3_class"} <= set(ROBOTS)
    for name in ROBOTS:
        assert (C.MODELS_DIR / name / "README.md").is_file(), f"models/{name}: no README.md"


@pytest.mark.parametrize("name", ROBOTS)
def test_robot_file_alone_compiles_and_steps(name):
    model = mujoco.MjModel.from_xml_path(str(robot(name).mjcf))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 100)
    assert not any(w.number for w in data.warning)


@pytest.mark.parametrize("name", ROBOTS)
def test_robot_scene_steps_without_warnings(name):
    """Menagerie's model test for each robot: its scene steps 2 s under random in-range
    wheel commands (changed every 0.1 s) without a MuJoCo warning."""
    _, sp = build_physics(MujocoConfig(robot=name))
    v = 0.4 * robot(name).top_speed_m_s
    sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0), v, 0.0)
    sp.set_planar_state(C.EVADER, (0.0, 3.0, 0.0), v, 0.5)
    sp.forward()
    _step_scene(sp, 2.0)
    assert sp.warnings() == {}
    assert np.all(np.isfinite(sp.data.qpos))


@pytest.mark.parametrize("name", ROBOTS)
def test_robot_numbers_are_the_compiled_models(name):
    """RobotSpec (read from the MJCF text, defaults resolved without MuJoCo) holds the
    numbers MuJoCo's compiler gives the scene, for every robot and both roles."""
    R = robot(name)
    _, sp = build_physics(MujocoConfig(robot=name))
    m = sp.model
    assert m.opt.timestep == C.TIMESTEP_S
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    for role in C.ROLES:
        r = sp.robots[role]
        assert np.allclose(m.geom_size[r.wheel_geoms, 0], R.wheel_radius_m)
        left, right = (
            m.body(C.scoped(role, n)).pos for n in (C.LEFT_WHEEL_BODY, C.RIGHT_WHEEL_BODY)
        )
        assert math.isclose(left[1] - right[1], R.track_m)
        mass = m.body_subtreemass[r.frame_body]
        assert math.isclose(mass, R.mass_kg, rel_tol=1e-9)
        assert np.allclose(
            m.actuator_ctrlrange[r.actuators],
            [-R.wheel_speed_limit_rad_s, R.wheel_speed_limit_rad_s],
        )
        assert np.allclose(
            m.actuator_forcerange[r.actuators], [-R.torque_limit_nm, R.torque_limit_nm]
        )
        assert np.allclose(m.actuator_gainprm[r.actuators, 0], R.motor_kv)
        assert np.allclose(m.geom_size[r.chassis_geom], R.chassis_half_extents_m)
        # casters frictionless, wheels sliding friction only
        assert np.all(m.geom_condim[r.caster_geoms] == 1)
        assert np.all(m.geom_condim[r.wheel_geoms] == 3)
        assert m.geom_type[r.wheel_geoms[0]] == mujoco.mjtGeom.mjGEOM_SPHERE
    # the motor options' defaults are the robot's own
    cfg = MujocoConfig(robot=name)
    assert (cfg.wheel_speed_limit_rad_s, cfg.torque_limit_nm, cfg.motor_kv) == (
        R.wheel_speed_limit_rad_s, R.torque_limit_nm, R.motor_kv
    )  # fmt: skip
    assert cfg.overrides() == ({} if name == DEFAULT_ROBOT else {"robot": name})


def test_the_default_robot_outruns_the_laws():
    assert robot(DEFAULT_ROBOT).top_speed_m_s >= 2.0  # the laws command up to 1.2 sqrt(2) m/s


@pytest.mark.parametrize("name", ROBOTS)
def test_every_robot_element_is_named(name):
    root = mjcf.from_path(str(robot(name).mjcf))
    for tag in ("body", "geom", "joint", "site", "actuator", "sensor", "material"):
        for el in root.find_all(tag):
            assert el.name, f"{name}: unnamed {tag}"


def test_robot_colours_are_the_papers():
    arena, robots = build_scene()
    for role, entity in robots.items():
        paint = entity.mjcf_model.find("material", C.BODY_MATERIAL)
        assert tuple(paint.rgba) == C.ROLE_RGBA[role]


def test_pass_through_removes_robot_contact():
    for pass_through, expect_contact in ((False, True), (True, False)):
        _, sp = build_physics(MujocoConfig(pass_through=pass_through))
        sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0))
        sp.set_planar_state(C.EVADER, (0.35, 0.0, 0.0))  # chassis overlap by 7 cm
        sp.forward()
        assert sp.robots_in_contact() is expect_contact


def test_accessors_agree_with_sensors():
    physics, sp = build_physics(MujocoConfig(pass_through=True))
    sp.set_planar_state(C.PURSUER, (1.0, 2.0, 0.7), 1.2, 0.4)
    sp.set_planar_state(C.EVADER, (5.0, -1.0, -2.0), 1.0, 0.0)
    sp.forward()
    _step_scene(sp, 0.2)
    mujoco.mj_forward(sp.model, sp.data)
    named = physics.named.data.sensordata
    for role in C.ROLES:
        x, y, yaw = sp.pose_world(role)
        pos = named[C.scoped(role, C.POSITION_WORLD_SENSOR)]
        quat = named[C.scoped(role, C.ORIENTATION_WORLD_SENSOR)]
        assert np.allclose((x, y), pos[:2])
        assert math.isclose(
            yaw,
            math.atan2(
                2 * (quat[0] * quat[3] + quat[1] * quat[2]), 1 - 2 * (quat[2] ** 2 + quat[3] ** 2)
            ),
        )
        fwd, lat, wz = sp.velocity_body(role)
        vel = named[C.scoped(role, C.LINVEL_BODY_SENSOR)]
        assert np.allclose((fwd, lat), vel[:2], atol=1e-9)
        gyro = named[C.scoped(role, C.ANGVEL_BODY_SENSOR)]
        assert math.isclose(wz, gyro[2], abs_tol=1e-9)
        speeds = [named[C.scoped(role, n)][0] for n in C.WHEEL_SPEED_SENSORS]
        assert np.allclose(sp.wheel_speed_rad_s(role), speeds)
