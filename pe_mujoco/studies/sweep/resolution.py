"""Resolving one episode: swept parameters -> a validated scenario, its MuJoCo options
and its stable identity."""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from dataclasses import dataclass
from typing import Any

from pe_mujoco.spec.registry import Engine
from pe_mujoco.spec.scenarios import (
    Pose,
    ScenarioError,
    apply_overrides,
    load_scenario_dict,
    non_default,
    scenario_from_dict,
    to_float,
)
from pe_mujoco.studies.sweep.spec import (
    EPISODE_KEYS,
    GAIN_PRESETS,
    IC_KEYS,
    MODELS,
    SweepSpec,
    _json_default,
    iter_params,
)
from pe_mujoco.theory.guarantees import static_applies


@dataclass
class EpisodeTask:
    """One resolved episode: what a worker needs (picklable)."""

    episode_id: str
    model: str
    scenario: Any  # pe_mujoco.spec.scenarios.Scenario
    seed: int
    config: Any = None  # MujocoConfig (mujoco): scenario.mujoco
    theta_e: float = 0.0
    #: kinematic batch key (:func:`batch_key`); None: computed from the scenario when needed
    group: str | None = None


#: How ids are made; a results folder records it (spec.json) and refuses to mix schemes.
#: 1: the whole scenario dict; 2: no value equal to its default, in any section
#: (:func:`pe_mujoco.spec.scenarios.non_default`), so a new field keeps every id.
ID_SCHEME = 2


def episode_id(identity: dict, model: str, seed: int) -> str:
    """Stable identity of an episode: hash of its scenario's non-default values
    (``non_default(scenario)``), its model and seed."""
    return _digest(_payload(identity, model, seed))


def _payload(identity: dict, model: str, seed: int) -> str:
    d = dict(identity)
    d.pop("name", None)
    d.pop("description", None)
    return _dumps({"scenario": d, "model": model, "seed": seed})


def _dumps(x: Any) -> str:
    return json.dumps(x, sort_keys=True, default=_json_default, separators=(",", ":"))


def _digest(payload: str) -> str:
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


class _StartIds:
    """:func:`episode_id` of episodes that differ only in their start poses, without encoding
    the whole scenario each time: the payload's JSON is cut once around the two poses (JSON
    encodes a dict as the concatenation of its items, so the pieces are exact), and each id
    then encodes only two small pose dicts. Same ids as :func:`episode_id`."""

    _MARK = {"pursuer": "\x00pursuer", "evader": "\x00evader"}

    def __init__(self, hashed: dict, model: str, seed: int) -> None:
        text = _payload({**hashed, **self._MARK}, model, seed)
        cuts = sorted((text.index(_dumps(m)), k, len(_dumps(m))) for k, m in self._MARK.items())
        self.order = [k for _, k, _ in cuts]
        (i0, _, n0), (i1, _, n1) = cuts
        self.parts = (text[:i0], text[i0 + n0 : i1], text[i1 + n1 :])

    def __call__(self, poses: dict[str, dict]) -> str:
        a, b, c = self.parts
        return _digest(a + _dumps(poses[self.order[0]]) + b + _dumps(poses[self.order[1]]) + c)


@dataclass(frozen=True)
class _Base:
    """What every episode with the same non-start parameters shares: the validated scenario
    (at the base file's poses), its hashed dict (poses still the base's), the kinematic batch
    key, and the evader heading the ``ic.*`` keys start from."""

    scenario: Any  # Scenario
    hashed: dict[str, Any]
    group: str
    theta_e: float
    start_ids: _StartIds  # the episode id for other start poses


