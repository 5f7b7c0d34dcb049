"""A falsification specification (TOML) and its search space.

Format (``experiments/studies/falsify_*.toml`` are examples)::

    name = "tightness-T2"             # default: the file's stem
    description = "..."
    base = "pursuit-case1"            # built-in scenario or scenario TOML (relative to the spec)
    property = "capture-time"         # see pe_mujoco.studies.falsify.properties.PROPERTIES, or
    "stl"
    stl = "always (rho >= 5.5)"       # property = "stl": your formula (pe_mujoco.spec.stl)
    models = ["kinematic"]            # "kinematic" and/or "mujoco": one search per model
    budget = 2000                     # evaluations per model (> 0)
    seed = 0                          # the optimiser's seed and the episodes' seed
    optimizer = "cma"                 # "cma" | "nevergrad" | "random"
    population = 32                   # candidates per generation (>= 2)
    baseline = true                   # also random sampling at the same budget (convergence)

    [set]                             # fixed overrides of the base, as in sweep specs:
    "gains.preset" = "conservative"   # dotted scenario keys, ic.*, gains.*
    capture_radius = 0.01

    [input]                           # the opponent's turn rate, parametrised admissibly
    knots = 24                        # K knots omega_i = omega_max * u_i, u_i in [-1, 1]
    knot_dt = 2.0                     # s between knots
    interpolation = "hold"            # "hold" (piecewise constant) or "linear"

    [search]                          # more dimensions: key = [lo, hi] (SI units, "pi" ok)
    "ic.gamma0" = ["-pi", "pi"]
    "mujoco.floor_friction" = [0.3, 1.0]

The search space is the box [-1, 1]^D, D = knots + len(search): a point x decodes to knots
omega_max * clip(x_i, -1, 1) (so |omega| <= omega_max whatever the optimiser proposes; the
strategy saturates again, controllers.strategies.KnotTurnRate) and to search values
lo + (clip(x_j, -1, 1) + 1)/2 (hi - lo). Candidates resolve through the sweep's resolver
(pe_mujoco.studies.sweep.Resolver), so every key a sweep accepts is accepted here.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.strategies import KNOT_INTERPOLATIONS
from pe_mujoco.spec.registry import ENGINES
from pe_mujoco.spec.scenarios import ScenarioError, read_toml_file, to_float
from pe_mujoco.studies.falsify.optimizers import OPTIMIZERS
from pe_mujoco.studies.falsify.properties import Property, get_property

MODELS = ENGINES
SPEC_KEYS = (
    "name", "description", "base", "property", "models", "budget", "seed", "optimizer",
    "population", "baseline", "set", "input", "search", "stl",
)  # fmt: skip
INPUT_KEYS = ("knots", "knot_dt", "interpolation")
#: Keys the search may not vary: they are the theorem's hypotheses or the input itself.
FORBIDDEN_SEARCH = ("omega_max", "opponent.speed", "opponent.kind", "opponent.knots",
                    "opponent.knot_dt", "opponent.omega_bound", "model", "seed")  # fmt: skip


@dataclass(frozen=True)
class FalsifySpec:
    """A parsed falsification specification (see module docstring)."""

    name: str
    base: str
    property: str
    models: tuple[str, ...] = ("kinematic",)
    budget: int = 1000
    seed: int = 0
    optimizer: str = "cma"
    population: int = 32
    baseline: bool = True
    knots: int = 16
    knot_dt: float = 2.0
    interpolation: str = "hold"
    fixed: dict[str, Any] = field(default_factory=dict)
    search: dict[str, tuple[float, float]] = field(default_factory=dict)
    description: str = ""
    source: str = ""
    stl: str | None = None

    @property
    def dim(self) -> int:
        return self.knots + len(self.search)


def _int(name: str, value, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ScenarioError(f"{name}={value!r}: allowed an integer >= {lo}")
    return int(value)


def parse_spec(data: dict[str, Any], name: str = "falsify", source: str = "", **overrides):
    """A :class:`FalsifySpec` from the TOML dict; ``overrides`` (models, budget, seed,
    optimizer, population, baseline) replace the file's values where not None."""
    for key in data:
        if key not in SPEC_KEYS:
            allowed = ", ".join(SPEC_KEYS)
            raise ScenarioError(f"falsify spec: unknown key {key!r}: allowed {allowed}")
    data = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    for req in ("base", "property"):
        if req not in data:
            raise ScenarioError(f"falsify spec: missing required key {req!r}")
    models = data.get("models", ["kinematic"])
    models = [models] if isinstance(models, str) else list(models)
    if not models or any(m not in MODELS for m in models):
        raise ScenarioError(f"models={models!r}: allowed a list of {', '.join(MODELS)}")
    budget = data.get("budget", 1000)
    if isinstance(budget, bool) or not isinstance(budget, int) or budget <= 0:
        raise ScenarioError(f"budget={budget!r}: allowed an integer > 0 (evaluations per model)")
    opt = str(data.get("optimizer", "cma"))
    if opt not in OPTIMIZERS:
        raise ScenarioError(f"optimizer={opt!r}: allowed {', '.join(OPTIMIZERS)}")
    inp = data.get("input", {})
    if not isinstance(inp, dict):
        raise ScenarioError("[input] must be a table")
    for key in inp:
        if key not in INPUT_KEYS:
            raise ScenarioError(f"unknown key input.{key}: allowed {', '.join(INPUT_KEYS)}")
    knots = _int("input.knots", inp.get("knots", 16), 0)
    knot_dt = to_float("input.knot_dt", inp.get("knot_dt", 2.0))
    if not (knot_dt > 0 and math.isfinite(knot_dt)):
        raise ScenarioError(f"input.knot_dt={knot_dt!r} is out of range: allowed > 0 (s)")
    interp = str(inp.get("interpolation", "hold"))
    if interp not in KNOT_INTERPOLATIONS:
        raise ScenarioError(
            f"input.interpolation={interp!r}: allowed {', '.join(KNOT_INTERPOLATIONS)}"
        )
    search: dict[str, tuple[float, float]] = {}
    raw = data.get("search", {})
    if not isinstance(raw, dict):
        raise ScenarioError("[search] must be a table of key = [lo, hi]")
    for key, box in raw.items():
        if key in FORBIDDEN_SEARCH:
            raise ScenarioError(
                f"search.{key}: not searchable (a hypothesis of the theorem or the input "
                "itself): allowed initial conditions (ic.*), gains, physical options (mujoco.*)"
            )
        if not (isinstance(box, list) and len(box) == 2):
            raise ScenarioError(f"search.{key}={box!r}: expected [lo, hi]")
        lo, hi = (to_float(f"search.{key}", v) for v in box)
        if not lo < hi:
            raise ScenarioError(f"search.{key}={box!r}: allowed lo < hi")
        search[key] = (lo, hi)
    if knots == 0 and not search:
        raise ScenarioError(
            "empty search space: input.knots = 0 and no [search] keys: allowed input.knots "
            ">= 1 or at least one [search] key = [lo, hi]"
        )
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        raise ScenarioError("[set] must be a table")
    base = str(data["base"])
    if source and (base.endswith(".toml") or "/" in base):
        p = Path(base)
        if not p.is_absolute():
            base = str((Path(source).parent / p).resolve())
    baseline = data.get("baseline", True)
    if not isinstance(baseline, bool):
        raise ScenarioError(f"baseline={baseline!r}: allowed true or false")
    spec = FalsifySpec(
        name=str(data.get("name", name)),
        base=base,
        property=str(data["property"]),
        models=tuple(models),
        budget=budget,
        seed=_int("seed", data.get("seed", 0), 0),
        optimizer=opt,
        population=_int("population", data.get("population", 32), 2),
        baseline=baseline,
        knots=knots,
        knot_dt=knot_dt,
        interpolation=interp,
        fixed=dict(fixed),
        search=search,
        description=str(data.get("description", "")),
        source=source,
        stl=str(data["stl"]) if "stl" in data else None,
    )
    Problem(spec)  # resolves the base and checks the property: fail before any work
    return spec


