"""Did the guarantee survive? The theorem's hypotheses and verdicts on one run, and causes.

:func:`guarantees_block` is the ``guarantees`` block of ``summary.json`` (schema in the
README, section "summary.json"):

    theorem      "Theorem 2 (pursuit)" | "Theorem 3 (evasion)" | null (baseline laws)
    applies      true when the sufficient conditions hold on the gains AND the opponent
                 meets the theorem's assumptions (:func:`theorem_applies`); null for baselines
    assumptions_met, model_hypotheses
                 whether the run met the theorem's model (the agent's unicycle does what its
                 law commands): :func:`model_hypotheses`, each with the time it first failed
                 and the share of samples it failed in
    outcomes, counterexamples
                 per decided guarantee "held" | "assumption_failed" | "counterexample"
                 (controllers.verdicts.classify); the names of the counterexamples
    reasons      one line per failed hypothesis (empty when the theorem applies)
    hypotheses   {name: {holds, value, limit, margin, unit, detail}}
    verdicts     {guarantee: {kind, holds, within, margin, unit, worst_time,
                  first_violation_time, value, bound, relation, label, note}} (see
                  controllers.verdicts): ``holds`` is null where the theorem does not apply
                  (kind "comparison": the evaluated formula, not a guarantee)
    broken       names of the guarantees that did not hold (holds == false)
    exceeded     names of the comparisons whose evaluated bound was exceeded
    realisability  the law's peak demanded v and |omega| against the robot's envelope
    causes       {guarantee: {window: [t0, t1], effects: [{effect, value, unit, detail}]}} for
                 every verdict not within its bound: the physical effects measured in that
                 run between t = 0 and the first violation

Hypotheses checked on the run (both models): each sufficient condition of the theorem on
the gains (controllers.conditions); rho0 > rho_min (evasion, on the run's first sample); the
opponent's commanded |omega| <= omega_M and its commanded speed equal to the constant the law
assumes (exact up to ``COMMAND_TOL``); in MuJoCo also the opponent robot's realised yaw rate
and chassis speed, within ``REALISED_TOL`` (relative) of those limits, since a physical robot
tracks its command only approximately.

Effects named as causes (measured in the window, from what the robot did: the executed,
saturated command and the realised motion, never the law's unsaturated request): wheel
saturation of either robot (fraction of control steps), the motor torque limit (fraction
of steps at the limit), a start state outside the envelope (wheel speeds above the limit at
t = 0), chassis tilt (roll or pitch above ``TILT_NAMED_RAD``), lateral slip (peak sideways
axle speed, named above ``SLIP_NAMED_M_S``) and the lateral demand |v omega| of the
executed command against mu g, the agent's realised speed below its bound, unloaded wheels
(where the trajectory holds a plausibility series), actuation latency and pose noise (as
configured), a failed opponent hypothesis.
Nothing else is guessed: with none of these measured, the cause list says so.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.bounds import evasion_bounds, pursuit_bounds
from controllers.verdicts import (
    ExecutionTolerance,
    Hypothesis,
    Verdict,
    capture_verdict,
    classify,
    evasion_verdicts,
    execution_hypotheses,
    opponent_hypotheses,
    pursuit_verdicts,
)
from controllers.wheels import WheelGeometry, saturate_unicycle
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.registry import ENGINES, Engine
from pe_mujoco.spec.scenarios import Scenario
from pe_mujoco.spec.trajectory import Trajectory

#: Relative tolerance of the opponent-command hypotheses (floating-point resolution).
COMMAND_TOL = 1e-9
#: Relative tolerance of the opponent robot's realised yaw rate and speed (MuJoCo).
REALISED_TOL = 0.05
#: Peak sideways axle speed (m/s) above which lateral slip is named as a cause; soft-contact
#: creep in turns is 2-6.5 mm/s (README), so this is ~10x the contact model's floor.
SLIP_NAMED_M_S = 0.05
#: Roll or pitch (rad) above which chassis tilt is named: the casters sit 5 mm clear of the
#: floor at a 0.21 m half length, so about 0.024 rad tips the chassis onto one; 0.05 is twice.
TILT_NAMED_RAD = 0.05
G = 9.81  # m/s^2
#: How closely a MuJoCo agent must carry out its command for the theorem's model to count
#: as met (controllers.verdicts.ExecutionTolerance). Inside its envelope the robot tracks
#: the command to 1.0e-4 m/s and 1.2e-3 rad/s (the example pursuit-theorem2-random at
#: omega_M 0.05, k 1, v_e 0.5 m/s); the tolerance keeps a factor >= 15 over that; a skid is
#: a sideways axle speed above SLIP_NAMED_M_S.
EXECUTION_TOL = ExecutionTolerance(
    speed_abs=0.01, speed_rel=0.01, turn_abs=0.02, turn_rel=0.01, slip=SLIP_NAMED_M_S
)


def theorem_bounds(scenario: Scenario):
    """PursuitBounds / EvasionBounds (controllers.bounds) of the scenario's initial
    condition for the global law, else None (computed once per scenario)."""
    return scenario.derived("theorem_bounds", lambda: _theorem_bounds(scenario))


def _theorem_bounds(scenario: Scenario):
    if scenario.law.kind != "global":
        return None
    rho0, d0, g0 = scenario.initial_errors
    if scenario.role == "pursuit":
        return pursuit_bounds(
            rho0, d0, g0, scenario.pursuit_gains(), scenario.opponent.speed,
            scenario.omega_max, scenario.law.eta,
        )  # fmt: skip
    return evasion_bounds(
        rho0, d0, g0, scenario.evasion_gains(), scenario.opponent.speed,
        scenario.omega_max, scenario.law.eta,
    )  # fmt: skip


# --- the robot's envelope ------------------------------------------------------------------
@dataclass(frozen=True)
class Envelope:
    """What the default differential-drive robot can do (SI).

    top_speed = w_max r (m/s); turn_rate_limit = 2 w_max r / b (rad/s, on the spot); a
    command (v, omega) is inside iff (|v| + |omega| b/2)/r <= w_max (both wheels within the
    wheel-speed limit w_max, rad/s), with r the wheel radius and b the track (m).
    """

    wheel_speed_limit: float  # rad/s
    radius: float  # m
    track: float  # m
    torque_limit: float  # N m
    friction: float  # floor mu

    @property
    def top_speed(self) -> float:
        return self.wheel_speed_limit * self.radius

    @property
    def turn_rate_limit(self) -> float:
        return 2.0 * self.wheel_speed_limit * self.radius / self.track

    def wheel_demand(self, v, omega) -> np.ndarray:
        """Largest wheel speed (rad/s) that (v, omega) asks for."""
        return (np.abs(v) + 0.5 * self.track * np.abs(omega)) / self.radius

    def as_dict(self) -> dict[str, float]:
        return {
            "top_speed": self.top_speed,
            "turn_rate_limit": self.turn_rate_limit,
            "wheel_speed_limit": self.wheel_speed_limit,
            "wheel_radius": self.radius,
            "track": self.track,
            "torque_limit": self.torque_limit,
            "friction": self.friction,
        }


def robot_envelope(scenario: Scenario) -> Envelope:
    """The envelope of the scenario's robots: its ``mujoco`` options (limits, floor friction)
    and its robot's wheel radius and track (pe_mujoco.spec.robots)."""
    cfg = scenario.mujoco
    return Envelope(
        wheel_speed_limit=float(cfg.wheel_speed_limit_rad_s),
        radius=cfg.robot_spec.wheel_radius_m,
        track=cfg.robot_spec.track_m,
        torque_limit=float(cfg.torque_limit_nm),
        friction=float(cfg.floor_friction),
    )


