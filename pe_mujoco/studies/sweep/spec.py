"""The sweep specification: parsing the TOML spec and expanding it into the swept
parameters of every episode (see :mod:`pe_mujoco.studies.sweep` for the format)."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pe_mujoco.spec.registry import ENGINES
from pe_mujoco.spec.scenarios import ScenarioError, read_toml_file, to_float

MODELS = ENGINES
SWEEP_SECTIONS = ("ic", "episode", "gains")
IC_KEYS = ("ic.rho0", "ic.delta0", "ic.gamma0", "ic.theta_e")
EPISODE_KEYS = ("episode.latency_steps", "episode.pose_noise_m", "episode.heading_noise_rad")
GAINS_KEYS = ("gains.preset", "gains.margin")
GAIN_PRESETS = ("as-is", "conservative")
DISTRIBUTIONS = ("uniform", "loguniform", "choice", "integers", "normal")
SPEC_KEYS = ("name", "description", "base", "models", "seeds", "set", "grid", "random", "smoke")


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
    if not isinstance(models, list) or not models or any(m not in MODELS for m in models):
        raise ScenarioError(f"sweep spec: models={models!r}: allowed a list of {', '.join(MODELS)}")
    for label in ("set", "grid", "random"):
        if not isinstance(data.get(label, {}), dict):
            raise ScenarioError(
                f"sweep spec: {label} = {data[label]!r}: allowed a table ([{label}] with "
                "dotted keys)"
            )
    fixed = dict(data.get("set", {}))
    grid = dict(data.get("grid", {}))
    rnd = dict(data.get("random", {}))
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
    if n and not rnd:
        raise ScenarioError(
            f"random.n = {n} but [random] has no distributions: add one, e.g. "
            '"ic.gamma0" = { uniform = ["-pi", "pi"] }, or drop n'
        )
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
    data = read_toml_file(p, "sweep spec")
    return parse_spec(data, name=p.stem, source=str(p), smoke=smoke)


def _sampler(key: str, dist: dict):
    """A function rng -> one draw of ``random.<key>`` = ``dist``; the bounds are parsed (and
    checked) once here, not at every draw."""
    kind, args = next(iter(dist.items()))
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ScenarioError(f"random.{key}: choice needs a non-empty list")
        return lambda rng: args[int(rng.integers(len(args)))]
    if not isinstance(args, list) or len(args) != 2:
        raise ScenarioError(f"random.{key}: {kind} needs [a, b]")
    a, b = (to_float(f"random.{key}", x) for x in args)
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ScenarioError(f"random.{key}: {kind} needs finite [a, b], got {args!r}")
    if kind in ("uniform", "integers") and not a <= b:
        raise ScenarioError(f"random.{key}: {kind} needs [lo, hi] with lo <= hi, got {args!r}")
    if kind == "normal" and not b >= 0:
        raise ScenarioError(f"random.{key}: normal needs [mean, std] with std >= 0, got {args!r}")
    if kind == "uniform":
        return lambda rng: float(rng.uniform(a, b))
    if kind == "loguniform":
        if not 0 < a <= b:
            raise ScenarioError(f"random.{key}: loguniform needs 0 < lo <= hi, got {args!r}")
        la, lb = math.log(a), math.log(b)
        return lambda rng: float(math.exp(rng.uniform(la, lb)))
    if kind == "integers":
        return lambda rng: int(rng.integers(int(a), int(b) + 1))
    return lambda rng: float(rng.normal(a, b))


def count_episodes(spec: SweepSpec) -> int:
    """How many parameter sets :func:`iter_params` yields (models x grid points x random
    samples x seeds), computed without expanding anything. Identical episodes (a repeated
    grid value) are counted each time here and run once."""
    n = len(spec.models) * max(1, spec.random_n) * len(spec.seeds)
    for values in spec.grid.values():
        n *= len(values)
    return n


def _samples(spec: SweepSpec):
    """The random samples, drawn in order from the spec's seeded generator (drawn again for
    each grid point, so nothing is held: the sequence is the same every time)."""
    if not spec.random_n:
        yield {}
        return
    draw = [(k, _sampler(k, d)) for k, d in spec.random.items()]
    rng = np.random.default_rng(spec.random_seed)
    for _ in range(spec.random_n):
        yield {k: f(rng) for k, f in draw}


def iter_params(spec: SweepSpec):
    """Every episode's swept parameters {key: value} (models x grid x random samples x
    seeds), in a stable order, one at a time (bounded memory for any spec size)."""
    keys = list(spec.grid)
    for model in spec.models:
        for vals in itertools.product(*spec.grid.values()):
            gp = dict(zip(keys, vals, strict=True))
            for smp in _samples(spec):
                for seed in spec.seeds:
                    yield {"model": model, **gp, **smp, "seed": seed}


def expand_params(spec: SweepSpec) -> list[dict[str, Any]]:
    """:func:`iter_params` as a list (small specs, tests)."""
    return list(iter_params(spec))


def _json_default(o):
    if isinstance(o, tuple):
        return list(o)
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    return repr(o)