def load_spec(path: str | Path, **overrides) -> FalsifySpec:
    """Read and parse a falsification TOML file (see :func:`parse_spec`)."""
    p = Path(path)
    data = read_toml_file(p, "falsify spec")
    return parse_spec(data, name=p.stem, source=str(p), **overrides)


class Problem:
    """Decodes points of [-1, 1]^D into resolved episodes (pe_mujoco.studies.sweep.EpisodeTask)."""

    def __init__(self, spec: FalsifySpec) -> None:
        from pe_mujoco.studies.sweep import Resolver, SweepSpec

        self.spec = spec
        sweep = SweepSpec(name=spec.name, base=spec.base, fixed=dict(spec.fixed))
        self.resolver = Resolver(sweep)
        try:
            self.base = self.resolver({"model": "kinematic", "seed": spec.seed}).scenario
        except ValueError as e:
            raise ScenarioError(f"falsify spec {spec.name!r}: base scenario: {e}") from None
        team_n = [k for k in spec.search if k in ("team.n", "team.placement")]
        if team_n:
            raise ScenarioError(
                f"falsify spec {spec.name!r}: search key {team_n[0]!r} is discrete: allowed "
                "continuous keys; fix it in [set] and run one search per value"
            )
        self.property: Property = get_property(spec.property, self.base, spec.stl)
        self.omega_max = float(self.base.omega_max)
        self.keys = list(spec.search)
        self._check_box()

    @property
    def dim(self) -> int:
        return self.spec.dim

    def start_points(self) -> list[np.ndarray]:
        """The points a search evaluates first (pe_mujoco.studies.falsify.optimizers): the
        box's centre (the opponent holding its heading, every searched key mid-range), then
        each searched key at either end of its range, the rest at the centre (2 per key):
        the obvious inputs and the edges a worst case often sits on (the straight chase from
        the largest rho0, experiments/studies/falsify_known_worst.toml), whatever the
        optimiser's own sampling reaches in the budget."""
        s = self.spec
        pts = [np.zeros(s.dim)]
        for j in range(len(self.keys)):
            for end in (-1.0, 1.0):
                x = np.zeros(s.dim)
                x[s.knots + j] = end
                pts.append(x)
        return pts

    #: Corners of the searched box checked by :meth:`_check_box` up to this many keys (2^n
    #: corners); above it, the centre and each key's two ends with the others centred.
    MAX_CORNER_KEYS = 8

    def _check_box(self) -> None:
        """The property must be defined on the whole search box, not only at the base: its
        bound (T2, the max-range bound, rho_lower) is checked at the box's centre, at each
        searched key's two ends (the others centred) and (up to :data:`MAX_CORNER_KEYS`
        keys) at every corner, knots at 0 (the input does not enter the bounds). A point
        where it is undefined is one ScenarioError, before anything is evaluated, naming the
        key, the value and the range along that key where the property is defined (its
        edges bisected), or the point where no single key's range helps."""
        from pe_mujoco.studies.falsify.properties import bound_missing

        s, m = self.spec, len(self.keys)
        if not m or self.property.formula is not None:
            return
        name = self.property.name
        why = "its bound needs the theorem's conditions, eta > c0 omega_M/k, nu > 0"

        def missing(u: np.ndarray) -> bool:
            x = np.concatenate([np.zeros(s.knots), u])
            return bound_missing(name, self.task(x, "kinematic").scenario)

        for j in range(m):
            pts = {}
            for v in (-1.0, 0.0, 1.0):
                u = np.zeros(m)
                u[j] = v
                pts[v] = missing(u)
            if not any(pts.values()):
                continue
            good = next((v for v in (0.0, -1.0, 1.0) if not pts[v]), None)
            if good is None:
                continue  # undefined along this whole axis: the centre's message below
            key, (lo, hi) = self.keys[j], s.search[self.keys[j]]
            ends = [self._edge(missing, m, j, -1.0, good) if pts[-1.0] else lo,
                    self._edge(missing, m, j, 1.0, good) if pts[1.0] else hi]  # fmt: skip
            at = lo if pts[-1.0] else (hi if pts[1.0] else lo + 0.5 * (hi - lo))
            raise ScenarioError(
                f"search.{key} = [{lo!r}, {hi!r}]: property={name!r} is not defined at "
                f"{key} = {at!r} ({why}): allowed search.{key} within "
                f"[{ends[0]:.6g}, {ends[1]:.6g}], where it is defined"
            )
        corners = itertools.product((-1.0, 1.0), repeat=m) if m <= self.MAX_CORNER_KEYS else ()
        for u in (np.zeros(m), *map(np.array, corners)):
            if missing(u):
                raise ScenarioError(
                    f"falsify {s.name!r}: property={name!r} is not defined at "
                    f"{self._where(u)} in the search box ({why}): allowed a [search] box "
                    "where it is defined"
                )

    def _where(self, u: np.ndarray) -> str:
        p = self.params(np.concatenate([np.zeros(self.spec.knots), u]), "kinematic")
        return ", ".join(f"{k} = {p[k]:.6g}" for k in self.keys)

    def _edge(self, missing, m: int, j: int, bad: float, good: float) -> float:
        """The value of key j (the others centred) where the property becomes defined,
        bisected (40 halvings) between the failing coordinate ``bad`` and ``good``."""
        for _ in range(40):
            u = np.zeros(m)
            u[j] = mid = 0.5 * (bad + good)
            bad, good = (mid, good) if missing(u) else (bad, mid)
        lo, hi = self.spec.search[self.keys[j]]
        return lo + 0.5 * (good + 1.0) * (hi - lo)

    def params(self, x: np.ndarray, model: str) -> dict[str, Any]:
        """The sweep parameters of point ``x`` (decoded as in the module docstring)."""
        s = self.spec
        u = np.clip(np.asarray(x, dtype=float), -1.0, 1.0)
        p: dict[str, Any] = {"model": model, "seed": s.seed}
        if s.knots:
            p.update({
                "opponent.kind": "knots",
                "opponent.knots": [float(self.omega_max * v) for v in u[: s.knots]],
                "opponent.knot_dt": s.knot_dt,
                "opponent.interpolation": s.interpolation,
                "opponent.omega_bound": self.omega_max,
            })  # fmt: skip
        for j, key in enumerate(self.keys):
            lo, hi = s.search[key]
            p[key] = float(lo + 0.5 * (u[s.knots + j] + 1.0) * (hi - lo))
        return p

    def task(self, x: np.ndarray, model: str):
        """The resolved episode (EpisodeTask: scenario, MuJoCo config) of point ``x``."""
        try:
            return self.resolver(self.params(x, model))
        except ValueError as e:
            raise ScenarioError(f"falsify {self.spec.name!r}: candidate: {e}") from None
