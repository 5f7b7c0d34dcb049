"""A robot's calibration, measured on the scene's floor: what its ``robot.toml`` records.

:func:`measure` puts the robot at rest on the floor from its ``home`` keyframe, lets it settle
and reads the axle height (the contact's sinkage under its own weight); then it drives it
straight at 40 % of its top speed (after 0.5 s into steady rolling, over ``drive_s``) and
divides the mean chassis speed by the mean wheel speed: the
effective rolling radius the wheel layer's inverse kinematics uses. ``tests/test_wheel_physics``
holds every robot's ``robot.toml`` against it; ``python -m
pe_mujoco.engines.mujoco.calibration NAME`` prints the numbers for a new robot's file.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import mujoco
import numpy as np

from pe_mujoco.engines.mujoco.episode.scene import build_physics
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.config import MujocoConfig


@dataclass(frozen=True)
class Calibration:
    """settled_axle_height_m (m), rolling_radius_m (m); static wheel and caster loads (N)."""

    settled_axle_height_m: float
    rolling_radius_m: float
    wheel_load_n: tuple[float, float]
    caster_load_n: tuple[float, float]


def measure(robot: str, settle_s: float = 1.0, drive_s: float = 1.0) -> Calibration:
    """Measure ``robot``'s calibration (the pursuer of a pass-through scene; SI units)."""
    _, sp = build_physics(MujocoConfig(robot=robot, pass_through=True))
    m, d = sp.model, sp.data
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, C.HOME_KEY))
    mujoco.mj_step(m, d, int(settle_s / sp.timestep))
    z = sp.axle_height_m(C.PURSUER)
    wheels = tuple(float(d.sensor(C.scoped(C.PURSUER, n)).data[0]) for n in C.WHEEL_LOAD_SENSORS)
    casters = tuple(float(d.sensor(C.scoped(C.PURSUER, n)).data[0]) for n in C.CASTER_LOAD_SENSORS)
    rs = sp.robot_spec
    v = 0.4 * rs.top_speed_m_s
    sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0), v, 0.0, axle_height=z)
    sp.set_planar_state(C.EVADER, (0.0, 50.0, 0.0), axle_height=z)
    sp.forward()
    w = v / rs.wheel_radius_m
    sp.set_wheel_command(C.PURSUER, w, w)
    sp.step(int(0.5 / sp.timestep))  # into steady rolling
    fwd, spin = [], []
    for _ in range(int(drive_s / sp.timestep)):
        sp.step()
        fwd.append(sp.velocity_body(C.PURSUER)[0])
        spin.append(float(np.mean(sp.wheel_speed_rad_s(C.PURSUER))))
    rolling = float(np.mean(fwd) / np.mean(spin))
    return Calibration(z, rolling, wheels, casters)


def main(argv: list[str] | None = None) -> int:
    from pe_mujoco.spec.robots import ROBOTS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("robot", choices=ROBOTS, help="a folder of models/")
    args = ap.parse_args(argv)
    c = measure(args.robot)
    print(f"rolling_radius_m = {c.rolling_radius_m:.6f}")
    print(f"settled_axle_height_m = {c.settled_axle_height_m:.6f}")
    print(f"# static loads: wheels {c.wheel_load_n[0]:.4f}, {c.wheel_load_n[1]:.4f} N; "
          f"casters {c.caster_load_n[0]:.4g}, {c.caster_load_n[1]:.4g} N")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
