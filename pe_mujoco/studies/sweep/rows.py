"""The rows of a results table: their columns, the resolved-parameter part and the
metrics part."""

from __future__ import annotations

import json
import math
from typing import Any

from pe_mujoco.spec.config import capture_radius
from pe_mujoco.spec.metrics import PHYSICAL_METRICS
from pe_mujoco.spec.registry import Engine
from pe_mujoco.studies.sweep.resolution import EpisodeTask
from pe_mujoco.studies.sweep.spec import SweepSpec, _json_default
from pe_mujoco.theory.guarantees import GUARANTEE_COLUMNS, row_columns

#: Resolved parameters of every row (SI units, angles in rad).
PARAM_COLUMNS = (
    "episode_id", "sweep", "model", "seed", "role", "law", "opponent",
    "rho0", "delta0", "gamma0", "theta_e", "capture_radius", "t_final",
    "epsilon", "c0", "c", "k", "conditions_hold",
    "floor_friction", "patch_friction", "wheel_speed_limit_rad_s", "torque_limit_nm",
    "saturation_policy", "control_rate_hz", "max_linear_acceleration",
    "max_angular_acceleration", "ik_radius_scale", "ik_track_scale",
    "latency_steps", "pose_noise_m", "heading_noise_rad",
)  # fmt: skip
#: Metrics of every row. Times in s, ranges in m; NaN where not applicable.
METRIC_COLUMNS = (
    "status", "message", "captured", "capture_time", "T2", "capture_time_ratio",
    "max_range", "max_range_bound", "max_range_ratio", "delta_end", "gamma_end",
    "min_range", "rho_min", "min_range_ratio", "safety_breached",
    *PHYSICAL_METRICS, "end_time", "warnings", "wall_time_s",
) + GUARANTEE_COLUMNS + (
    # contact plausibility of MuJoCo rows, every physics step
    # (pe_mujoco.engines.mujoco.plausibility);
    # "implausible" names the figures outside the envelope ("" when plausible)
    "unloaded_fraction", "peak_wheel_load_ratio", "peak_caster_load_fraction",
    "peak_contact_slip_m_s", "contact_energy_injected_j", "implausible",
)  # fmt: skip
#: A team sweep's columns (issue 21; only in a table whose spec has a team, so one-on-one
#: tables keep their columns): the pursuers N, the capturing pursuer (1-based; 0: none), the
#: team bound min_i T2_i (s) over the pursuers whose pair's theorem applies on the gains (the
#: static check), T / bound, the team guarantee "held" | "broken" | "undecided" ("" without a
#: bound), the least range over every pair (m), and MuJoCo's teammate contacts (count, N s).
#: The other columns are the team's status and capture, and pursuer 1's pair otherwise.
TEAM_COLUMNS = ("n_pursuers", "captured_by", "team_bound", "team_capture_ratio",
                "team_guarantee", "team_min_range", "teammate_contacts",
                "teammate_impulse_n_s")  # fmt: skip
#: The scenario's own STL properties (``stl = [...]``, pe_mujoco.spec.stl), see stl_columns.
STL_COLUMNS = ("stl_robustness_min", "stl_robustness")
METRIC_COLUMNS = METRIC_COLUMNS + STL_COLUMNS
_STR_COLUMNS = {
    "episode_id", "sweep", "model", "role", "law", "opponent", "saturation_policy",
    "status", "message", "warnings", "implausible", "stl_robustness", "team_guarantee",
}  # fmt: skip
_BOOL_COLUMNS = {"captured", "safety_breached", "conditions_hold"}
_INT_COLUMNS = {"seed", "latency_steps", "n_pursuers", "captured_by", "teammate_contacts"}


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if type(v) is float and math.isfinite(v):
        return repr(v)  # what json.dumps writes for a finite float, ~10x faster
    return json.dumps(v, default=_json_default)