# --- hypotheses ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Applicability:
    """Whether the theorem applies to a run, and why not."""

    theorem: str | None
    applies: bool | None
    hypotheses: tuple[Hypothesis, ...]

    @property
    def reasons(self) -> list[str]:
        return [h.detail for h in self.hypotheses if not h.holds]


def _roles(scenario: Scenario) -> tuple[str, str]:
    """(agent role, opponent role)."""
    if scenario.role == "pursuit":
        return C.PURSUER, C.EVADER
    return C.EVADER, C.PURSUER


def _cmd(traj: Trajectory, role: str) -> np.ndarray:
    return traj.cmd_pursuer if role == C.PURSUER else traj.cmd_evader


def _is_mujoco(traj: Trajectory) -> bool:
    return traj.meta.get("model") == Engine.MUJOCO


def _realised(traj: Trajectory, role: str) -> np.ndarray | None:
    """(N, 2) realised (v m/s along the heading, omega rad/s) of ``role`` where the model
    logs it (MuJoCo: the chassis; the wheel-limited kinematic unicycle: its executed
    command), else None (the ideal unicycle does its command exactly)."""
    ex = traj.extra
    v, w = ex.get(f"{role}_forward_speed_m_s"), ex.get(f"{role}_yaw_rate_rad_s")
    if v is None or w is None:
        return None
    return np.stack([np.asarray(v, float), np.asarray(w, float)], axis=1)


def executed_commands(scenario: Scenario, cmd: np.ndarray) -> np.ndarray:
    """(N, 2) the commands (v m/s, omega rad/s) after the MuJoCo robot's wheel-speed limit
    and saturation policy (its wheel layer's geometry; controllers.wheels.saturate_unicycle):
    what the robot is told, before its dynamics."""
    mj = scenario.mujoco
    geom = WheelGeometry(*mj.ik_geometry)
    w_max, pol = float(mj.wheel_speed_limit_rad_s), mj.saturation_policy
    cmd = np.asarray(cmd, dtype=float)
    out = np.empty_like(cmd)
    for i, (v, w) in enumerate(cmd):
        if math.isfinite(v) and math.isfinite(w):
            out[i, 0], out[i, 1], _ = saturate_unicycle(v, w, geom, w_max, pol)
        else:
            out[i] = v, w
    return out


def model_hypotheses(scenario: Scenario, traj: Trajectory) -> list[Hypothesis]:
    """The theorem's model assumption on the run (controllers.verdicts.execution_hypotheses):
    the agent does what its law commands. MuJoCo: wheel saturation, the torque limit,
    realised speed and yaw rate against the command (EXECUTION_TOL), the executed command's
    lateral demand against mu g and the measured slip. The wheel-limited kinematic unicycle:
    saturation and tracking. The ideal unicycle: none (it applies the command exactly)."""
    if scenario.conditions() is None:
        return []
    agent, _ = _roles(scenario)
    cmd = _cmd(traj, agent)
    ex = traj.extra
    sat = ex.get(f"{agent}_saturated")
    tq = mu_g = executed = slip = None
    if _is_mujoco(traj):
        env = robot_envelope(scenario)
        tau = ex.get(f"{agent}_wheel_torque_nm")
        if tau is not None:
            lim = env.torque_limit
            tq = np.any(np.abs(np.asarray(tau)) >= lim * (1 - 1e-6), axis=-1).astype(float)
        mu_g = env.friction * G
        executed = executed_commands(scenario, cmd)
        slip = ex.get(f"{agent}_lateral_slip_m_s")
    return execution_hypotheses(
        agent, traj.t, cmd, _realised(traj, agent), sat, tq, executed, mu_g, slip,
        EXECUTION_TOL,
    )  # fmt: skip


