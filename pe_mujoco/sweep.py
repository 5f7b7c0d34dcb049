"""Parameter sweeps: a TOML specification, its expansion into episodes, their execution and
one results table per sweep.

Specification (TOML; ``experiments/studies/*.toml`` are examples, their README documents
it too)::

    name = "slip"                      # names the sweep (default: the file's stem)
    description = "..."
    base = "pursuit-case2"             # built-in scenario or a scenario TOML (path relative
                                       # to the spec file)
    models = ["mujoco"]                # "kinematic" and/or "mujoco" (default ["kinematic"])
    seeds = [0, 1]                     # list, or an int n for 0..n-1 (default [0])

    [set]                              # fixed overrides of the base (dotted keys)
    capture_radius = 0.1
    "mujoco.pass_through" = true

    [grid]                             # Cartesian product of value lists
    "mujoco.floor_friction" = [0.05, 0.2, 1.0]
    "law.kind" = ["global", "half-global"]

    [random]                           # n seeded samples, each crossed with the grid
    n = 16
    seed = 0
    "ic.delta0" = { uniform = ["-pi", "pi"] }     # also loguniform = [lo, hi],
    "ic.gamma0" = { uniform = ["-pi", "pi"] }     # choice = [...], integers = [lo, hi]
                                                  # (inclusive), normal = [mean, std]
    [smoke]                            # what --smoke changes: seeds, set, grid, random
    seeds = [0]                        # (tables merged into the spec's)
    set = { t_final = 3.0 }
    random = { n = 2 }

Keys: every dotted scenario key (``law.k``, ``opponent.kind``, ``mujoco.floor_friction``,
``mujoco.low_friction_patches`` = [[cx, cy, half_x, half_y, mu], ...],
``mujoco.wheel_speed_limit_rad_s``, ``mujoco.torque_limit_nm``,
``mujoco.max_linear_acceleration``, ``mujoco.saturation_policy``,
``mujoco.control_rate_hz``, ``mujoco.ik_radius_scale``, ``mujoco.ik_track_scale``, ...; see
pe_mujoco.scenarios and pe_mujoco.mujoco_sim.MujocoConfig), plus these sweep keys:

    model                 "kinematic" | "mujoco" (as a grid or random key, instead of models)
    ic.rho0, ic.delta0, ic.gamma0, ic.theta_e
                          initial condition (m, rad): the evader at the origin with heading
                          theta_e, the pursuer at rho0 (cos lambda, sin lambda) with
                          lambda = delta0 - pi + theta_e and heading delta0 + theta_e - gamma0
                          (eq. (2)). Keys not given keep the base's value.
    episode.latency_steps, episode.pose_noise_m, episode.heading_noise_rad
                          actuation latency (control steps) and pose-measurement noise
                          (m, rad), MuJoCo only (pe_mujoco.batch_mujoco.EpisodeOptions)
    gains.preset          "conservative": the agent's c0, c, k, eta from
                          controllers.conditions.conservative_{pursuit,evasion}_gains (so
                          Theorem 2/3 hold and T2 exists); "as-is" (default) keeps them
    gains.margin          the conservative gains' margin (> 1, default 1.5)

Episode identity: the first 16 hex digits of the SHA-256 of the resolved scenario, model,
episode options and seed (canonical JSON). Results go to ``DIR/results.csv``, one row per
episode, appended (and flushed) as each task finishes; running the same sweep again skips
the episodes already in the table (a torn last line from a killed run is dropped), so an
interrupted sweep loses nothing finished and repeats nothing. ``DIR/results.parquet``
(pyarrow) is written from it at the end. Columns: :data:`PARAM_COLUMNS`, one ``p:<key>``
column per swept key, then :data:`METRIC_COLUMNS`.

Execution: kinematic episodes that differ only in their initial poses run together in
:func:`pe_mujoco.kinematic.simulate_batch`; MuJoCo episodes that share a compiled model run
together in :func:`pe_mujoco.batch_mujoco.run_batch`; these tasks go to a local process
pool (default: all cores) or, with ``backend="ray"``, to Ray tasks. An episode that raises,
or whose simulation diverges, is recorded with its status and message and the sweep goes on.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import time
import tomllib
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pe_mujoco.scenarios import (
    ScenarioError,
    apply_overrides,
    load_scenario_dict,
    scenario_from_dict,
    to_float,
)

MODELS = ("kinematic", "mujoco")
SWEEP_SECTIONS = ("ic", "episode", "gains")
IC_KEYS = ("ic.rho0", "ic.delta0", "ic.gamma0", "ic.theta_e")
EPISODE_KEYS = ("episode.latency_steps", "episode.pose_noise_m", "episode.heading_noise_rad")
GAINS_KEYS = ("gains.preset", "gains.margin")
GAIN_PRESETS = ("as-is", "conservative")
DISTRIBUTIONS = ("uniform", "loguniform", "choice", "integers", "normal")
SPEC_KEYS = ("name", "description", "base", "models", "seeds", "set", "grid", "random", "smoke")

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
    "peak_lateral_slip_m_s", "saturated_fraction", "peak_wheel_torque_nm",
    "end_time", "warnings", "wall_time_s",
)  # fmt: skip
_STR_COLUMNS = {
    "episode_id", "sweep", "model", "role", "law", "opponent", "saturation_policy",
    "status", "message", "warnings",
}  # fmt: skip
_BOOL_COLUMNS = {"captured", "safety_breached", "conditions_hold"}
_INT_COLUMNS = {"seed", "latency_steps"}


# --- specification ----------------------------------------------------------------------
@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep specification (see module docstring)."""

    name: str
    base: str
    models: tuple[str, ...] = ("kinematic",)
    seeds: tuple[int, ...] = (0,)
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list] = field(default_factory=dict)
    random_n: int = 0
    random_seed: int = 0
    random: dict[str, dict] = field(default_factory=dict)
    description: str = ""
    source: str = ""

    @property
    def axes(self) -> tuple[str, ...]:
        """Keys that vary between episodes (the ``p:`` columns)."""
        keys = list(self.grid) + [k for k in self.random if k not in self.grid]
        if len(self.models) > 1 and "model" not in keys:
            keys.append("model")
        if len(self.seeds) > 1:
            keys.append("seed")
        return tuple(keys)