def param_row(spec: SweepSpec, params: dict[str, Any], t: EpisodeTask) -> dict[str, Any]:
    """The resolved-parameter part of a row."""
    sc = t.scenario
    rho0, d0, g0 = sc.initial_errors
    cfg = sc.mujoco  # a MujocoConfig (read field by field: asdict deep-copies, ~0.1 ms)
    patches = sc.mujoco.low_friction_patches if t.model == Engine.MUJOCO else ()
    rc = capture_radius(sc, t.config) if t.model == Engine.MUJOCO else sc.capture_radius
    report = sc.conditions()
    row = {
        "episode_id": t.episode_id, "sweep": spec.name, "model": t.model, "seed": t.seed,
        "role": sc.role, "law": sc.law.kind, "opponent": sc.opponent.kind,
        "rho0": rho0, "delta0": d0, "gamma0": g0, "theta_e": t.theta_e,
        "capture_radius": rc, "t_final": sc.t_final,
        "epsilon": sc.law.epsilon, "c0": sc.law.c0, "c": sc.law.c, "k": sc.law.k,
        "conditions_hold": bool(report.all_hold) if report is not None else False,
        "floor_friction": cfg.floor_friction,
        "patch_friction": min((p.friction for p in patches), default=math.nan),
        "wheel_speed_limit_rad_s": cfg.wheel_speed_limit_rad_s,
        "torque_limit_nm": cfg.torque_limit_nm,
        "saturation_policy": cfg.saturation_policy,
        "control_rate_hz": cfg.control_rate_hz,
        "max_linear_acceleration": _num(cfg.max_linear_acceleration),
        "max_angular_acceleration": _num(cfg.max_angular_acceleration),
        "ik_radius_scale": cfg.ik_radius_scale, "ik_track_scale": cfg.ik_track_scale,
        "latency_steps": cfg.latency_steps, "pose_noise_m": cfg.pose_noise_m,
        "heading_noise_rad": cfg.heading_noise_rad,
    }  # fmt: skip
    for key in spec.axes:
        row[f"p:{key}"] = _fmt(params.get(key, t.seed if key == "seed" else t.model))
    return row


def _num(x) -> float:
    return math.nan if x is None else float(x)


def _bounds(sc) -> tuple[float, float]:
    """(T2, max-range bound) where the theorem's conditions hold, else NaN."""
    from pe_mujoco.theory.summary import theorem_bounds

    if sc.role != "pursuit" or sc.law.kind != "global":
        return math.nan, math.nan
    report = sc.conditions()
    if report is None or not report.all_hold:
        return math.nan, math.nan
    b = theorem_bounds(sc)
    T2 = math.nan if b.T2 is None else float(b.T2)
    mr = float(b.max_range) if math.isfinite(b.max_range) else math.nan
    return T2, mr


def metric_row(t: EpisodeTask, m: dict[str, Any], team: bool = False) -> dict[str, Any]:
    """The metrics part of a row, from a worker's raw result ``m``; ``team``: with the
    :data:`TEAM_COLUMNS` (a team sweep's table)."""
    sc = t.scenario
    T2, mr_bound = _bounds(sc)
    captured = bool(m.get("captured", False))
    ct = float(m["event_time"]) if captured else math.nan
    rho_min = float(sc.rho_min) if sc.role == "evasion" and sc.rho_min else math.nan
    min_range = float(m.get("min_range", math.nan))
    max_range = float(m.get("max_range", math.nan))
    breached = m.get("status") == "safety_breach" or (
        sc.role == "evasion" and (m.get("status") == "contact" or min_range <= rho_min)
    )
    return {
        "status": m.get("status", "error"),
        "message": m.get("message", ""),
        "captured": captured,
        "capture_time": ct,
        "T2": T2,
        "capture_time_ratio": ct / T2 if captured and T2 > 0 else math.nan,
        "max_range": max_range,
        "max_range_bound": mr_bound,
        "max_range_ratio": max_range / mr_bound if mr_bound > 0 else math.nan,
        "delta_end": float(m.get("final_delta", math.nan)),
        "gamma_end": float(m.get("final_gamma", math.nan)),
        "min_range": min_range,
        "rho_min": rho_min,
        "min_range_ratio": min_range / rho_min if rho_min > 0 else math.nan,
        "safety_breached": bool(breached),
        **{k: float(m.get(k, math.nan)) for k in PHYSICAL_METRICS},
        "end_time": float(m.get("end_time", math.nan)),
        "warnings": m.get("warnings", ""),
        "wall_time_s": float(m.get("wall_time_s", math.nan)),
        **row_columns(sc, m, t.model),
        "unloaded_fraction": float(m.get("unloaded_fraction", math.nan)),
        "peak_wheel_load_ratio": float(m.get("peak_wheel_load_ratio", math.nan)),
        "peak_caster_load_fraction": float(m.get("peak_caster_load_fraction", math.nan)),
        "peak_contact_slip_m_s": float(m.get("peak_contact_slip_m_s", math.nan)),
        "contact_energy_injected_j": float(m.get("contact_energy_injected_j", math.nan)),
        "implausible": m.get("implausible", "") or "",
        **stl_columns(sc, m),
        **(team_columns(sc, m, ct) if team else {}),
    }