def theorem_applies(scenario: Scenario, traj: Trajectory) -> Applicability:
    """The theorem's hypotheses on the gains and on the realised run (module docstring)."""
    report = scenario.conditions()
    if report is None:
        return Applicability(None, None, ())
    hyps: list[Hypothesis] = [
        Hypothesis(c.name, bool(c.holds), None, None, None, "", f"{c.name}: {c.detail}")
        for c in report.conditions
        if c.name != "rho0 > rho_min"
    ]
    if scenario.role == "evasion":
        r0 = float(traj.rho[0])
        hyps.append(
            Hypothesis(
                "rho0 > rho_min",
                r0 > scenario.rho_min,
                r0,
                scenario.rho_min,
                r0 - scenario.rho_min,
                "m",
                f"rho0 = {r0:.4g} m vs rho_min = {scenario.rho_min:g} m",
            )
        )
    team = int(traj.meta.get("team_size", 1))
    if scenario.role == "evasion" and team > 1:
        rule = traj.meta.get("evader_rule", "nearest")
        hyps.append(Hypothesis(
            "one_pursuer", False, float(team), 1.0, 1.0 - team, "",
            f"the evader's law reacts to {team} pursuers (rule {rule!r}, controllers.team): "
            "Theorem 3 is stated for one pursuer, and no theorem covers several",
        ))  # fmt: skip
    _, opp = _roles(scenario)
    oc = _cmd(traj, opp)
    n = _samples_until_end(traj)
    hyps += opponent_hypotheses(
        oc[:n, 0], oc[:n, 1], scenario.opponent.speed, scenario.omega_max, COMMAND_TOL, "commanded"
    )
    if _is_mujoco(traj) and f"{opp}_yaw_rate_rad_s" in traj.extra:
        ex = traj.extra
        for h in opponent_hypotheses(
            ex[f"{opp}_forward_speed_m_s"][:n],
            ex[f"{opp}_yaw_rate_rad_s"][:n],
            scenario.opponent.speed,
            scenario.omega_max,
            REALISED_TOL,
            "realised",
        ):
            hyps.append(dataclasses.replace(h, name=h.name + "_realised"))
    applies = all(h.holds for h in hyps)
    return Applicability(report.theorem, applies, tuple(hyps))


def _samples_until_end(traj: Trajectory) -> int:
    """Samples of the run proper: all of them (the last one is the capture/breach sample)."""
    return len(traj.t)


# --- verdicts ------------------------------------------------------------------------------
def verdicts(scenario: Scenario, traj: Trajectory, bounds, applies: bool) -> dict[str, Verdict]:
    """Each guarantee of the theorem on the run (controllers.verdicts); ``bounds`` is the
    scenario's PursuitBounds / EvasionBounds (pe_mujoco.theory.summary.theorem_bounds) or None."""
    if bounds is None:
        return {}
    agent, _ = _roles(scenario)
    real = _realised(traj, agent)
    v = _cmd(traj, agent)[:, 0] if real is None else real[:, 0]
    note = (
        "on the commanded speed (the ideal unicycle applies it)"
        if real is None
        else "on the realised speed (the unicycle's executed command)"
    )
    tol = 0.0
    if real is not None and _is_mujoco(traj):
        e = EXECUTION_TOL
        tol = e.speed_abs + e.speed_rel * np.abs(_cmd(traj, agent)[:, 0])
        note = (
            "on the realised speed (chassis speed along its heading), judged within the "
            f"speed-tracking tolerance ({e.speed_abs:g} m/s + {e.speed_rel:g} |v_cmd|)"
        )
    dense = None
    if traj.dense is not None:
        key = f"{agent}_forward_speed_m_s"

        def dense(x):
            d = traj.dense(x)
            return {
                "rho": d["rho"],
                "reorientation_error": d["reorientation_error"],
                "speed": d[key] if key in d else d[f"cmd_{agent}"][:, 0],
            }

    if scenario.role == "pursuit":
        cap = traj.capture_time if traj.captured else None
        return pursuit_verdicts(
            bounds, traj.t, traj.rho, traj.reorientation_error, v, cap, applies,
            dense=dense, speed_note=note, speed_tolerance=tol,
        )  # fmt: skip
    return evasion_verdicts(
        bounds, traj.t, traj.rho, v, applies, dense=dense, speed_note=note, speed_tolerance=tol
    )


# --- realisability -------------------------------------------------------------------------
def realisability(scenario: Scenario, traj: Trajectory) -> dict[str, Any]:
    """Peak demanded (v, |omega|) of both robots against the envelope, time saturated."""
    env = robot_envelope(scenario)
    out: dict[str, Any] = {"envelope": env.as_dict()}
    agent, _ = _roles(scenario)
    for role in C.ROLES:
        cmd = _cmd(traj, role)
        wd = env.wheel_demand(cmd[:, 0], cmd[:, 1])
        i = int(np.argmax(np.abs(cmd[:, 1])))
        d = {
            "agent": role == agent,
            "peak_demanded_speed": float(np.max(np.abs(cmd[:, 0]))),
            "peak_demanded_turn_rate": float(np.abs(cmd[i, 1])),
            "peak_turn_rate_time": float(traj.t[i]),
            "peak_wheel_speed_demand": float(np.max(wd)),
            "outside_envelope_fraction": float(np.mean(wd > env.wheel_speed_limit * (1 + 1e-9))),
            "saturated_fraction": None,
        }
        sat = traj.extra.get(f"{role}_saturated")
        if sat is not None:
            d["saturated_fraction"] = float(np.mean(np.asarray(sat) > 0))
        out[role] = d
    return out


# --- causes --------------------------------------------------------------------------------
def _effect(effect: str, value: float, unit: str, detail: str) -> dict[str, Any]:
    return {"effect": effect, "value": float(value), "unit": unit, "detail": detail}