def _check_key(key: str, where: str) -> None:
    if key in ("model", "seed"):
        return
    parts = key.split(".")
    if parts[0] in SWEEP_SECTIONS:
        allowed = {"ic": IC_KEYS, "episode": EPISODE_KEYS, "gains": GAINS_KEYS}[parts[0]]
        if key not in allowed:
            raise ScenarioError(f"{where}: unknown sweep key {key!r}: allowed {', '.join(allowed)}")


def _seeds(value, where: str) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ScenarioError(f"{where}seeds={value!r}: allowed an integer >= 1 or a list")
        return tuple(range(value))
    if (
        isinstance(value, list)
        and value
        and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)
    ):
        return tuple(value)
    raise ScenarioError(f"{where}seeds={value!r}: allowed an integer n >= 1 or a list of ints >= 0")


def parse_spec(data: dict[str, Any], name: str = "sweep", source: str = "", smoke=False):
    """A :class:`SweepSpec` from the TOML dict; ``smoke`` applies its [smoke] table."""
    for key in data:
        if key not in SPEC_KEYS:
            raise ScenarioError(f"sweep spec: unknown key {key!r}: allowed {', '.join(SPEC_KEYS)}")
    if "base" not in data:
        raise ScenarioError("sweep spec: missing required key 'base' (a scenario name or file)")
    data = dict(data)
    if smoke:
        sm = data.get("smoke", {})
        if not isinstance(sm, dict):
            raise ScenarioError("sweep spec: [smoke] must be a table")
        for key, value in sm.items():
            if key not in ("seeds", "set", "grid", "random", "models"):
                raise ScenarioError(
                    f"sweep spec: unknown key smoke.{key}: allowed seeds, set, grid, random, models"
                )
            if isinstance(value, dict):
                data[key] = {**data.get(key, {}), **value}
            else:
                data[key] = value
    models = data.get("models", ["kinematic"])
    if isinstance(models, str):
        models = [models]
    if not models or any(m not in MODELS for m in models):
        raise ScenarioError(f"sweep spec: models={models!r}: allowed a list of {', '.join(MODELS)}")
    fixed = dict(data.get("set", {}))
    grid = dict(data.get("grid", {}))
    rnd = dict(data.get("random", {}))
    for tbl, label in ((fixed, "set"), (grid, "grid"), (rnd, "random")):
        if not isinstance(tbl, dict):
            raise ScenarioError(f"sweep spec: [{label}] must be a table")
    for key, values in grid.items():
        _check_key(key, "grid")
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"grid.{key}={values!r}: expected a non-empty list of values")
    for key in fixed:
        _check_key(key, "set")
    n = rnd.pop("n", 0)
    rseed = rnd.pop("seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ScenarioError(f"random.n={n!r}: allowed an integer >= 0")
    if isinstance(rseed, bool) or not isinstance(rseed, int) or rseed < 0:
        raise ScenarioError(f"random.seed={rseed!r}: allowed an integer >= 0")
    for key, dist in rnd.items():
        _check_key(key, "random")
        if not (isinstance(dist, dict) and len(dist) == 1 and next(iter(dist)) in DISTRIBUTIONS):
            raise ScenarioError(
                f"random.{key}={dist!r}: expected one of "
                + ", ".join(f"{{{d} = [...]}}" for d in DISTRIBUTIONS)
            )
    if rnd and n == 0:
        raise ScenarioError("random: distributions given but random.n = 0: allowed n >= 1")
    base = str(data["base"])
    if source and (base.endswith(".toml") or os.sep in base):
        p = Path(base)
        if not p.is_absolute():
            base = str((Path(source).parent / p).resolve())
    return SweepSpec(
        name=str(data.get("name", name)),
        base=base,
        models=tuple(models),
        seeds=_seeds(data.get("seeds", [0]), ""),
        fixed=fixed,
        grid=grid,
        random_n=n if rnd else 0,
        random_seed=rseed,
        random=rnd,
        description=str(data.get("description", "")),
        source=source,
    )


def load_spec(path: str | Path, smoke: bool = False) -> SweepSpec:
    """Read and parse a sweep TOML file."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"sweep spec {str(p)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{p}: malformed TOML: {e}") from None
    return parse_spec(data, name=p.stem, source=str(p), smoke=smoke)


def _sample(key: str, dist: dict, rng: np.random.Generator):
    kind, args = next(iter(dist.items()))
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ScenarioError(f"random.{key}: choice needs a non-empty list")
        return args[int(rng.integers(len(args)))]
    if not isinstance(args, list) or len(args) != 2:
        raise ScenarioError(f"random.{key}: {kind} needs [a, b]")
    a, b = (to_float(f"random.{key}", x) for x in args)
    if kind == "uniform":
        return float(rng.uniform(a, b))
    if kind == "loguniform":
        if not 0 < a <= b:
            raise ScenarioError(f"random.{key}: loguniform needs 0 < lo <= hi, got {args!r}")
        return float(math.exp(rng.uniform(math.log(a), math.log(b))))
    if kind == "integers":
        return int(rng.integers(int(a), int(b) + 1))
    return float(rng.normal(a, b))


def expand_params(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every episode's swept parameters {key: value} (grid x random samples x seeds x
    models), in a stable order."""
    rng = np.random.default_rng(spec.random_seed)
    samples = [
        {k: _sample(k, d, rng) for k, d in spec.random.items()} for _ in range(spec.random_n)
    ] or [{}]
    keys = list(spec.grid)
    grid_points = [
        dict(zip(keys, vals, strict=True)) for vals in itertools.product(*spec.grid.values())
    ]
    out = []
    for model in spec.models:
        for gp in grid_points:
            for smp in samples:
                for seed in spec.seeds:
                    p = {"model": model, **gp, **smp, "seed": seed}
                    out.append(p)
    return out


# --- resolving one episode ------------------------------------------------------------------
@dataclass
class EpisodeTask:
    """One resolved episode: what a worker needs (picklable)."""

    episode_id: str
    model: str
    scenario: Any  # pe_mujoco.scenarios.Scenario
    seed: int
    options: Any  # pe_mujoco.batch_mujoco.EpisodeOptions (mujoco) or None
    config: Any = None  # MujocoConfig (mujoco)
    theta_e: float = 0.0


def _json_default(o):
    if isinstance(o, tuple):
        return list(o)
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    return repr(o)


def episode_id(scenario_dict: dict, model: str, options: dict, seed: int) -> str:
    """Stable identity of an episode: hash of its resolved parameters and seed."""
    d = dict(scenario_dict)
    d.pop("name", None)
    d.pop("description", None)
    payload = json.dumps(
        {"scenario": d, "model": model, "episode": options, "seed": seed},
        sort_keys=True,
        default=_json_default,
        separators=(",", ":"),
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


class Resolver:
    """Turns swept parameters into :class:`EpisodeTask` (caches the base scenario dict)."""

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.base = load_scenario_dict(spec.base)
        self.base["name"] = spec.name

    def __call__(self, params: dict[str, Any]) -> EpisodeTask:
        spec = self.spec
        merged = {**spec.fixed, **params}
        model = merged.pop("model")
        seed = merged.pop("seed")
        if model not in MODELS:
            raise ScenarioError(f"model={model!r}: allowed {', '.join(MODELS)}")
        ic = {k: merged.pop(k) for k in IC_KEYS if k in merged}
        ep = {k.split(".")[1]: merged.pop(k) for k in EPISODE_KEYS if k in merged}
        preset = merged.pop("gains.preset", "as-is")
        margin = merged.pop("gains.margin", 1.5)
        overrides = dict(merged)
        overrides["seed"] = seed
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = apply_overrides(self.base, overrides)
            sc = scenario_from_dict(data, spec.name)
            theta_e = sc.evader.theta
            if ic:
                rho0, d0, g0 = sc.initial_errors
                rho0 = to_float("ic.rho0", ic.get("ic.rho0", rho0))
                d0 = to_float("ic.delta0", ic.get("ic.delta0", d0))
                g0 = to_float("ic.gamma0", ic.get("ic.gamma0", g0))
                theta_e = to_float("ic.theta_e", ic.get("ic.theta_e", theta_e))
                if not rho0 > 0:
                    raise ScenarioError(f"ic.rho0={rho0!r} is out of range: allowed rho0 > 0 (m)")
                lam = d0 - math.pi + theta_e
                data["evader"] = {"x": 0.0, "y": 0.0, "theta": theta_e}
                data["pursuer"] = {
                    "x": rho0 * math.cos(lam),
                    "y": rho0 * math.sin(lam),
                    "theta": d0 + theta_e - g0,
                }
            if preset not in GAIN_PRESETS:
                raise ScenarioError(f"gains.preset={preset!r}: allowed {', '.join(GAIN_PRESETS)}")
            if preset == "conservative":
                data["law"] = {
                    **data.get("law", {}),
                    **_conservative(sc, to_float("gains.margin", margin)),
                }
            sc = scenario_from_dict(data, spec.name)
        options = None
        config = None
        if model == "mujoco":
            from pe_mujoco.batch_mujoco import EpisodeOptions
            from pe_mujoco.mujoco_sim import MujocoConfig

            try:
                options = EpisodeOptions(**ep)
                config = MujocoConfig.from_dict(sc.mujoco)
                config.substeps()
            except TypeError as e:
                raise ScenarioError(f"episode options: {e}") from None
        elif any(v for v in ep.values()):
            raise ScenarioError(
                f"episode.{next(k for k, v in ep.items() if v)}: latency and pose noise apply "
                "to model 'mujoco' only: allowed 0 for model 'kinematic'"
            )
        opt_dict = dataclasses.asdict(options) if options is not None else {}
        eid = episode_id(sc.to_dict(), model, opt_dict, seed)
        return EpisodeTask(eid, model, sc, seed, options, config, float(theta_e))


def _conservative(sc, margin: float) -> dict[str, float]:
    from controllers.conditions import (
        conservative_evasion_gains,
        conservative_pursuit_gains,
        eta_conservative,
    )

    eps = sc.law.epsilon
    try:
        if sc.role == "pursuit":
            g = conservative_pursuit_gains(eps, sc.opponent.speed, sc.omega_max, margin)
        else:
            g = conservative_evasion_gains(eps, sc.opponent.speed, sc.omega_max, sc.rho_min, margin)
    except ValueError as e:
        raise ScenarioError(f"gains.preset='conservative': {e}") from None
    return {"c0": g.c0, "c": g.c, "k": g.k, "eta": eta_conservative(eps)}


def resolve(spec: SweepSpec) -> list[EpisodeTask]:
    """All episodes of ``spec``, resolved and validated (the first bad one raises)."""
    r = Resolver(spec)
    tasks, seen = [], set()
    for p in expand_params(spec):
        try:
            t = r(p)
        except ValueError as e:
            shown = {k: v for k, v in p.items() if k in spec.axes or k == "model"}
            raise ScenarioError(f"sweep {spec.name!r}, episode {shown}: {e}") from None
        if t.episode_id not in seen:  # identical episodes (e.g. a repeated grid value) once
            seen.add(t.episode_id)
            tasks.append((p, t))
    return tasks


# --- rows --------------------------------------------------------------------------------------
def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    return json.dumps(v, default=_json_default)


def param_row(spec: SweepSpec, params: dict[str, Any], t: EpisodeTask) -> dict[str, Any]:
    """The resolved-parameter part of a row."""
    sc = t.scenario
    rho0, d0, g0 = sc.initial_errors
    mj = sc.mujoco or {}
    if t.config is not None:
        cfg = dataclasses.asdict(t.config)
        patches = t.config.low_friction_patches
    else:
        from pe_mujoco.mujoco_sim import MujocoConfig

        cfg = {f.name: f.default for f in dataclasses.fields(MujocoConfig)}
        cfg.update({k: v for k, v in mj.items() if k in cfg})
        patches = ()
    rc = sc.capture_radius
    if t.model == "mujoco":
        rc = max(rc, t.config.min_capture_radius)
    report = sc.conditions()
    ep = dataclasses.asdict(t.options) if t.options is not None else {}
    row = {
        "episode_id": t.episode_id, "sweep": spec.name, "model": t.model, "seed": t.seed,
        "role": sc.role, "law": sc.law.kind, "opponent": sc.opponent.kind,
        "rho0": rho0, "delta0": d0, "gamma0": g0, "theta_e": t.theta_e,
        "capture_radius": rc, "t_final": sc.t_final,
        "epsilon": sc.law.epsilon, "c0": sc.law.c0, "c": sc.law.c, "k": sc.law.k,
        "conditions_hold": bool(report.all_hold) if report is not None else False,
        "floor_friction": cfg["floor_friction"],
        "patch_friction": min((p.friction for p in patches), default=math.nan),
        "wheel_speed_limit_rad_s": cfg["wheel_speed_limit_rad_s"],
        "torque_limit_nm": cfg["torque_limit_nm"],
        "saturation_policy": cfg["saturation_policy"],
        "control_rate_hz": cfg["control_rate_hz"],
        "max_linear_acceleration": _num(cfg["max_linear_acceleration"]),
        "max_angular_acceleration": _num(cfg["max_angular_acceleration"]),
        "ik_radius_scale": cfg["ik_radius_scale"], "ik_track_scale": cfg["ik_track_scale"],
        "latency_steps": ep.get("latency_steps", 0), "pose_noise_m": ep.get("pose_noise_m", 0.0),
        "heading_noise_rad": ep.get("heading_noise_rad", 0.0),
    }  # fmt: skip
    for key in spec.axes:
        row[f"p:{key}"] = _fmt(params.get(key, t.seed if key == "seed" else t.model))
    return row


def _num(x) -> float:
    return math.nan if x is None else float(x)


def _bounds(sc) -> tuple[float, float]:
    """(T2, max-range bound) where the theorem's conditions hold, else NaN."""
    from pe_mujoco.summary import theorem_bounds

    if sc.role != "pursuit" or sc.law.kind != "global":
        return math.nan, math.nan
    report = sc.conditions()
    if report is None or not report.all_hold:
        return math.nan, math.nan
    b = theorem_bounds(sc)
    T2 = math.nan if b.T2 is None else float(b.T2)
    mr = float(b.max_range) if math.isfinite(b.max_range) else math.nan
    return T2, mr


def metric_row(t: EpisodeTask, m: dict[str, Any]) -> dict[str, Any]:
    """The metrics part of a row, from a worker's raw result ``m``."""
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
        "peak_lateral_slip_m_s": float(m.get("peak_lateral_slip_m_s", math.nan)),
        "saturated_fraction": float(m.get("saturated_fraction", math.nan)),
        "peak_wheel_torque_nm": float(m.get("peak_wheel_torque_nm", math.nan)),
        "end_time": float(m.get("end_time", math.nan)),
        "warnings": m.get("warnings", ""),
        "wall_time_s": float(m.get("wall_time_s", math.nan)),
    }


# --- workers ------------------------------------------------------------------------------------
def _error_result(e: BaseException) -> dict[str, Any]:
    msg = f"{type(e).__name__}: {e}".replace("\n", " ")
    return {"status": "error", "message": msg[:500], "captured": False}


def _run_kinematic(tasks: list[EpisodeTask]) -> list[dict[str, Any]]:
    from pe_mujoco.kinematic import simulate_batch

    t0 = time.perf_counter()
    sc = tasks[0].scenario
    P = np.array([t.scenario.pursuer.as_tuple() for t in tasks])
    E = np.array([t.scenario.evader.as_tuple() for t in tasks])
    with np.errstate(all="ignore"):
        b = simulate_batch(sc, P, E)
    wall = (time.perf_counter() - t0) / len(tasks)
    out = []
    for i in range(len(tasks)):
        finite = np.isfinite(b.final_errors[i]).all()
        if b.captured[i]:
            status = "captured"
        elif b.breached[i]:
            status = "safety_breach"
        elif not finite:
            status = "diverged"
        else:
            status = "time_limit"
        end = b.capture_time[i] if b.captured[i] else sc.t_final
        out.append(
            {
                "status": status,
                "message": "non-finite state" if status == "diverged" else "",
                "captured": bool(b.captured[i]),
                "event_time": float(b.capture_time[i]),
                "end_time": float(end),
                "min_range": float(b.min_range[i]),
                "max_range": float(b.max_range[i]),
                "final_rho": float(b.final_errors[i, 0]),
                "final_delta": float(b.final_errors[i, 1]),
                "final_gamma": float(b.final_errors[i, 2]),
                "wall_time_s": wall,
            }
        )
    return out


def _run_mujoco(tasks: list[EpisodeTask], nthread: int) -> list[dict[str, Any]]:
    from pe_mujoco.batch_mujoco import BatchEpisode, run_batch

    eps = [BatchEpisode(t.scenario, t.config, t.options, t.seed) for t in tasks]
    return run_batch(eps, nthread=nthread)


def run_task(task: tuple[str, list[EpisodeTask], int]) -> list[tuple[str, dict]]:
    """Run one task (model, episodes that batch together, threads); [(episode_id, raw)].

    A batch that raises is retried one episode at a time so that only the episode at fault
    is recorded as an error."""
    model, eps, nthread = task

    def run(group):
        if model == "kinematic":
            return _run_kinematic(group)
        return _run_mujoco(group, nthread)

    try:
        res = run(eps)
    except Exception:  # noqa: BLE001 - isolate the failing episode below
        res = []
        for t in eps:
            try:
                res.extend(run([t]))
            except Exception as e:  # noqa: BLE001 - recorded in the table
                res.append(_error_result(e))
    return [(t.episode_id, r) for t, r in zip(eps, res, strict=True)]


def make_tasks(
    episodes: list[EpisodeTask], workers: int, mujoco_chunk: int = 64, kinematic_chunk: int = 2000
) -> list[tuple[str, list[EpisodeTask], int]]:
    """Group episodes that can batch together, then cut the groups into tasks."""
    from pe_mujoco.batch_mujoco import model_key

    groups: dict[Any, list[EpisodeTask]] = {}
    for t in episodes:
        if t.model == "kinematic":
            d = t.scenario.to_dict()
            for k in ("pursuer", "evader", "name", "description", "mujoco"):
                d.pop(k)
            key = ("kinematic", json.dumps(d, sort_keys=True, default=_json_default))
        else:
            key = ("mujoco", model_key(t.config))
        groups.setdefault(key, []).append(t)
    tasks = []
    n_total = len(episodes)
    for key, group in groups.items():
        if key[0] == "mujoco":
            # episodes with the same laws next to each other: fewer law groups per step
            group = sorted(group, key=lambda t: (repr(t.scenario.make_agent()), t.episode_id))
            per = max(1, min(mujoco_chunk, math.ceil(n_total / max(1, workers) / 2)))
        else:
            per = kinematic_chunk
        for i in range(0, len(group), per):
            tasks.append((key[0], group[i : i + per], 1))
    return tasks


# --- the results table ------------------------------------------------------------------------
class ResultsTable:
    """``DIR/results.csv``: appended row by row, resumable (see module docstring)."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = Path(path)
        self.columns = columns
        self.done: set[str] = set()
        self.write_seconds = 0.0
        # pyarrow formats the rows (see _csv_rows); its one-off import (~0.1-0.2 s) is paid
        # here, once per sweep, not counted in write_seconds, which measures per-row cost.
        import pyarrow.csv  # noqa: F401

        if self.path.exists():
            self._recover()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(columns)

    def _recover(self) -> None:
        raw = self.path.read_bytes()
        if raw and not raw.endswith(b"\n"):  # torn last line of a killed run
            raw = raw[: raw.rfind(b"\n") + 1]
            with open(self.path, "wb") as f:
                f.write(raw)
        reader = csv.reader(io.StringIO(raw.decode()))
        header = next(reader, None)
        if header != self.columns:
            raise ScenarioError(
                f"{self.path}: written by a different sweep specification (its columns "
                "differ): allowed the same spec to resume, or another --out directory"
            )
        i = self.columns.index("episode_id")
        for row in reader:
            if len(row) == len(self.columns):
                self.done.add(row[i])

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        t0 = time.perf_counter()
        rows = list(rows)
        text = _csv_rows(rows, self.columns)
        self.done.update(r["episode_id"] for r in rows)
        with open(self.path, "a", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        self.write_seconds += time.perf_counter() - t0


def _csv_rows(rows: list[dict[str, Any]], columns: list[str]) -> str:
    """CSV text (no header) of ``rows``, column by column.

    Typed columns (all floats, all bools, all ints) go through pyarrow's vectorised CSV
    writer, NaN as an empty cell, bools as true/false; anything else is formatted by
    :func:`_cell`. Formatting row by row in Python cost ~3 % of a 10,000-episode kinematic
    sweep; this keeps writing under 1 %.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv

    arrays = []
    for c in columns:
        vals = [r.get(c, "") for r in rows]
        kinds = {type(v) for v in vals}
        if kinds == {float}:
            arrays.append(pa.array(vals, type=pa.float64(), from_pandas=True))
        elif kinds == {bool}:
            arrays.append(pa.array(vals, type=pa.bool_()))
        elif kinds == {int}:
            arrays.append(pa.array(vals, type=pa.int64()))
        else:
            arrays.append(pa.array(_column_cells(vals), type=pa.string()))
    buf = io.BytesIO()
    table = pa.Table.from_arrays(arrays, names=columns)
    pacsv.write_csv(table, buf, pacsv.WriteOptions(include_header=False))
    return buf.getvalue().decode()


def _column_cells(vals: list) -> list[str]:
    if all(type(v) is float for v in vals):
        return [repr(v) if v == v else "" for v in vals]
    if all(type(v) is str for v in vals):
        return vals
    return [_cell(v) for v in vals]


def _cell(v) -> str:
    t = type(v)
    if t is float:
        return repr(v) if v == v else ""
    if t is str:
        return v
    if t is bool:
        return "true" if v else "false"
    if isinstance(v, float | np.floating):
        return repr(float(v)) if v == v else ""
    return str(v)


def read_results(path: str | Path) -> dict[str, np.ndarray]:
    """A results table (``DIR`` or its ``results.csv``) as {column: numpy array}: floats
    (NaN for empty), bools, ints, strings."""
    p = Path(path)
    if p.is_dir():
        p = p / "results.csv"
    if not p.is_file():
        raise ScenarioError(f"no results table at {str(p)!r}: run 'pe-mujoco sweep' first")
    with open(p, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None) or []
        rows = [r for r in reader if len(r) == len(header)]
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        vals = [r[j] for r in rows]
        if name in _STR_COLUMNS:
            cols[name] = np.array(vals, dtype=object)
        elif name in _BOOL_COLUMNS:
            cols[name] = np.array([v == "true" for v in vals], dtype=bool)
        elif name in _INT_COLUMNS:
            cols[name] = np.array([int(v) if v else -1 for v in vals], dtype=int)
        else:
            try:
                cols[name] = np.array([float(v) if v else math.nan for v in vals])
            except ValueError:
                cols[name] = np.array(vals, dtype=object)
    return cols


def write_parquet(directory: str | Path) -> Path | None:
    """``DIR/results.parquet`` from ``DIR/results.csv`` (None without pyarrow)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    cols = read_results(directory)
    table = pa.table({k: (v.astype(str) if v.dtype == object else v) for k, v in cols.items()})
    out = Path(directory) / "results.parquet"
    pq.write_table(table, out)
    return out


# --- running a sweep ----------------------------------------------------------------------------
@dataclass
class SweepReport:
    """What :func:`run_sweep` did."""

    n_total: int
    n_skipped: int
    n_run: int
    wall_s: float
    write_s: float
    out: Path


def _ray_results(tasks, address: str | None, workers: int):
    try:
        import ray
    except ImportError:
        raise ScenarioError(
            "--backend ray needs Ray: pip install 'pe-mujoco[ray]' (or ray[default])"
        ) from None
    if not ray.is_initialized():
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(run_task)
    pending = [remote.remote(t) for t in tasks]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for ref in ready:
            yield ray.get(ref)


def _ignore_sigint() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local_results(tasks, workers: int):
    """Run ``tasks`` on a local process pool, yielding each result as it finishes.

    Workers ignore SIGINT: on Ctrl-C (or any error) the parent terminates them at once, so an
    interrupted sweep stops promptly; every finished row is already in the table.
    """
    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            yield run_task(t)
        return
    import multiprocessing as mp

    ctx = mp.get_context("fork") if hasattr(os, "fork") else mp.get_context()
    pool = ctx.Pool(processes=workers, initializer=_ignore_sigint)
    try:
        yield from pool.imap_unordered(run_task, tasks)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    limit: int | None = None,
    retry_failed: bool = False,
    on_rows: Callable[[int], None] | None = None,
) -> SweepReport:
    """Expand, resolve and run ``spec`` into ``out``/results.csv, skipping finished episodes.

    ``limit`` runs at most that many new episodes (then stops, as an interruption would);
    ``retry_failed`` runs again the episodes recorded with status "error".
    """
    if backend not in ("local", "ray"):
        raise ScenarioError(f"--backend {backend!r}: allowed local, ray")
    t_start = time.perf_counter()
    workers = int(workers or os.cpu_count() or 1)
    if workers < 1:
        raise ScenarioError(f"--workers {workers}: allowed >= 1")
    out = Path(out)
    resolved = resolve(spec)
    rows_params = {t.episode_id: param_row(spec, p, t) for p, t in resolved}
    columns = list(PARAM_COLUMNS) + [f"p:{k}" for k in spec.axes] + list(METRIC_COLUMNS)
    table = ResultsTable(out / "results.csv", columns)
    done = set(table.done)
    if retry_failed:
        cols = read_results(out)
        failed = {
            e for e, s in zip(cols["episode_id"], cols["status"], strict=True) if s == "error"
        }
        done -= failed
    todo = [t for _, t in resolved if t.episode_id not in done]
    if limit is not None:
        todo = todo[: max(0, int(limit))]
    (out / "spec.json").write_text(
        json.dumps(dataclasses.asdict(spec), indent=2, default=_json_default) + "\n"
    )
    by_id = {t.episode_id: t for t in todo}
    tasks = make_tasks(todo, workers)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="ep", desc=spec.name, smoothing=0.1)
    n_run = 0
    results = (
        _ray_results(tasks, address, workers)
        if backend == "ray"
        else _local_results(tasks, workers)
    )
    try:
        for res in results:
            rows = [{**rows_params[eid], **metric_row(by_id[eid], m)} for eid, m in res]
            table.append(rows)
            n_run += len(rows)
            if bar is not None:
                bar.update(len(rows))
            if on_rows is not None:
                on_rows(n_run)
    finally:
        if bar is not None:
            bar.close()
    write_parquet(out)
    return SweepReport(
        n_total=len(resolved),
        n_skipped=len(resolved) - len(todo),
        n_run=n_run,
        wall_s=time.perf_counter() - t_start,
        write_s=table.write_seconds,
        out=out,
    )