def team_bound(sc) -> float:
    """min_i T2_i (s) over the pursuers whose pair's theorem applies on the gains (the static
    check, pe_mujoco.theory.guarantees.static_applies); NaN where none does."""
    from pe_mujoco.theory.guarantees import static_applies, theorem_bounds
    from pe_mujoco.theory.team import min_t2

    if sc.role != "pursuit":
        return math.nan
    pairs = sc.pairs()
    bound, _ = min_t2([getattr(theorem_bounds(pr), "T2", None) for pr in pairs],
                      [static_applies(pr) for pr in pairs])  # fmt: skip
    return math.nan if bound is None else bound


def team_columns(sc, m: dict[str, Any], capture_time: float) -> dict[str, Any]:
    """:data:`TEAM_COLUMNS` of a row (a one-on-one row: N = 1, its own T2)."""
    by = m.get("captured_by")  # 0-based, -1: none (the kernels'); absent one-on-one
    if by is None:
        by = 1 if m.get("captured") else 0
    else:
        by = int(by) + 1 if int(by) >= 0 else 0
    bound = team_bound(sc)
    if not math.isfinite(bound):
        verdict = ""
    elif math.isfinite(capture_time):
        verdict = "held" if capture_time <= bound * (1 + 1e-9) else "broken"
    else:
        end = float(m.get("end_time", math.nan))
        verdict = "broken" if end >= bound else "undecided"
    return {
        "n_pursuers": sc.n_pursuers,
        "captured_by": by,
        "team_bound": bound,
        "team_capture_ratio": capture_time / bound if bound > 0 else math.nan,
        "team_guarantee": verdict,
        "team_min_range": float(m.get("team_min_range", m.get("min_range", math.nan))),
        "teammate_contacts": int(m.get("teammate_contacts", 0) or 0),
        "teammate_impulse_n_s": float(m.get("teammate_impulse_n_s", 0.0) or 0.0),
    }


def stl_columns(sc, m: dict[str, Any]) -> dict[str, Any]:
    """The STL columns (:data:`STL_COLUMNS`) of a row: the robustness at t = 0 of each of
    the scenario's STL properties on the run (rtamt, pe_mujoco.spec.stl; > 0 satisfied with
    that margin, < 0 violated, in the predicates' SI units), as a JSON list in the
    properties' order, and their minimum (< 0: at least one violated). NaN and "" where the
    scenario lists none or the run gave no series (an error)."""
    vals = [float(v) for v in m.get("stl") or []]
    if not sc.stl or len(vals) != len(sc.stl):
        return {"stl_robustness_min": math.nan, "stl_robustness": ""}
    return {"stl_robustness_min": min(vals), "stl_robustness": json.dumps(vals)}