class Resolver:
    """Turns swept parameters into :class:`EpisodeTask`.

    The scenario of an episode is built and validated once per distinct set of non-start
    parameters (model, seed, overrides, gain preset); episodes that differ only in ``ic.*``
    reuse it through :meth:`Scenario.with_start`, which checks only what depends on the start.
    A sweep over initial conditions then costs a few microseconds of resolution an episode
    instead of two full scenario builds (~1 ms)."""

    #: distinct non-start parameter sets kept (a grid point is met once per random sample and
    #: seed, in order: a small cache holds what is reused)
    CACHE = 256

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.base = load_scenario_dict(spec.base)
        self.base["name"] = spec.name
        self._cache: dict[Any, _Base] = {}

    def __call__(self, params: dict[str, Any]) -> EpisodeTask:
        spec = self.spec
        merged = {**spec.fixed, **params}
        model = merged.pop("model")
        if model not in MODELS:
            raise ScenarioError(f"model={model!r}: allowed {', '.join(MODELS)}")
        model = Engine(model)  # a typed value from here on (it hashes and writes as its name)
        seed = merged.pop("seed")
        ic = {k: merged.pop(k) for k in IC_KEYS if k in merged}
        try:  # a tuple key where the values hash (numbers, strings), else their JSON
            key: Any = (model, seed, *((k, type(v), v) for k, v in sorted(merged.items())))
            hash(key)
        except TypeError:
            key = json.dumps([model, seed, merged], sort_keys=True, default=_json_default)
        base = self._cache.get(key)
        if base is None:
            base = self._base(model, seed, merged)
            if len(self._cache) >= self.CACHE:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = base
        sc, theta_e = base.scenario, base.theta_e
        if ic:
            rho0, d0, g0 = sc.initial_errors
            rho0 = to_float("ic.rho0", ic.get("ic.rho0", rho0))
            d0 = to_float("ic.delta0", ic.get("ic.delta0", d0))
            g0 = to_float("ic.gamma0", ic.get("ic.gamma0", g0))
            theta_e = to_float("ic.theta_e", ic.get("ic.theta_e", theta_e))
            if not rho0 > 0:
                raise ScenarioError(f"ic.rho0={rho0!r} is out of range: allowed rho0 > 0 (m)")
            lam = d0 - math.pi + theta_e
            pursuer = Pose(rho0 * math.cos(lam), rho0 * math.sin(lam), d0 + theta_e - g0)
            evader = Pose(0.0, 0.0, theta_e)
            sc = sc.with_start(pursuer, evader)
            eid = base.start_ids({"pursuer": non_default(pursuer), "evader": non_default(evader)})
        else:
            eid = episode_id(base.hashed, model, seed)
        config = sc.mujoco if model == Engine.MUJOCO else None
        return EpisodeTask(eid, model, sc, seed, config, float(theta_e), base.group)

    def _base(self, model: str, seed: int, merged: dict[str, Any]) -> _Base:
        """The validated scenario of one set of non-start parameters (see :class:`_Base`)."""
        spec = self.spec
        merged = dict(merged)
        ep = {k.split(".")[1]: merged.pop(k) for k in EPISODE_KEYS if k in merged}
        preset = merged.pop("gains.preset", "as-is")
        margin = merged.pop("gains.margin", 1.5)
        overrides = dict(merged)
        overrides["seed"] = seed
        if model == Engine.MUJOCO:  # old specs' episode.* keys are the mujoco.* options
            for key, value in ep.items():
                if overrides.setdefault(f"mujoco.{key}", value) != value:
                    raise ScenarioError(
                        f"episode.{key}={value!r} and mujoco.{key}="
                        f"{overrides[f'mujoco.{key}']!r}: give one (episode.{key} is the old name)"
                    )
        elif any(v for v in ep.values()):
            raise ScenarioError(
                f"episode.{next(k for k, v in ep.items() if v)}: latency and pose noise apply "
                "to model 'mujoco' only: allowed 0 for model 'kinematic'"
            )
        if preset not in GAIN_PRESETS:
            raise ScenarioError(f"gains.preset={preset!r}: allowed {', '.join(GAIN_PRESETS)}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = apply_overrides(self.base, overrides)
            sc = scenario_from_dict(data, spec.name)
            if preset == "conservative":  # the gains do not depend on the start
                data["law"] = {
                    **data.get("law", {}),
                    **_conservative(sc, to_float("gains.margin", margin)),
                }
                sc = scenario_from_dict(data, spec.name)
        # start-free facts every row asks for, kept by Scenario.with_start for the episodes
        # that share this base (pe_mujoco.theory.guarantees: the theorem's static hypotheses)
        static_applies(sc)
        hashed = non_default(sc)
        return _Base(
            sc, hashed, batch_key(hashed), float(sc.evader.theta), _StartIds(hashed, model, seed)
        )


def batch_key(scenario_dict: dict[str, Any]) -> str:
    """Kinematic episodes with equal keys integrate in one batch: everything of the
    scenario's dict but the poses, the name and the MuJoCo options."""
    d = {
        k: v
        for k, v in scenario_dict.items()
        if k not in ("pursuer", "evader", "name", "description", "mujoco")
    }
    return json.dumps(d, sort_keys=True, default=_json_default)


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


def resolve_one(r: Resolver, params: dict[str, Any]) -> EpisodeTask:
    """``r(params)``, a bad value raised as one line naming the episode."""
    try:
        return r(params)
    except ValueError as e:
        spec = r.spec
        shown = {k: v for k, v in params.items() if k in spec.axes or k == "model"}
        raise ScenarioError(f"sweep {spec.name!r}, episode {shown}: {e}") from None


def iter_resolved(spec: SweepSpec, r: Resolver | None = None):
    """(params, task) of every distinct episode of ``spec``, one at a time (identical episodes,
    e.g. a repeated grid value, once; the set of ids seen is all that is held)."""
    r = r or Resolver(spec)
    seen: set[str] = set()
    for p in iter_params(spec):
        t = resolve_one(r, p)
        if t.episode_id not in seen:
            seen.add(t.episode_id)
            yield p, t


def check_values(spec: SweepSpec, r: Resolver | None = None) -> None:
    """Resolve each model, each grid value and the first random samples once, so that a bad
    value in any of them is reported before anything is computed (a streamed sweep meets
    its episodes one chunk at a time)."""
    r = r or Resolver(spec)
    first = next(iter_params(spec))
    probes = [{**first, "model": m} for m in spec.models]
    for key, values in spec.grid.items():
        probes += [{**first, key: v} for v in values]
    for i, p in enumerate(iter_params(spec)):
        if i >= 64:
            break
        probes.append(p)
    for p in probes:
        resolve_one(r, p)


def resolve(spec: SweepSpec) -> list[tuple[dict[str, Any], EpisodeTask]]:
    """All episodes of ``spec`` as (params, task), resolved and validated (the first bad one
    raises); :func:`iter_resolved` as a list."""
    return list(iter_resolved(spec))