def causes(
    scenario: Scenario,
    traj: Trajectory,
    t_break: float,
    app: Applicability,
    model: list[Hypothesis] | None = None,
) -> dict[str, Any]:
    """The physical effects measured in [0, t_break] of a run (module docstring): what the
    robot did (its executed, saturated command and its realised motion), never the law's
    unsaturated request. ``model``: the run's model hypotheses (their failures in the
    window are listed too)."""
    ex = traj.extra
    win = traj.t <= t_break + 1e-12
    if not win.any():
        win[0] = True
    effects: list[dict[str, Any]] = []
    agent, opp = _roles(scenario)
    env = robot_envelope(scenario)
    cfg = traj.meta.get("mujoco_config", {}) or {}
    for role in (agent, opp):
        sat = ex.get(f"{role}_saturated")
        if sat is not None:
            f = float(np.mean(np.asarray(sat)[win] > 0))
            if f > 0:
                effects.append(
                    _effect(
                        f"{role} saturated",
                        100 * f,
                        "%",
                        f"{role} wheel commands saturated in {100 * f:.1f} % of the control steps",
                    )
                )
        tau = ex.get(f"{role}_wheel_torque_nm")
        if tau is not None:
            lim = float(cfg.get("torque_limit_nm", env.torque_limit))
            at = np.any(np.abs(np.asarray(tau)[win]) >= lim * (1 - 1e-6), axis=-1)
            f = float(np.mean(at))
            if f > 0:
                effects.append(
                    _effect(
                        f"{role} torque limit",
                        100 * f,
                        "%",
                        f"{role} motor at its {lim:g} N m limit in {100 * f:.1f} % of the steps",
                    )
                )
    for role in (agent, opp):
        w0 = ex.get(f"{role}_wheel_speed_rad_s")
        wlim = float(cfg.get("wheel_speed_limit_rad_s", env.wheel_speed_limit))
        if w0 is not None and float(np.max(np.abs(w0[0]))) > wlim * (1 + 1e-6):
            peak = float(np.max(np.abs(w0[0])))
            effects.append(
                _effect(
                    f"{role} started outside the envelope",
                    peak,
                    "rad/s",
                    f"{role} wheels at {peak:.4g} rad/s at t = 0 (limit "
                    f"{wlim:g} rad/s): the start state (start_at_speed) is "
                    "the law's unsaturated t = 0 command",
                )
            )
        rp = ex.get(f"{role}_roll_pitch_rad")
        if rp is not None:
            tilt = float(np.max(np.abs(np.asarray(rp)[win])))
            if tilt > TILT_NAMED_RAD:
                effects.append(
                    _effect(
                        f"{role} chassis tilt",
                        tilt,
                        "rad",
                        f"{role} roll or pitch up to {tilt:.3g} rad (a wheel "
                        "or caster off the ground)",
                    )
                )
    for role in (agent, opp):
        lat = ex.get(f"{role}_lateral_slip_m_s")
        if lat is None:
            continue
        peak = float(np.max(np.abs(np.asarray(lat)[win])))
        cmd = executed_commands(scenario, _cmd(traj, role)[win])
        demand = np.abs(cmd[:, 0] * cmd[:, 1])
        mu = float(cfg.get("floor_friction", env.friction))
        over = float(np.mean(demand > mu * G))
        if peak > SLIP_NAMED_M_S:
            effects.append(
                _effect(
                    f"{role} lateral slip",
                    peak,
                    "m/s",
                    f"{role} sideways axle speed up to {peak:.3g} m/s; the executed "
                    f"(saturated) command asked for |v omega| > mu g = {mu * G:.3g} m/s^2 in "
                    f"{100 * over:.1f} % of the steps",
                )
            )
        elif over > 0:
            effects.append(
                _effect(
                    f"{role} lateral demand above mu g",
                    100 * over,
                    "%",
                    f"|v omega| of the executed (saturated) command above mu g = "
                    f"{mu * G:.3g} m/s^2 in {100 * over:.1f} % of the steps (slip peak "
                    f"{peak:.3g} m/s)",
                )
            )
        for key, arr in ex.items():
            if key.startswith(role) and "unloaded" in key:
                f = float(np.mean(np.any(np.atleast_2d(np.asarray(arr)[win] > 0), axis=-1)))
                if f > 0:
                    effects.append(
                        _effect(
                            f"{role} unloaded wheel",
                            100 * f,
                            "%",
                            f"{key} in {100 * f:.1f} % of the steps",
                        )
                    )
    real = _realised(traj, agent)
    b = theorem_bounds(scenario)
    if real is not None and b is not None:
        v = real[win, 0]
        below = v < b.speed_min * (1 - 1e-9)
        if below.any():
            effects.append(
                _effect(
                    f"{agent} realised speed below the bound",
                    100 * float(np.mean(below)),
                    "%",
                    f"{agent}'s realised speed down to {float(np.min(v)):.3g} m/s, below "
                    f"{b.speed_min:.4g} m/s in {100 * float(np.mean(below)):.1f} % of the "
                    "samples",
                )
            )
    lat_steps = int(cfg.get("latency_steps", 0) or 0)
    if lat_steps:
        ms = 1000.0 * lat_steps / float(cfg.get("control_rate_hz", 100.0))
        effects.append(
            _effect(
                "latency",
                ms,
                "ms",
                f"actuation latency {lat_steps} control steps ({ms:g} ms), configured",
            )
        )
    for key, unit in (("pose_noise_m", "m"), ("heading_noise_rad", "rad")):
        s = float(cfg.get(key, 0.0) or 0.0)
        if s > 0:
            effects.append(_effect("noise", s, unit, f"{key} = {s:g} {unit} (std), configured"))
    for h in app.hypotheses:
        if h.name.startswith("opponent") and not h.holds:
            effects.append(_effect(f"hypothesis {h.name} fails", h.value or 0.0, h.unit, h.detail))
    return {
        "window": [0.0, float(t_break)],
        "effects": effects,
        "note": None if effects else "no measured physical effect in the window",
    }


# --- the block -----------------------------------------------------------------------------
def _judged(scenario: Scenario, traj: Trajectory, bounds):
    """(Applicability, {guarantee: classified Verdict}, model hypotheses) of a run: the one
    judgement behind the summary's block and a sweep row's columns."""
    app = theorem_applies(scenario, traj)
    vs = verdicts(scenario, traj, bounds, bool(app.applies))
    model = model_hypotheses(scenario, traj)
    return app, {k: classify(v, model) for k, v in vs.items()}, model


