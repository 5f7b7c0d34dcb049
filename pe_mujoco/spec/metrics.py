"""The physical metrics of a MuJoCo run, by name: adding one is one entry in
:data:`PHYSICAL_METRICS` (for a series the kernels already log).

Each metric reduces a per-robot series over the control samples: ``peak_abs`` is the largest
|value| over time and both robots, ``fraction`` the share of control samples where the value
is > 0 on either robot. The serial kernel's ``physical_summary`` evaluates it on
``Trajectory.extra[f"{role}_{series}"]`` (also per robot, with a role prefix); the batched
kernel accumulates the same reduction online from its per-step series; the sweep's rows,
``summary.json`` and the batch's METRIC_KEYS take their keys from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Metric:
    series: str  # per-robot series name: Trajectory.extra key f"{role}_{series}"
    reduce: str  # "peak_abs" | "fraction"
    unit: str
    doc: str


PHYSICAL_METRICS: dict[str, Metric] = {
    "peak_lateral_slip_m_s": Metric(
        "lateral_slip_m_s", "peak_abs", "m/s", "largest sideways speed of either axle"
    ),
    "saturated_fraction": Metric(
        "saturated", "fraction", "-", "control steps with a saturated wheel command"
    ),
    "peak_wheel_torque_nm": Metric(
        "wheel_torque_nm", "peak_abs", "N m", "largest motor torque (at each hold's start)"
    ),
}


def reduce_series(metric: Metric, per_robot: list[np.ndarray]) -> float:
    """The metric of the robots' series (each (n,) or (n, k)) over the n samples."""
    if metric.reduce == "peak_abs":
        return float(max(np.max(np.abs(x)) for x in per_robot))
    either = np.zeros(len(per_robot[0]), dtype=bool)
    for x in per_robot:
        either |= (x > 0) if x.ndim == 1 else (x > 0).any(axis=1)
    return float(np.mean(either))
