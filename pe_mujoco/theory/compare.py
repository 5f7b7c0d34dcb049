"""Kinematic reference vs MuJoCo run: how far the physical robots are from the ideal.

:func:`compare` takes two :class:`pe_mujoco.spec.trajectory.Trajectory` of the same scenario and
returns (units in the keys): each run's status and whether they ended by the same event
(``same_event``; a chassis contact is not a capture, so their times are then not compared:
``note`` says why), capture-time difference (s) and ratio where both captured, max and
RMS distance (m) between the two pursuer paths and between the two evader paths at equal
times over the common span, delta and gamma (rad) at capture (or at the end) in each, and
the minimum-range difference (m). Paths are compared on the MuJoCo run's time samples
within the common span, with the kinematic path linearly interpolated (its 10 ms grid keeps
that error ~1e-5 m).
"""

from __future__ import annotations

import math

import numpy as np

from pe_mujoco.spec.trajectory import Trajectory


def _end_time(tr: Trajectory) -> float:
    if tr.capture_time is not None:
        return float(tr.capture_time)
    return float(tr.t[-1])


def _event(tr: Trajectory) -> str:
    """How a run ended, e.g. 'captured at 7.18 s', 'contact at 6.51 s (rho 0.456 m)'."""
    t = _end_time(tr)
    extra = f" (rho {float(tr.rho[-1]):.3g} m)" if tr.status == "contact" else ""
    return f"{tr.status} at {t:.4g} s{extra}"


def compare(kin: Trajectory, phys: Trajectory) -> dict[str, float | bool | None]:
    """Differences of ``phys`` from ``kin`` (see module docstring)."""
    out: dict[str, float | bool | None] = {}
    tc_k, tc_p = kin.capture_time, phys.capture_time
    out["captured_kinematic"] = bool(kin.captured)
    out["captured_mujoco"] = bool(phys.captured)
    out["capture_time_kinematic_s"] = tc_k
    out["capture_time_mujoco_s"] = tc_p
    # A chassis contact (status "contact") also ends a pursuit, but it is not the capture
    # event (rho <= capture radius): the two end times measure different things.
    out["status_kinematic"], out["status_mujoco"] = kin.status, phys.status
    out["same_event"] = kin.status == phys.status
    out["note"] = None
    if not out["same_event"]:
        out["note"] = (
            f"different events: kinematic {_event(kin)}, MuJoCo {_event(phys)}; "
            "end times not compared"
        )
    if tc_k is not None and tc_p is not None and out["same_event"]:
        out["capture_time_diff_s"] = float(tc_p - tc_k)
        out["capture_time_ratio"] = float(tc_p / tc_k)
    else:
        out["capture_time_diff_s"] = None
        out["capture_time_ratio"] = None
    t_end = min(float(kin.t[-1]), float(phys.t[-1]))
    mask = phys.t <= t_end + 1e-12
    t = phys.t[mask]
    out["common_span_s"] = t_end
    for name, key in (("pursuer", "pursuer_pose"), ("evader", "evader_pose")):
        a = kin.at(t, key)[:, :2]
        b = getattr(phys, key)[mask, :2]
        err = np.hypot(*(a - b).T)
        out[f"{name}_path_max_m"] = float(err.max())
        out[f"{name}_path_rms_m"] = float(math.sqrt(np.mean(err**2)))
    for label, tr in (("kinematic", kin), ("mujoco", phys)):
        out[f"delta_end_{label}_rad"] = float(tr.delta[-1])
        out[f"gamma_end_{label}_rad"] = float(tr.gamma[-1])
        out[f"min_range_{label}_m"] = float(np.min(tr.rho))
    out["min_range_diff_m"] = float(out["min_range_mujoco_m"] - out["min_range_kinematic_m"])
    # range along the common span
    rk = kin.at(t, "rho")
    out["range_max_diff_m"] = float(np.max(np.abs(rk - phys.rho[mask])))
    return out