def guarantees_block(scenario: Scenario, traj: Trajectory, bounds) -> dict[str, Any]:
    """The ``guarantees`` block of summary.json (module docstring); ``bounds`` as in
    :func:`verdicts`."""
    app, vs, model = _judged(scenario, traj, bounds)
    block: dict[str, Any] = {
        "theorem": app.theorem,
        "applies": app.applies,
        "reasons": app.reasons,
        "hypotheses": {h.name: h.as_dict() for h in app.hypotheses},
        "assumptions_met": None if app.theorem is None else all(h.holds for h in model),
        "model_hypotheses": {h.name: h.as_dict() for h in model},
        "verdicts": {k: v.as_dict() for k, v in vs.items()},
        "broken": [k for k, v in vs.items() if v.holds is False],
        "outcomes": {k: v.outcome for k, v in vs.items() if v.outcome is not None},
        "counterexamples": [k for k, v in vs.items() if v.outcome == "counterexample"],
        "exceeded": [k for k, v in vs.items() if v.kind == "comparison" and v.within is False],
        "realisability": realisability(scenario, traj),
        "causes": {},
    }
    for k, v in vs.items():
        if v.within is False and v.first_violation_time is not None:
            block["causes"][k] = causes(scenario, traj, v.first_violation_time, app, model)
    return block


# --- where it shows: console lines ---------------------------------------------------------
def _num(x: float | None, unit: str) -> str:
    if x is None:
        return "n/a"
    d = 3 if unit in ("m", "m/s", "rad") else 2
    return f"{x:.{d}f}"


def _hyp_label(name: str) -> str:
    return name.replace("_", " ")


def assumption_text(v: dict[str, Any]) -> str:
    """The failed model hypotheses of a verdict, e.g. "pursuer wheel saturation from
    0.00 s, pursuer turn rate tracking from 0.01 s"; those first failing after the break
    are marked so."""
    parts = []
    for a in v.get("failed_assumptions") or ():
        when = f"{_hyp_label(a['name'])} from {a['first_failed_time']:.2f} s"
        if a.get("before_break") is False:
            when += " (after the break)"
        parts.append(when)
    return ", ".join(parts)


def outcome_text(v: dict[str, Any]) -> str:
    """A verdict's outcome in words: "held", "broken, assumption failed (...)",
    "COUNTEREXAMPLE (every model hypothesis held up to the break)", or, for a comparison,
    "exceeded (comparison, not a guarantee)"; "" where there is none."""
    o = v.get("outcome")
    if o == "held":
        return "held"
    if o == "assumption_failed":
        before = [a for a in v["failed_assumptions"] if a.get("before_break")]
        return "broken, assumption failed: " + assumption_text({"failed_assumptions": before})
    if o == "counterexample":
        later = assumption_text(v)
        return "COUNTEREXAMPLE (every model hypothesis held up to the break" + (
            f"; failed later: {later})" if later else ")"
        )
    if v.get("kind") == "comparison" and v.get("within") is False:
        return "exceeded (comparison, not a guarantee)"
    return ""


def resolution_text(v: dict[str, Any]) -> str:
    """ "dense" (located between the samples) or "at 0.01 s steps"; "" when unknown."""
    r = v.get("resolution_s")
    if r is None:
        return ""
    return "dense" if r == 0 else f"at {r:.3g} s steps"


def verdict_line(model: str, name: str, block: dict[str, Any]) -> str:
    """The console line of one verdict outside its bound (see :func:`verdict_lines`)."""
    v = block["verdicts"][name]
    rel = ">" if v["relation"] == "<=" else "<"
    what = outcome_text(v) or "broken"
    t = v["first_violation_time"] if v["worst_time"] is None else v["worst_time"]
    if v["value"] is None:
        line = f"{model}: {v['label']} {what}: {v.get('note') or ''}"
    else:
        line = (
            f"{model}: {v['label']} {what}: {_num(v['value'], v['unit'])} {rel} "
            f"{_num(v['bound'], v['unit'])} {v['unit']} at t = {t:.2f} s"
        )
        if resolution_text(v):
            line += f" ({resolution_text(v)})"
    c = block["causes"].get(name)
    if c is not None:
        parts = [_effect_text(e) for e in c["effects"]]
        line += "; " + (", ".join(parts) if parts else c["note"])
    return line


def verdict_lines(model: str, block: dict[str, Any]) -> list[str]:
    """One console line per broken guarantee (and per exceeded comparison when the theorem
    does not apply), e.g. "mujoco: max-range bound broken: 10.278 > 9.981 m at t = 4.10 s;
    pursuer saturated 5.7 %, lateral slip 1.63 m/s". An intact theorem gives one line."""
    if not block or block.get("theorem") is None:
        return []
    vs = block["verdicts"]
    lines = []
    failed = [(n, h) for n, h in (block.get("model_hypotheses") or {}).items() if not h["holds"]]
    if failed:
        lines.append(
            f"{model}: the run did not meet the model of {block['theorem']} (the agent does what "
            "its law commands): "
            + ", ".join(
                f"{_hyp_label(n)} from {h['first_failed_time']:.2f} s "
                f"({100 * h['failed_fraction']:.1f} % of the samples)"
                for n, h in failed
            )
        )
    lines += [verdict_line(model, name, block) for name in block["broken"] + block["exceeded"]]
    if block["applies"] and not block["broken"]:
        kept = [v for v in vs.values() if v["holds"] is True and v["margin"] is not None]
        measured = [v for v in kept if not v.get("tight_at_start")]
        if kept:
            tail = ""
            if measured:
                m = min(measured, key=lambda v: v["margin"] / max(abs(v["bound"] or 1.0), 1e-12))
                tail = f"tightest: {m['label']}, margin {_num(m['margin'], m['unit'])} {m['unit']}"
                if resolution_text(m):
                    tail += f", {resolution_text(m)}"
            ties = [v["label"] for v in kept if v.get("tight_at_start")]
            if ties:
                tail += ("; " if tail else "") + (
                    f"tight at t = 0 by construction: {', '.join(ties)}"
                )
            lines.append(
                f"{model}: {block['theorem']}: all {len(kept)} decided guarantees held ({tail})"
            )
    if block.get("counterexamples"):
        lines.append(
            f"{model}: COUNTEREXAMPLE to {block['theorem']}: "
            + ", ".join(vs[n]["label"] for n in block["counterexamples"])
            + " broken while every model hypothesis held up to the break"
        )
    return lines


