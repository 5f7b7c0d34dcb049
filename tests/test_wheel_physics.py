"""Wheel-ground physics: circles, straight lines, slip, and one test per wheel pitfall.

Each test drives one robot with a constant unicycle command (v m/s, omega rad/s) through the
plain wheel IK of controllers.wheels at the calibrated rolling radius.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.wheels import WheelGeometry, unicycle_to_wheels
from pe_mujoco.engines.mujoco.calibration import measure
from pe_mujoco.engines.mujoco.serial import MujocoConfig, build_physics
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.robots import ROBOTS, robot

R = robot()  # the default robot (pe_mujoco.spec.robots)

GEOM = WheelGeometry(R.rolling_radius_m, R.track_m)


def drive(v, omega, seconds, friction=C.FLOOR_FRICTION, start_at_speed=True, settle=0.5):
    """Drive the pursuer at (v, omega); returns dict of sampled series after ``settle`` s."""
    _, sp = build_physics(MujocoConfig(floor_friction=friction, pass_through=True))
    v0, w0 = (v, omega) if start_at_speed else (0.0, 0.0)
    sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0), v0, w0)
    sp.set_planar_state(C.EVADER, (0.0, 50.0, 0.0))
    sp.forward()
    wl, wr = unicycle_to_wheels(v, omega, GEOM)
    sp.set_wheel_command(C.PURSUER, wl, wr)
    sp.step(int(settle / sp.timestep))
    out = {k: [] for k in ("x", "y", "yaw", "fwd", "lat", "wz", "roll", "pitch", "caster")}
    for _ in range(int(seconds / (5 * sp.timestep))):
        sp.step(5)
        x, y, yaw = sp.pose_world(C.PURSUER)
        fwd, lat, wz = sp.velocity_body(C.PURSUER)
        roll, pitch = sp.roll_pitch(C.PURSUER)
        for k, val in zip(
            out, (x, y, yaw, fwd, lat, wz, roll, pitch, sp.caster_contact(C.PURSUER)), strict=True
        ):
            out[k].append(val)
    out = {k: np.asarray(v_) for k, v_ in out.items()}
    out["warnings"] = sp.warnings()
    out["wheel"] = np.array(sp.wheel_speed_rad_s(C.PURSUER))
    return out


def fit_circle_radius(x, y) -> float:
    A = np.c_[2 * x, 2 * y, np.ones_like(x)]
    cx, cy, c = np.linalg.lstsq(A, x**2 + y**2, rcond=None)[0]
    return float(math.sqrt(c + cx**2 + cy**2))


@pytest.mark.parametrize("v,omega", [(1.0, 0.5), (1.7, 2.0), (0.5, 2.0)])
def test_circle_radius_is_v_over_omega(v, omega):
    run = drive(v, omega, seconds=2 * math.pi / omega)
    radius = fit_circle_radius(run["x"], run["y"])
    assert radius == pytest.approx(v / omega, rel=0.01)
    assert np.mean(run["wz"]) == pytest.approx(omega, rel=0.002)  # no rim pivoting
    assert run["warnings"] == {}


def test_straight_line_stays_straight():
    run = drive(1.7, 0.0, seconds=4.0)
    assert np.max(np.abs(run["y"])) < 1e-6
    assert np.max(np.abs(run["yaw"])) < 1e-6
    assert np.mean(run["fwd"]) == pytest.approx(1.7, rel=2e-4)


@pytest.mark.parametrize("name", ROBOTS)
def test_robot_calibration(name):
    """Each robot's robot.toml holds what the scene measures: the settled axle height at rest
    (casters unloaded) and the rolling radius driving straight at 40 % of top speed."""
    rs = robot(name)
    c = measure(name)
    assert c.rolling_radius_m == pytest.approx(rs.rolling_radius_m, rel=2e-4)
    assert c.settled_axle_height_m == pytest.approx(rs.settled_axle_height_m, abs=5e-6)
    assert rs.settled_axle_height_m < rs.rolling_radius_m < rs.wheel_radius_m
    assert max(c.caster_load_n) <= 1e-3 * rs.mass_kg * 9.81  # the weight is on the wheels
    assert c.wheel_load_n == pytest.approx([0.5 * rs.mass_kg * 9.81] * 2, rel=2e-3)


def test_rolling_radius_calibration():
    run = drive(1.0, 0.0, seconds=1.0)
    measured = np.mean(run["fwd"]) / np.mean(run["wheel"])
    assert measured == pytest.approx(R.rolling_radius_m, abs=2e-5)


def test_low_friction_hard_turn_slips_and_metric_reports_it():
    # mu = 0.05 holds 0.49 m/s^2 of lateral acceleration; v omega = 1.2 m/s^2 slides.
    run = drive(1.2, 1.0, seconds=2.0, friction=0.05)
    assert np.max(np.abs(run["lat"])) > 0.2  # m/s
    grip = drive(1.2, 1.0, seconds=2.0)
    assert np.max(np.abs(grip["lat"])) < 0.01  # soft-contact creep only


def test_pitfall_no_sideways_crab_at_low_friction():
    run = drive(1.7, 0.0, seconds=3.0, friction=0.05)
    assert np.max(np.abs(run["lat"])) < 1e-6
    assert np.max(np.abs(run["y"])) < 1e-6


@pytest.mark.slow
def test_pitfall_no_rocking_on_wheel_edges():
    # start at rest and accelerate into a hard turn: sphere wheels cannot rock on a rim
    run = drive(1.7, 2.0, seconds=3.0, start_at_speed=False, settle=0.0)
    assert np.max(np.abs(run["roll"])) < 0.03  # 1 deg peak under a saturated torque step
    # pitch under the 2 x 20 N m reaction of a saturated start is caught by a caster
    assert np.max(np.abs(run["pitch"])) < 0.08
    steady = drive(1.7, 2.0, seconds=2.0)
    # the chassis hangs 2 cm below the axle: a weakly damped pitch pendulum, a few mrad
    assert np.std(steady["roll"]) < 1e-4 and np.std(steady["pitch"]) < 5e-3


def test_pitfall_caster_does_not_bend_circles():
    # hard braking from speed loads the front caster; it must push only vertically.
    _, sp = build_physics(MujocoConfig(pass_through=True))
    sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0), 1.7, 1.0)
    sp.set_planar_state(C.EVADER, (0.0, 50.0, 0.0))
    sp.forward()
    touched = False
    wl, wr = unicycle_to_wheels(0.3, 1.0, GEOM)
    sp.set_wheel_command(C.PURSUER, wl, wr)
    for _ in range(500):
        sp.step()
        d = sp.data
        for i in range(d.ncon):
            con = d.contact[i]
            if con.geom1 in sp.pursuer.caster_geoms or con.geom2 in sp.pursuer.caster_geoms:
                touched = True
                assert con.dim == 1  # frictionless: no tangential force
    assert touched, "test needs the caster to touch the floor"
    run = drive(1.2, 1.0, seconds=2 * math.pi)
    assert fit_circle_radius(run["x"], run["y"]) == pytest.approx(1.2, rel=0.001)
