"""One definition of a robot's per-sample physical series, for both MuJoCo kernels.

A :class:`RobotBlock` holds one robot's logged columns over a block of control samples (any
leading shape: (samples,) in the serial kernel, (samples, episodes) in the batched one); each
entry of :data:`SERIES` turns it into one series, elementwise, with the same arithmetic in
both kernels, so a batched metric equals the serial run's to the bit. The serial kernel logs
every series into ``Trajectory.extra[f"{role}_{name}"]``; the batched kernel computes those a
metric of :data:`pe_mujoco.spec.metrics.PHYSICAL_METRICS` reduces. A new series is one entry
here; a new metric of it is one entry there.

Frames and units: the freejoint quaternion (w, x, y, z) of the chassis, its linear velocity
(m/s, world frame), its yaw rate (rad/s, the freejoint's body-frame angular velocity about z),
wheel speeds and set points (rad/s, (left, right)), the wheel layer's saturation flag.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RobotBlock:
    """One robot's columns over a block of control samples (arrays of one leading shape S).

    Attributes:
        quat: (w, x, y, z), each S: the chassis orientation.
        linvel: (vx, vy, vz), each S (m/s, world frame).
        yaw_rate: S (rad/s).
        wheel: S + (2,) wheel speeds (rad/s); wheel_cmd: S + (2,) set points (rad/s).
        saturated: S bool: the wheel layer saturated this sample's command.
        kv: servo gain (N m s/rad), tau_max: torque limit (N m): scalars, or arrays that
            broadcast against ``wheel`` (one per episode of a batch).
    """

    quat: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    linvel: tuple[np.ndarray, np.ndarray, np.ndarray]
    yaw_rate: np.ndarray
    wheel: np.ndarray
    wheel_cmd: np.ndarray
    saturated: np.ndarray
    kv: float | np.ndarray
    tau_max: float | np.ndarray


def _forward(b: RobotBlock) -> np.ndarray:
    """Chassis speed along its heading (m/s): the body x axis dotted with the velocity."""
    w, x, y, z = b.quat
    vx, vy, vz = b.linvel
    return (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y + w * z) * vy + 2 * (x * z - w * y) * vz


def _lateral(b: RobotBlock) -> np.ndarray:
    """Sideways axle speed (m/s): the body y axis dotted with the velocity (a rolling wheel
    pair has none)."""
    w, x, y, z = b.quat
    vx, vy, vz = b.linvel
    return (2 * (x * y - w * z)) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z + w * x) * vz


def _roll_pitch(b: RobotBlock) -> np.ndarray:
    """(roll, pitch) of the chassis (rad), ZYX Euler angles, on a last axis."""
    w, x, y, z = b.quat
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    return np.stack([roll, pitch], axis=-1)


#: {series name: function of a RobotBlock}: ``Trajectory.extra[f"{role}_{name}"]``
SERIES: dict[str, Callable[[RobotBlock], np.ndarray]] = {
    "wheel_speed_rad_s": lambda b: b.wheel,
    "wheel_cmd_rad_s": lambda b: b.wheel_cmd,
    # the torque at the start of each hold: kv times the speed error, within the limit (N m)
    "wheel_torque_nm": lambda b: np.clip(b.kv * (b.wheel_cmd - b.wheel), -b.tau_max, b.tau_max),
    "saturated": lambda b: b.saturated,
    "lateral_slip_m_s": _lateral,
    "forward_speed_m_s": _forward,
    "yaw_rate_rad_s": lambda b: b.yaw_rate,
    "roll_pitch_rad": _roll_pitch,
}