def _effect_text(e: dict[str, Any]) -> str:
    if e["unit"] == "%":
        return f"{e['effect']} {e['value']:.1f} %"
    if e["effect"].endswith("lateral slip"):
        return f"{e['effect']} {e['value']:.2f} m/s"
    if e["effect"].startswith("hypothesis"):
        return e["effect"]
    return f"{e['effect']} {e['value']:.3g} {e['unit']}"


def hypothesis_line(name: str, blocks: dict[str, dict[str, Any] | None]) -> str | None:
    """One plain line when the theorem does not apply to the runs ``{model: block}``, with
    every reason once (the models it holds for in brackets when they differ); else None."""
    bad = {m: b for m, b in blocks.items() if b and b.get("theorem") and b["applies"] is False}
    if not bad:
        return None
    theorem = next(iter(bad.values()))["theorem"]
    reasons: dict[str, list[str]] = {}
    for m, b in bad.items():
        for r in b["reasons"]:
            reasons.setdefault(r, []).append(m)
    parts = [r if len(ms) == len(bad) else f"{r} [{', '.join(ms)}]" for r, ms in reasons.items()]
    return (
        f"warning: {name} ({', '.join(bad)}): {theorem} does not apply, its bounds are "
        f"comparisons, not guarantees: " + "; ".join(parts)
    )


# --- where it shows: tables ----------------------------------------------------------------
def verdict_cell(v: dict[str, Any] | None) -> str:
    """A verdict in a table: 'held (+0.38 m)', 'BROKEN (-1.67 m, first at 0.57 s)',
    '(within, +0.5 m)' / '(EXCEEDED, ...)' for a comparison, 'undecided', 'n/a'."""
    if v is None or v["kind"] == "unavailable":
        return "n/a"
    if v["within"] is None:
        return "undecided"
    m = f"{v['margin']:+.3g} {v['unit']}"
    if v.get("tight_at_start") and v["within"]:
        m = "tight at t = 0 by construction"
    elif v["within"] and v["margin"] < 0:
        m += ", within the tracking tolerance"
    if not v["within"]:
        m += f", first at {v['first_violation_time']:.3g} s"
    if resolution_text(v):
        m += f", {resolution_text(v)}"
    if v["kind"] == "comparison":
        return f"({'within' if v['within'] else 'EXCEEDED'}, {m})"
    if v["holds"]:
        return f"held ({m})"
    o = v.get("outcome")
    if o == "counterexample":
        return f"**COUNTEREXAMPLE** ({m})"
    if o == "assumption_failed":
        return f"BROKEN, assumption failed ({m}; {outcome_text(v).split(': ', 1)[1]})"
    return f"BROKEN ({m})"


def verdict_markdown(cases: dict[str, dict[str, dict[str, Any] | None]]) -> list[str]:
    """Markdown lines: per case (``{case: {model: guarantees block}}``) whether the theorem
    applies in each model, then one row per guarantee with each model's verdict; and the
    causes measured for each guarantee outside its bound."""
    models = sorted({m for blocks in cases.values() for m in blocks}, key=list(ENGINES).index)
    lines = [
        "| case | guarantee | " + " | ".join(models) + " |",
        "|---|---|" + "---|" * len(models),
    ]
    notes = []
    for case, blocks in cases.items():
        first = next((b for b in blocks.values() if b), None)
        if first is None or first.get("theorem") is None:
            lines.append(f"| {case} | (no theorem for this law) |" + " |" * len(models))
            continue
        app = []
        for m in models:
            b = blocks.get(m)
            app.append("n/a" if not b else ("applies" if b["applies"] else "does not apply"))
        lines.append(f"| {case} | {first['theorem']} | " + " | ".join(app) + " |")
        for name, v0 in first["verdicts"].items():
            cells = [
                verdict_cell((blocks.get(m) or {}).get("verdicts", {}).get(name)) for m in models
            ]
            lines.append(f"| | {v0['label']} | " + " | ".join(cells) + " |")
        for m in models:
            b = blocks.get(m) or {}
            if b.get("reasons"):
                notes.append(f"- {case} [{m}]: does not apply: " + "; ".join(b["reasons"]))
            for name, c in (b.get("causes") or {}).items():
                what = ", ".join(_effect_text(e) for e in c["effects"]) or c["note"]
                label = b["verdicts"][name]["label"]
                notes.append(
                    f"- {case} [{m}]: {label}: measured before t = {c['window'][1]:.3g} s: {what}"
                )
    return lines + ([""] + notes if notes else [])


# --- sweeps: verdict columns -----------------------------------------------------------------
#: The guarantees of each theorem, in table order (controllers.verdicts).
GUARANTEES = {
    "pursuit": (
        "capture_by_T2",
        "max_range",
        "range_majorant",
        "gamma_tilde_majorant",
        "gamma_tilde_bound",
        "speed_bounds",
    ),
    "evasion": ("range_minorant", "safety_margin", "speed_bounds"),
}
#: Sweep columns: whether the theorem applies; whether the run met the theorem's model
#: (``assumptions_met``, 1/0) and how many guarantees it broke while every model hypothesis
#: held (``counterexamples``), both empty where not measured; then per guarantee
#: ``<g>_holds`` (1 held, 0 broken, empty where the theorem does not apply or it was not
#: measured) and ``<g>_margin`` (signed, SI; where the theorem does not apply, the
#: comparison's margin).
GUARANTEE_COLUMNS = ("theorem_applies", "assumptions_met", "counterexamples") + tuple(
    f"{g}_{x}"
    for g in dict.fromkeys(GUARANTEES["pursuit"] + GUARANTEES["evasion"])
    for x in ("holds", "margin")
)


#: The per-robot series (``Trajectory.extra[f"{role}_{name}"]``,
#: pe_mujoco.engines.mujoco.series) a run's verdict columns read (:func:`run_verdicts`:
#: model_hypotheses, theorem_applies, verdicts); the causes read more (wheel speeds, tilt).
VERDICT_SERIES = (
    "saturated", "wheel_torque_nm", "lateral_slip_m_s", "forward_speed_m_s", "yaw_rate_rad_s",
)  # fmt: skip


