"""Every law and opponent strategy by name: adding one is one class plus one entry here.

``LAWS[kind]`` builds the agent's law (controllers.policy.Law) for a scenario and says for
which roles it exists; ``OPPONENTS[kind]`` builds the opponent's strategy
(controllers.policy.Strategy), says whether its command depends on time only (the episode
plan then tabulates it on the control grid) and lists its switch times (the kinematic
reference integrates exactly across them). Scenario validation, the TOML kinds, the episode
plan and the kinematic reference all read these two tables; tests/test_registry.py checks
every entry against the contract, and tests/test_contract.py runs every law and opponent (with
its ``example`` parameters) in every engine.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum

from controllers.baselines import HalfGlobalPursuit, PurePursuit
from controllers.evasion import EvasionLaw
from controllers.pursuit import PursuitLaw
from controllers.strategies import (
    BangBang,
    ConstantTurn,
    KnotTurnRate,
    RandomSmooth,
    Sinusoids,
    TanhLOS,
)


class Engine(StrEnum):
    """The engines a scenario runs in (pe_mujoco.engines): the exact kinematic reference of
    the paper's unicycles, and the MuJoCo robots. A str (``Engine.MUJOCO == "mujoco"``, and it
    writes as its value in files and ids), so a model name read from a file or the command
    line compares equal to it; code names the members, never the strings."""

    KINEMATIC = "kinematic"
    MUJOCO = "mujoco"


#: every engine, in order
ENGINES: tuple[Engine, ...] = tuple(Engine)


@dataclass(frozen=True)
class LawKind:
    """roles: where the law exists; build(scenario) -> Law."""

    roles: tuple[str, ...]
    build: Callable


@dataclass(frozen=True)
class OpponentKind:
    """build(scenario) -> Strategy; time_only: command(t) ignores the errors;
    switch_times(scenario, strategy) -> times (s) where the command jumps; example: the
    ``opponent.*`` overrides of a short episode (about 2 s) that exercises the strategy, its
    switches included: what the contract tests (tests/test_contract.py) run in every engine."""

    build: Callable
    time_only: bool
    switch_times: Callable = lambda scenario, strategy: []
    example: dict = field(default_factory=dict)


def _global(s):
    if s.role == "evasion":
        return EvasionLaw(s.evasion_gains(), s.opponent.speed)
    return PursuitLaw(s.pursuit_gains(), s.opponent.speed)


def _pure_pursuit(s):
    L = s.law
    speed = L.speed if L.speed is not None else (1 + L.epsilon) * s.opponent.speed
    return PurePursuit(speed=speed, gain=L.gain)


def _bound(s) -> float:
    return s.omega_max if s.opponent.omega_bound is None else s.opponent.omega_bound


def _bang_bang_switches(s, strategy) -> list[float]:
    half = 0.5 * s.opponent.period
    return [half * i for i in range(1, int(s.t_final / half) + 1)]


LAWS: dict[str, LawKind] = {
    "global": LawKind(("pursuit", "evasion"), _global),  # Theorems 2 and 3
    "half-global": LawKind(
        ("pursuit",),
        lambda s: HalfGlobalPursuit(
            s.opponent.speed, s.law.epsilon, s.law.c0, s.law.c, s.law.v_max, s.law.omega_cap
        ),  # fmt: skip
    ),
    "pure-pursuit": LawKind(("pursuit",), _pure_pursuit),
}

OPPONENTS: dict[str, OpponentKind] = {
    "sinusoids": OpponentKind(
        lambda s: Sinusoids(s.opponent.speed, s.opponent.sin_terms, s.opponent.cos_terms),
        True,
        example={"opponent.sin_terms": [[0.6, 0.7]], "opponent.cos_terms": [[0.3, 0.3]]},
    ),
    "tanh-los": OpponentKind(
        lambda s: TanhLOS(s.opponent.speed, s.opponent.gain, s.opponent.switch_off_time),
        False,
        lambda s, st: [] if st.switch_off_time is None else [st.switch_off_time],
        example={"opponent.switch_off_time": 1.2},
    ),
    "constant": OpponentKind(
        lambda s: ConstantTurn(s.opponent.speed, s.opponent.omega0),
        True,
        example={"opponent.omega0": 0.8},
    ),
    "bang-bang": OpponentKind(
        lambda s: BangBang(s.opponent.speed, s.opponent.amplitude, s.opponent.period),
        True,
        _bang_bang_switches,
        example={"opponent.amplitude": 1.0, "opponent.period": 1.0},
    ),
    "random": OpponentKind(
        lambda s: RandomSmooth(
            s.opponent.speed, _bound(s), s.seed, s.opponent.n_terms, s.opponent.max_frequency
        ),  # fmt: skip
        True,
    ),
    "knots": OpponentKind(
        lambda s: KnotTurnRate(
            s.opponent.speed,
            s.opponent.knots,
            s.opponent.knot_dt,
            _bound(s),
            s.opponent.interpolation,
        ),  # fmt: skip
        True,
        lambda s, st: st.switch_times(s.t_final) if s.opponent.knots else [],
        example={"opponent.knots": [0.5, -1.0, 1.5], "opponent.knot_dt": 0.8},
    ),
}


def law_kinds(role: str) -> tuple[str, ...]:
    """The law kinds registered for ``role`` ("pursuit" or "evasion")."""
    return tuple(k for k, e in LAWS.items() if role in e.roles)