def run_verdicts(scenario: Scenario, traj: Trajectory, judged: bool = True) -> dict[str, Any]:
    """A run's raw-result keys for its sweep row (:func:`row_columns`): ``verdicts``, each
    signal guarantee's {margin (SI), worst_time, first_violation_time (s or None), within}
    (capture by T2 comes from the row's scalars; undefined margins left out) and, with
    ``judged``, what the run's summary.json block says (the same judgement,
    :func:`guarantees_block` without its causes): ``applies`` (the gains, the opponent's
    command and, in MuJoCo, its realised motion), ``assumptions_met`` (every model hypothesis
    held) and ``counterexamples`` (names). Without ``judged`` (the ideal kinematic unicycle,
    whose rows take them from the model): ``verdicts`` only. {} for laws without a
    theorem."""
    b = theorem_bounds(scenario) if scenario.law.kind == "global" else None
    if b is None:
        return {}
    if judged:
        app, vs, model = _judged(scenario, traj, b)
    else:
        vs = verdicts(scenario, traj, b, True)
    out: dict[str, Any] = {"verdicts": {}}
    for name, v in vs.items():
        if name == "capture_by_T2" or v.margin is None or not math.isfinite(v.margin):
            continue
        out["verdicts"][name] = {
            "margin": float(v.margin),
            "worst_time": v.worst_time,
            "first_violation_time": v.first_violation_time,
            "within": v.first_violation_time is None,
        }
    if judged:
        out["applies"] = app.applies
        out["assumptions_met"] = all(h.holds for h in model)
        out["counterexamples"] = [k for k, v in vs.items() if v.outcome == "counterexample"]
    return out


def static_applies(scenario: Scenario) -> bool | None:
    """The hypotheses a sweep row can check without the run's series: the sufficient
    conditions, and the opponent strategy's turn-rate bound <= omega_M (strategies move at
    constant speed by construction). None for laws without a theorem."""
    return scenario.derived(
        "static_applies", lambda: _static_applies(scenario), start_free=scenario.role == "pursuit"
    )


def _static_applies(scenario: Scenario) -> bool | None:
    report = scenario.conditions()
    if report is None:
        return None
    opp = scenario.make_opponent()
    return bool(report.all_hold) and opp.omega_bound <= scenario.omega_max * (1 + COMMAND_TOL)


class StreamingVerdicts:
    """Signal verdicts of N episodes that share gains (a kinematic sweep batch), updated step
    by step from ``simulate_batch``'s observer: running worst margin, its time and the first
    violation, without keeping the series. Same comparisons as controllers.verdicts.

    The running state (worst margin, its time, first violation: three rows per guarantee)
    and the per-episode bounds are (rows, N) arrays; while the observer's ``idx`` stays the
    same array (simulate_batch passes the same one until an episode ends) they are worked on
    compacted over it, written back in one scatter when it changes and before results()."""

    def __init__(self, scenarios: list[Scenario]) -> None:
        from controllers.verdicts import NUMERIC_TOL

        self.tol = NUMERIC_TOL
        sc = scenarios[0]
        self.role = sc.role
        self.agent = sc.make_agent()
        bs = [self._bounds(s) for s in scenarios]
        self.ok = all(b is not None for b in bs)
        if not self.ok:
            return
        b0 = self.b0 = bs[0]
        n = len(scenarios)
        self.names = [g for g in GUARANTEES[self.role] if g != "capture_by_T2"]
        self.row = {g: i for i, g in enumerate(self.names)}
        G = len(self.names)
        self.state = np.full((3 * G, n), np.nan)  # worst margin, its time, first violation
        self.state[:G] = np.inf
        self.vmin, self.vmax = b0.speed_min, b0.speed_max
        if self.role == "pursuit":
            rho0 = np.array([b.rho0 for b in bs])
            T1 = np.array([np.nan if b.T1 is None else b.T1 for b in bs])
            L = (3.0 + 2.0 * b0.epsilon) * b0.evader_speed
            self.const = np.stack([
                T1,
                np.array([np.nan if b.T2 is None else b.T2 for b in bs]),
                rho0,
                rho0 + L * T1,  # the majorant's value at T1
                np.array([b.max_range for b in bs]),
                np.array([b.gamma_tilde0 for b in bs]),
                np.array([np.inf if b.max_gamma_tilde is None else b.max_gamma_tilde
                          for b in bs]),
            ])  # fmt: skip
        else:
            self.const = np.stack([
                np.array([np.nan if b.r_lower is None else b.r_lower for b in bs]),
                np.array([np.nan if b.T_eta is None else b.T_eta for b in bs]),
            ])  # fmt: skip
        self._idx = None
        self._cols: list | None = None  # state per episode, as floats, once results() asks

    @staticmethod
    def _bounds(s: Scenario):
        return theorem_bounds(s)

    def _switch(self, idx) -> None:
        self._flush()
        self._idx = idx
        self._c = self.state.take(idx, axis=1)  # 2x faster than [:, idx]
        self._k = self.const.take(idx, axis=1)

    def _flush(self) -> None:
        if self._idx is not None and self._cols is None:
            self.state[:, self._idx] = self._c

    def _update(self, t, M, scales) -> None:
        """Running worst (smallest) margin and its time, for every guarantee at once (M:
        margins (guarantees, n)); the first time a margin is below -NUMERIC_TOL * max(1,
        |its scale|): a violation. Non-finite margins are not measured."""
        G = len(self.names)
        c = self._c
        M = np.where(np.isfinite(M), M, np.inf)
        better = M < c[:G]
        np.copyto(c[:G], M, where=better)
        np.copyto(c[G : 2 * G], t, where=better)
        bad = M < -self.tol  # necessary: the threshold is at most -NUMERIC_TOL
        if bad.any():
            for i in np.flatnonzero(bad.any(axis=1)):
                thr = -self.tol * np.maximum(1.0, np.abs(scales[i]))
                first = (M[i] < thr) & np.isnan(c[2 * G + i])
                np.copyto(c[2 * G + i], t, where=first)

    def __call__(self, idx, t, rho, delta, gamma, cp, ce) -> None:
        if not self.ok:
            return
        if idx is not self._idx:
            self._switch(idx)
        self._cols = None  # results() reads the state again
        t = np.asarray(t, dtype=float)
        row = self.row
        M = np.empty((len(self.names), idx.size))  # margins, one row per guarantee
        scales: list = [None] * len(self.names)
        v = np.asarray((cp if self.role == "pursuit" else ce)[0], float)
        i = row["speed_bounds"]
        np.minimum(v - self.vmin, self.vmax - v, out=M[i])
        scales[i] = self.vmax
        if self.role == "pursuit":
            b = self.b0
            T1, T2, r0, r1, mr, gt0, mgt = self._k
            L = (3.0 + 2.0 * b.epsilon) * b.evader_speed
            q2 = 0.5 * b.epsilon * b.evader_speed
            rb = np.where(t < T1, r0 + L * t, r1 - q2 * (t - T1))
            rb = np.where(t <= T2, rb, np.nan)
            i = row["range_majorant"]
            np.subtract(rb, rho, out=M[i])
            scales[i] = rb
            i = row["max_range"]
            np.subtract(mr, rho, out=M[i])
            scales[i] = mr
            agt = np.abs(np.asarray(self.agent.reorientation_error(rho, delta, gamma)))
            i = row["gamma_tilde_majorant"]
            if b.k > 0:
                e = np.exp(-b.k * t)
                maj = e * gt0 + b.b / b.k * (1.0 - e)
                np.subtract(maj, agt, out=M[i])
                scales[i] = maj
            else:
                M[i] = np.inf  # no exponential majorant: not measured
            i = row["gamma_tilde_bound"]
            np.subtract(mgt, agt, out=M[i])
            scales[i] = mgt
        else:
            b = self.b0
            rl, Te = self._k
            grow = 0.5 * b.epsilon * b.pursuer_speed * np.maximum(t - Te, 0.0)
            lo = b.rho_min + rl + grow
            i = row["range_minorant"]
            np.subtract(rho, lo, out=M[i])
            scales[i] = lo
            # rho <= rho_min is a breach even at zero margin: count it below the tolerance
            m = rho - b.rho_min
            i = row["safety_margin"]
            M[i] = np.where(m <= 0, np.minimum(m, -2.0 * self.tol * max(1.0, b.rho_min)), m)
            scales[i] = b.rho_min
        self._update(t, M, scales)

    def results(self, i: int) -> dict[str, dict[str, float]]:
        """{guarantee: {margin, worst_time, first_violation_time, within}} of episode i."""
        if not self.ok:
            return {}
        if self._cols is None:
            self._flush()
            self._cols = self.state.T.tolist()
        G = len(self.names)
        col = self._cols[i]
        out = {}
        for j, g in enumerate(self.names):
            m = col[j]
            if not math.isfinite(m):
                continue
            tf = col[2 * G + j]
            out[g] = {
                "margin": float(m),
                "worst_time": float(col[G + j]),
                "first_violation_time": None if math.isnan(tf) else float(tf),
                "within": bool(math.isnan(tf)),
            }
        return out


def row_columns(
    scenario: Scenario, raw: dict[str, Any], model: str | None = None
) -> dict[str, Any]:
    """The guarantee columns (GUARANTEE_COLUMNS) of a sweep row from a worker's raw result:
    its ``verdicts`` where present (kinematic: streamed; MuJoCo: :func:`run_verdicts` on the
    run's series), else what the row's scalars decide (capture by T2, the max-range bound,
    the safety margin); the rest empty (not measured). ``theorem_applies``: the run's
    ``applies`` where the worker judged it (:func:`run_verdicts`), else
    :func:`static_applies`.

    ``assumptions_met`` / ``counterexamples``: the raw result's own (``assumptions_met``,
    ``counterexamples``: a worker that judged the run with :func:`run_verdicts`); else,
    for the ideal kinematic unicycle (``model`` "kinematic", no wheel limit), 1 and the
    number of broken guarantees (no model hypothesis can fail there, so every break is a
    counterexample); else empty.
    """
    out: dict[str, Any] = {c: math.nan for c in GUARANTEE_COLUMNS}
    applies = static_applies(scenario)
    if applies is not None and raw.get("applies") is not None:
        applies = bool(raw["applies"])
    out["theorem_applies"] = math.nan if applies is None else float(applies)
    if applies is None:
        return out
    b = theorem_bounds(scenario)
    got: dict[str, dict[str, Any]] = dict(raw.get("verdicts") or {})
    if scenario.role == "pursuit":
        captured = bool(raw.get("captured"))
        ct = float(raw["event_time"]) if captured else None
        end = float(raw.get("end_time", math.nan))
        v = capture_verdict(b.T2, ct, end if math.isfinite(end) else 0.0, applies)
        if v.within is not None:
            got["capture_by_T2"] = {"margin": v.margin, "within": v.within}
        mr = float(raw.get("max_range", math.nan))
        if "max_range" not in got and math.isfinite(mr) and math.isfinite(b.max_range):
            got["max_range"] = {"margin": b.max_range - mr, "within": mr <= b.max_range}
    else:
        mn = float(raw.get("min_range", math.nan))
        if "safety_margin" not in got and math.isfinite(mn):
            got["safety_margin"] = {"margin": mn - b.rho_min, "within": mn > b.rho_min}
    for g, v in got.items():
        out[f"{g}_margin"] = float(v["margin"])
        out[f"{g}_holds"] = float(v["within"]) if applies else math.nan
    if "assumptions_met" in raw:
        out["assumptions_met"] = float(bool(raw["assumptions_met"]))
        out["counterexamples"] = float(len(raw.get("counterexamples") or ()))
    elif model == Engine.KINEMATIC and not scenario.kinematic.wheel_limit and applies:
        out["assumptions_met"] = 1.0
        out["counterexamples"] = float(sum(not v["within"] for v in got.values()))
    return out
