"""Scenarios as data: the paper's four cases and user TOML files.

A scenario file is TOML (see ``pe_mujoco/spec/builtin/*.toml`` and the README)::

    name, role ("pursuit" | "evasion"), description
    omega_max        known bound on the opponent's turn rate (rad/s), > 0
    capture_radius   capture when rho <= capture_radius (m), >= 1e-6     [default 0.01]
    rho_min          evasion safety margin (m), > 0; a breach stops the run
    t_final          time limit (s), > 0
    sample_dt        output grid step (s), > 0                          [default 0.01]
    seed             for seeded strategies and noise                    [default 0]
    [pursuer] / [evader]   x (m), y (m), theta (rad): initial poses
    [law]            the agent's law (pursuer in pursuit, evader in evasion):
                     kind = "global" (Theorem 2 / 3), "half-global" or "pure-pursuit"
                     (pursuit only); epsilon, c0, c (m/s), k (1/s), eta (optional);
                     v_max (m/s), omega_cap (rad/s) for half-global; gain (1/s), speed (m/s)
                     for pure-pursuit
    [opponent]       kind = "sinusoids" | "tanh-los" | "constant" | "bang-bang" | "random" |
                     "knots" (knots = [omega_0, ...] rad/s every knot_dt s, interpolation
                     "hold" | "linear", saturated at omega_bound, default omega_max);
                     speed (m/s) and the kind's parameters (see controllers.strategies)
    [mujoco]         options of the MuJoCo model, parsed once into ``Scenario.mujoco``
                     (a pe_mujoco.spec.config.MujocoConfig)

Numbers may be written as strings with pi ("pi/2", "-3*pi/4"). ``--set key=value`` on the
command line takes dotted keys (``law.k=0.5``, ``capture_radius=0.05``, ``evader.x=10``).
Every bad value raises :class:`ScenarioError` naming the field and the allowed range.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import operator
import tomllib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from controllers.angles import polar_errors_wrapped
from controllers.conditions import ConditionReport, check_evasion, check_pursuit
from controllers.evasion import EvasionGains
from controllers.pursuit import PursuitGains
from controllers.team import THREAT_RULES
from pe_mujoco.spec.config import MujocoConfig
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.registry import LAWS, OPPONENTS, law_kinds

ROLES = ("pursuit", "evasion")
LAW_KINDS = {role: law_kinds(role) for role in ROLES}
OPPONENT_KINDS = tuple(OPPONENTS)


class ScenarioError(UserError):
    """A scenario, file or override is invalid; the message names the field and the range."""


# --- numbers written with pi ------------------------------------------------------------
_OPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}


def _eval_number(node: ast.AST) -> float:
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_eval_number(node.left), _eval_number(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_eval_number(node.operand))
    raise ValueError("not a number expression")


def to_float(name: str, value: Any) -> float:
    """A float from a number or an expression string of numbers and pi ("pi/2")."""
    if isinstance(value, bool):
        raise ScenarioError(f"{name}={value!r}: expected a number")
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str):
        try:
            return _eval_number(ast.parse(value.strip(), mode="eval").body)
        except (SyntaxError, ValueError, ZeroDivisionError):
            pass
    raise ScenarioError(f"{name}={value!r}: expected a number (SI units; 'pi' allowed)")


def _check(name: str, value: float, ok: bool, allowed: str) -> None:
    if not (ok and math.isfinite(value)):
        raise ScenarioError(f"{name}={value!r} is out of range: allowed {allowed}")


# --- configuration dataclasses ----------------------------------------------------------
@dataclass(frozen=True)
class Pose:
    """Planar pose: x (m), y (m), theta (rad, heading from the x axis)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.theta)


@dataclass(frozen=True)
class LawConfig:
    """The agent's feedback law. See module docstring for kinds; units SI."""

    kind: str = "global"
    epsilon: float = 0.2
    c0: float = 1.0
    c: float = 5.0  # m/s
    k: float = 0.1  # 1/s
    eta: float | None = None  # rad; None: the largest admissible (eq. eta)
    v_max: float = 3.0  # m/s, half-global speed cap
    omega_cap: float = 10.0  # rad/s, half-global turn-rate cap
    gain: float = 1.0  # 1/s, pure pursuit
    speed: float | None = None  # m/s, pure pursuit; None: (1 + epsilon) * opponent speed


@dataclass(frozen=True)
class OpponentConfig:
    """The opponent's scripted strategy (controllers.strategies). Units SI."""

    kind: str = "constant"
    speed: float = 1.0  # m/s
    sin_terms: tuple[tuple[float, float], ...] = ()  # ((amplitude rad/s, frequency rad/s),)
    cos_terms: tuple[tuple[float, float], ...] = ()
    gain: float = 1.0  # tanh-los: omega = gain tanh(gamma)
    switch_off_time: float | None = None  # s, tanh-los
    omega0: float = 0.0  # rad/s, constant
    amplitude: float = 1.0  # rad/s, bang-bang
    period: float = 10.0  # s, bang-bang
    omega_bound: float | None = None  # rad/s, random and knots; None: the scenario's omega_max
    n_terms: int = 5  # random
    max_frequency: float = 1.0  # rad/s, random
    knots: tuple[float, ...] = ()  # rad/s, knots: omega at t = 0, knot_dt, 2 knot_dt, ...
    knot_dt: float = 1.0  # s, knots
    interpolation: str = "hold"  # knots: "hold" | "linear"


@dataclass(frozen=True)
class KinematicConfig:
    """Options of the kinematic reference (pe_mujoco.engines.kinematic), ``[kinematic]``.

    wheel_limit: False (default): the ideal unicycles of eq. (unicycle), each command applied
        exactly. True: each robot's command passes through the robot's wheel-speed limit
        first (``mujoco.wheel_speed_limit_rad_s``, ``mujoco.saturation_policy``, the
        robot's nominal wheel radius and track; controllers.wheels.saturate_unicycle): an
        ideal unicycle with the physical robot's saturation and nothing else of its physics.
    """

    wheel_limit: bool = False


PLACEMENTS = ("even", "cluster")
#: most pursuers a team may have (issue 21)
MAX_PURSUERS = 8


@dataclass(frozen=True)
class TeamConfig:
    """A team of pursuers generated from the first one, ``[team]`` (issue 21). Units SI.

    n: number of pursuers, 1..MAX_PURSUERS (1: the paper's one-on-one game). Pursuer i
        (i = 0..n-1; 0 is ``[pursuer]``) is pursuer 0's pose rotated about the evader's start
        position by the bearing offset alpha_i, so every pursuer starts at the same range rho0
        and the same gamma0: ``placement`` "even": alpha_i = 2 pi i / n (evenly spaced
        bearings); "cluster": alpha_i = spread i / (n - 1) (bearings within ``spread`` rad).
        Derived from the start poses, so a sweep over starts moves the whole team.
    spread: bearing span of a cluster (rad), 0 < spread <= 2 pi.
    evader_rule: how the evader (its law in evasion, its strategy in pursuit) reacts to
        several pursuers: "nearest" or "weighted" (controllers.team; no theorem covers either).
    hysteresis: h of the "nearest" rule, 0 <= h < 1: switch target only when another
        pursuer is nearer by the factor (1 - h).
    """

    n: int = 1
    placement: str = "even"
    spread: float = math.pi / 3
    evader_rule: str = "nearest"
    hysteresis: float = 0.05


@dataclass(frozen=True)
class Teammate:
    """A further pursuer listed in ``[[pursuers]]`` (issue 21): its start pose and its own law
    (role pursuit) or strategy (role evasion); None: the scenario's ``[law]`` / ``[opponent]``."""

    pose: Pose
    law: LawConfig | None = None
    opponent: OpponentConfig | None = None


@dataclass(frozen=True)
class Scenario:
    """One run's full specification (immutable). Build with :func:`get_scenario`."""

    name: str
    role: str
    pursuer: Pose
    evader: Pose
    law: LawConfig
    opponent: OpponentConfig
    omega_max: float
    t_final: float
    capture_radius: float = 0.01
    rho_min: float | None = None
    sample_dt: float = 0.01
    seed: int = 0
    description: str = ""
    mujoco: MujocoConfig = field(default_factory=MujocoConfig)
    kinematic: KinematicConfig = field(default_factory=KinematicConfig)
    #: STL properties over the run's signals, monitored beside the verdicts (pe_mujoco.spec.stl)
    stl: tuple[str, ...] = ()
    #: a team of pursuers (issue 21): generated from ``pursuer`` by ``team``, or listed in
    #: ``teammates`` (pursuers 2..N of a ``[[pursuers]]`` file); see :meth:`pair`
    team: TeamConfig = field(default_factory=TeamConfig)
    teammates: tuple[Teammate, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.mujoco, MujocoConfig):  # a plain [mujoco] table
            object.__setattr__(self, "mujoco", MujocoConfig.from_dict(self.mujoco))

    # -- derived --------------------------------------------------------------------
    @property
    def initial_errors(self) -> tuple[float, float, float]:
        """(rho0 m, delta0 rad, gamma0 rad), angles wrapped to (-pi, pi] (computed once)."""
        return self.derived("initial_errors", self._initial_errors)

    def _initial_errors(self) -> tuple[float, float, float]:
        rho, d, g = polar_errors_wrapped(self.pursuer.as_tuple(), self.evader.as_tuple())
        return float(rho), float(d), float(g)

    def derived(self, key: str, compute: Callable[[], Any], start_free: bool = False) -> Any:
        """``compute()``, computed once per scenario and kept under ``key``: for values derived
        from the (immutable) fields only, e.g. the initial errors, the theorem's conditions and
        bounds, which a sweep row asks for several times. A changed copy
        (``dataclasses.replace``) starts with nothing kept; :meth:`with_start` keeps the values
        marked ``start_free`` (independent of the start poses)."""
        memo = self.__dict__.setdefault("_derived", {})  # not a field: frozen fields only
        if key not in memo:
            memo[key] = (compute(), start_free)
        return memo[key][0]

    @property
    def opponent_speed(self) -> float:
        return self.opponent.speed

    # -- teams (issue 21) ------------------------------------------------------------
    @property
    def n_pursuers(self) -> int:
        """Number of pursuers N (1 for the paper's one-on-one game)."""
        return 1 + len(self.teammates) if self.teammates else self.team.n

    def pursuer_poses(self) -> tuple[Pose, ...]:
        """The start poses of the N pursuers; pursuer 0 is ``pursuer``."""
        if self.teammates:
            return (self.pursuer, *(m.pose for m in self.teammates))
        n, p, e = self.team.n, self.pursuer, self.evader
        out = [p]
        for i in range(1, n):
            a = (2 * math.pi * i / n if self.team.placement == "even"
                 else self.team.spread * i / (n - 1))  # fmt: skip
            ca, sa = math.cos(a), math.sin(a)
            dx, dy = p.x - e.x, p.y - e.y
            out.append(Pose(e.x + ca * dx - sa * dy, e.y + sa * dx + ca * dy, p.theta + a))
        return tuple(out)

    def pair(self, i: int) -> Scenario:
        """The one-on-one scenario of pursuer i (0-based) against the evader: its pose, its
        law (pursuit) or strategy (evasion), everything else shared. Each pair's theorem,
        conditions and bounds are those of this scenario (pe_mujoco.theory)."""
        if self.n_pursuers == 1:
            return self
        return self.derived(f"pair{i}", lambda: self._pair(i))

    def _pair(self, i: int) -> Scenario:
        if not 0 <= i < self.n_pursuers:
            raise IndexError(f"pursuer {i}: this scenario has {self.n_pursuers}")
        kw: dict[str, Any] = {"team": _DEFAULT_TEAM, "teammates": (),
                              "pursuer": self.pursuer_poses()[i]}  # fmt: skip
        if i > 0 and self.teammates:
            m = self.teammates[i - 1]
            if m.law is not None:
                kw["law"] = m.law
            if m.opponent is not None:
                kw["opponent"] = m.opponent
        return dataclasses.replace(self, name=f"{self.name}/P{i + 1}", **kw)

    def pairs(self) -> tuple[Scenario, ...]:
        """:meth:`pair` of every pursuer."""
        return tuple(self.pair(i) for i in range(self.n_pursuers))

    def pursuit_gains(self) -> PursuitGains:
        return PursuitGains(self.law.epsilon, self.law.c0, self.law.c, self.law.k)

    def evasion_gains(self) -> EvasionGains:
        assert self.rho_min is not None
        return EvasionGains(self.law.epsilon, self.law.c0, self.law.c, self.law.k, self.rho_min)

    def make_agent(self):
        """The agent's law (controllers.policy.Law) of kind law.kind (pe_mujoco.spec.registry)."""
        return LAWS[self.law.kind].build(self)

    def make_opponent(self):
        """The opponent's strategy (controllers.policy.Strategy), pe_mujoco.spec.registry."""
        return OPPONENTS[self.opponent.kind].build(self)

    def conditions(self) -> ConditionReport | None:
        """The theorem's sufficient conditions for the global law, else None (computed once
        per scenario: :meth:`derived`)."""
        # Theorem 2's conditions do not involve the start; Theorem 3's involve rho0
        return self.derived("conditions", self._conditions, start_free=self.role == "pursuit")

    def _conditions(self) -> ConditionReport | None:
        if self.law.kind != "global":
            report = None
        elif self.role == "pursuit":
            report = check_pursuit(
                self.pursuit_gains(), self.opponent.speed, self.omega_max, self.law.eta
            )
        else:
            report = check_evasion(
                self.evasion_gains(),
                self.opponent.speed,
                self.omega_max,
                self.initial_errors[0],
                self.law.eta,
            )
        return report

    def breakpoints(self) -> list[float]:
        """Times (s) where the opponent's strategy switches (for exact integration)."""
        pts = OPPONENTS[self.opponent.kind].switch_times(self, self.make_opponent())
        return [p for p in pts if 0.0 < p < self.t_final]

    def to_dict(self) -> dict[str, Any]:
        """The scenario as nested plain data; ``mujoco`` holds only the non-default options."""
        # Field by field rather than dataclasses.asdict(replace(...)): that rebuilt and
        # re-validated a Scenario and a default MujocoConfig and deep-copied every leaf, about
        # 1 ms a call, and sweeps call this for every episode they resolve.
        out = {
            f.name: self.mujoco.overrides() if f.name == "mujoco" else _plain(getattr(self, f.name))
            for f in dataclasses.fields(self)
        }
        if self.kinematic == _DEFAULT_KINEMATIC:
            del out["kinematic"]  # like mujoco: only what differs from the defaults
        if self.team == _DEFAULT_TEAM:
            del out["team"]
        if not self.teammates:
            del out["teammates"]
        return out

    # -- validation -----------------------------------------------------------------
    def validate(self) -> Scenario:
        """Check every field; raise ScenarioError naming the first bad one. Returns self."""
        if self.role not in ROLES:
            raise ScenarioError(f"role={self.role!r}: allowed {', '.join(ROLES)}")
        kinds = LAW_KINDS[self.role]
        if self.law.kind not in kinds:
            raise ScenarioError(
                f"law.kind={self.law.kind!r}: allowed for role {self.role!r}: {', '.join(kinds)}"
            )
        if self.opponent.kind not in OPPONENT_KINDS:
            raise ScenarioError(
                f"opponent.kind={self.opponent.kind!r}: allowed {', '.join(OPPONENT_KINDS)}"
            )
        _check("omega_max", self.omega_max, self.omega_max > 0, "omega_max > 0 (rad/s)")
        _check("t_final", self.t_final, self.t_final > 0, "t_final > 0 (s)")
        # below a micrometre the reference integrator (rtol 1e-10 on ranges of metres) cannot
        # resolve the capture event: it fails after the run's whole length
        _check("capture_radius", self.capture_radius, self.capture_radius >= 1e-6,
               ">= 1e-6 (m)")  # fmt: skip
        _check("sample_dt", self.sample_dt, 0 < self.sample_dt <= self.t_final, "0 < dt <= t_final")
        _check("opponent.speed", self.opponent.speed, self.opponent.speed > 0, "speed > 0 (m/s)")
        if self.role == "evasion":
            if self.rho_min is None:
                raise ScenarioError(
                    "rho_min is required for role 'evasion': allowed rho_min > 0 (m)"
                )
            _check("rho_min", self.rho_min, self.rho_min > 0, "rho_min > 0 (m)")
        self._check_team()
        self._check_start_range()
        if self.role == "pursuit" and self.rho_min is not None:
            warnings.warn(
                f"rho_min={self.rho_min:g} is ignored: it is the evader's safety margin (role "
                "'evasion'); a pursuit has none",
                UserWarning,
                stacklevel=2,
            )
        try:
            self.make_agent()
            opp = self.make_opponent()
            self.conditions()
        except ScenarioError:
            raise
        except ValueError as e:  # from controllers: already names the field
            raise ScenarioError(f"{self.name}: {e}") from None
        if opp.omega_bound > self.omega_max * (1 + 1e-12):
            warnings.warn(
                f"opponent's turn rate can reach {opp.omega_bound:g} rad/s > omega_max = "
                f"{self.omega_max:g} rad/s: the theorem's bound assumption fails",
                stacklevel=2,
            )
        return self

    def _check_team(self) -> None:
        """The ``[team]`` table and the ``[[pursuers]]`` entries; each further pursuer's pair
        is validated as a one-on-one scenario (its law's gains and conditions)."""
        tm = self.team
        if self.teammates and tm.n != 1:
            raise ScenarioError(
                f"team.n={tm.n!r} with a [[pursuers]] list: give one of them (the list sets N)"
            )
        if not (isinstance(tm.n, int) and 1 <= tm.n <= MAX_PURSUERS):
            raise ScenarioError(f"team.n={tm.n!r} is out of range: allowed 1..{MAX_PURSUERS}")
        if 1 + len(self.teammates) > MAX_PURSUERS:
            raise ScenarioError(
                f"[[pursuers]]: {1 + len(self.teammates)} pursuers: allowed 1..{MAX_PURSUERS}"
            )
        if tm.placement not in PLACEMENTS:
            raise ScenarioError(f"team.placement={tm.placement!r}: allowed {', '.join(PLACEMENTS)}")
        _check("team.spread", tm.spread, 0 < tm.spread <= 2 * math.pi, "0 < spread <= 2 pi (rad)")
        if tm.evader_rule not in THREAT_RULES:
            raise ScenarioError(
                f"team.evader_rule={tm.evader_rule!r}: allowed {', '.join(THREAT_RULES)}"
            )
        _check("team.hysteresis", tm.hysteresis, 0 <= tm.hysteresis < 1, "0 <= hysteresis < 1")
        for j, m in enumerate(self.teammates, start=2):
            if self.role == "pursuit" and m.opponent is not None:
                raise ScenarioError(
                    f"pursuers[{j}].opponent: in role 'pursuit' the pursuers run laws "
                    f"([pursuers.law]); the evader's strategy is [opponent]"
                )
            if self.role == "evasion" and m.law is not None:
                raise ScenarioError(
                    f"pursuers[{j}].law: in role 'evasion' the pursuers run strategies "
                    f"([pursuers.opponent]); the evader's law is [law]"
                )
        if self.n_pursuers > 1:
            for i in range(1, self.n_pursuers):
                pr = self.pair(i)
                if pr.law.kind not in LAW_KINDS[self.role]:
                    raise ScenarioError(f"pursuers[{i + 1}].law.kind={pr.law.kind!r}: allowed "
                                        f"{', '.join(LAW_KINDS[self.role])}")  # fmt: skip
                if pr.opponent.kind not in OPPONENT_KINDS:
                    raise ScenarioError(f"pursuers[{i + 1}].opponent.kind={pr.opponent.kind!r}: "
                                        f"allowed {', '.join(OPPONENT_KINDS)}")  # fmt: skip
                try:
                    pr.make_agent()
                    pr.make_opponent()
                    pr.conditions()
                except ScenarioError:
                    raise
                except ValueError as e:
                    raise ScenarioError(f"{self.name}: pursuer {i + 1}: {e}") from None

    def _check_start_range(self) -> None:
        """The start's range: rho0 > capture_radius and, in evasion, rho0 > rho_min (for
        every pursuer of a team)."""
        if self.n_pursuers > 1:
            for i in range(1, self.n_pursuers):
                rho_i = self.pair(i).initial_errors[0]
                _check(f"initial range of pursuer {i + 1}", rho_i, rho_i > self.capture_radius
                       and (self.role != "evasion" or rho_i > self.rho_min),
                       "rho0 > capture_radius (and > rho_min in evasion)")  # fmt: skip
        rho0 = self.initial_errors[0]
        _check("initial range rho0", rho0, rho0 > self.capture_radius, "rho0 > capture_radius")
        if self.role == "evasion":
            _check("rho0", rho0, rho0 > self.rho_min, f"rho0 > rho_min = {self.rho_min:g} (m)")

    def with_start(self, pursuer: Pose, evader: Pose) -> Scenario:
        """This validated scenario from another start (poses in m, m, rad): only what depends
        on the start is checked again (the range, and the evasion conditions, which involve
        rho0), so a sweep over initial conditions does not rebuild and re-validate the whole
        scenario for every episode. Same result as :meth:`validate` on the new scenario."""
        sc = dataclasses.replace(self, pursuer=pursuer, evader=evader)
        kept = {k: v for k, v in self.__dict__.get("_derived", {}).items() if v[1]}
        if kept:
            sc.__dict__["_derived"] = kept
        sc._check_start_range()
        if sc.role == "evasion":
            try:
                sc.conditions()
            except ScenarioError:
                raise
            except ValueError as e:
                raise ScenarioError(f"{sc.name}: {e}") from None
        return sc


# --- building from dictionaries, files and overrides ------------------------------------
_SECTIONS = {"pursuer": Pose, "evader": Pose, "law": LawConfig, "opponent": OpponentConfig,
             "kinematic": KinematicConfig, "team": TeamConfig}  # fmt: skip
_DEFAULT_KINEMATIC = KinematicConfig()
_DEFAULT_TEAM = TeamConfig()
_TOP_FLOATS = ("omega_max", "t_final", "capture_radius", "rho_min", "sample_dt")


def non_default(x: Any) -> Any:
    """``x`` as nested plain data without any field equal to its default, at every depth
    (a dataclass field whose value equals its ``default`` or ``default_factory()`` is left
    out; a field without a default is always kept; a dataclass with a ``defaults()`` method
    gives its own, as MujocoConfig does for the robot's motor limits). What an episode's
    identity hashes: a new field with a default, or a value written out that equals the
    default, leaves every id as it was (pe_mujoco.studies.sweep.resolution)."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        own = x.defaults() if hasattr(x, "defaults") else {}  # e.g. the robot's motor limits
        out = {}
        for f in dataclasses.fields(x):
            v = getattr(x, f.name)
            if f.name in own:
                if v == own[f.name]:
                    continue
            elif f.default is not dataclasses.MISSING:
                if v == f.default:
                    continue
            elif f.default_factory is not dataclasses.MISSING and v == f.default_factory():
                continue
            out[f.name] = non_default(v)
        return out
    if isinstance(x, (list, tuple)):
        return [non_default(v) for v in x]
    if isinstance(x, dict):
        return {k: non_default(v) for k, v in x.items()}
    return x


def _plain(x: Any) -> Any:
    """``dataclasses.asdict``'s conversion of one value (nested dataclasses to dicts, lists
    and tuples kept as their type) without its deep copy of immutable leaves."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, (list, tuple)):
        return type(x)(_plain(v) for v in x)
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    return x


def _coerce(cls, section: str, data: dict[str, Any]):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kw: dict[str, Any] = {}
    for key, value in data.items():
        if key not in fields:
            allowed = ", ".join(f"{section}.{f}" for f in fields)
            raise ScenarioError(f"unknown key {section}.{key}: allowed {allowed}")
        name = f"{section}.{key}"
        ftype = str(fields[key].type)
        if ftype == "tuple[float, ...]":
            if not isinstance(value, list | tuple):
                raise ScenarioError(f"{name}={value!r}: expected a list of numbers")
            kw[key] = tuple(to_float(name, v) for v in value)
        elif ftype == "str":
            kw[key] = str(value)
        elif "tuple" in ftype:
            try:
                kw[key] = tuple((to_float(name, a), to_float(name, b)) for a, b in (value or ()))
            except (TypeError, ValueError):
                raise ScenarioError(
                    f"{name}={value!r}: expected a list of [amplitude, frequency] pairs"
                ) from None
        elif ftype == "bool":
            if not isinstance(value, bool):
                raise ScenarioError(f"{name}={value!r}: expected true or false")
            kw[key] = value
        elif ftype == "int":
            if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
                raise ScenarioError(f"{name}={value!r}: expected an integer")
            kw[key] = int(value)
        elif value is None or (isinstance(value, str) and value.lower() == "none"):
            if "None" not in ftype:
                raise ScenarioError(f"{name}: a value is required")
            kw[key] = None
        else:
            kw[key] = to_float(name, value)
    return cls(**kw)


def scenario_from_dict(data: dict[str, Any], default_name: str = "custom") -> Scenario:
    """Build and validate a Scenario from a nested dict (the TOML structure)."""
    data = _team_from_list(dict(data))
    allowed_top = {f.name for f in dataclasses.fields(Scenario)}
    for key in data:
        if key not in allowed_top:
            raise ScenarioError(f"unknown key {key!r}: allowed {', '.join(sorted(allowed_top))}")
    for req in ("role", "omega_max", "t_final", "pursuer", "evader"):
        if req not in data:
            raise ScenarioError(f"missing required key {req!r}")
    kw: dict[str, Any] = {"name": str(data.get("name", default_name)), "role": str(data["role"])}
    for sec, cls in _SECTIONS.items():
        sub = data.get(sec, {})
        if not isinstance(sub, dict):
            raise ScenarioError(f"[{sec}] must be a table, got {sub!r}")
        kw[sec] = _coerce(cls, sec, sub)
    for key in _TOP_FLOATS:
        if key in data and data[key] is not None:
            kw[key] = to_float(key, data[key])
    if "seed" in data:
        seed = data["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ScenarioError(f"seed={seed!r}: expected an integer >= 0")
        kw["seed"] = seed
    kw["description"] = str(data.get("description", ""))
    if data.get("stl"):
        from pe_mujoco.spec.stl import check_formulas

        kw["stl"] = check_formulas(data["stl"])  # one line naming a bad property
    kw["teammates"] = tuple(_teammate(j, m) for j, m in enumerate(data.get("teammates", ()), 2))
    mj = data.get("mujoco", {})
    if not isinstance(mj, dict):
        raise ScenarioError(f"[mujoco] must be a table, got {mj!r}")
    try:
        kw["mujoco"] = MujocoConfig.from_dict(mj)
    except UserError as e:
        raise ScenarioError(str(e)) from None
    return Scenario(**kw).validate()


def _team_from_list(data: dict[str, Any]) -> dict[str, Any]:
    """A ``[[pursuers]]`` list (each entry x, y, theta and optional ``law`` / ``opponent``
    tables whose keys override the scenario's ``[law]`` / ``[opponent]``) in the scenario's
    own form: entry 1 becomes ``[pursuer]`` (its law or strategy the scenario's), entries
    2..N become ``teammates``."""
    if "pursuers" not in data:
        return data
    lst = data.pop("pursuers")
    if "pursuer" in data or "teammates" in data:
        raise ScenarioError("give the pursuers either as [pursuer] or as [[pursuers]], not both")
    if not isinstance(lst, list) or not lst or not all(isinstance(m, dict) for m in lst):
        raise ScenarioError(f"[[pursuers]] must be a list of 1..{MAX_PURSUERS} tables (x, y, "
                            "theta, optional law and opponent tables)")  # fmt: skip
    mates = []
    base = {sec: dict(data.get(sec, {})) for sec in ("law", "opponent")}
    for j, entry in enumerate(lst, start=1):
        entry = dict(entry)
        unknown = set(entry) - {"x", "y", "theta", "law", "opponent"}
        if unknown:
            raise ScenarioError(f"unknown key pursuers[{j}].{sorted(unknown)[0]}: allowed x, y, "
                                "theta, law, opponent")  # fmt: skip
        own = {}
        for sec in ("law", "opponent"):
            if sec in entry:
                if not isinstance(entry[sec], dict):
                    raise ScenarioError(f"pursuers[{j}].{sec} must be a table")
                own[sec] = {**base[sec], **entry.pop(sec)}
        if j == 1:
            data["pursuer"] = entry
            data.update(own)
        else:
            mates.append({"pose": entry, **own})
    data["teammates"] = mates
    return data


def _teammate(j: int, m: Any) -> Teammate:
    """One entry of ``teammates`` (the form :func:`_team_from_list` and ``to_dict`` give)."""
    if not isinstance(m, dict) or not isinstance(m.get("pose"), dict):
        raise ScenarioError(f"pursuers[{j}]: expected a table with x, y, theta")
    law = m.get("law")
    opp = m.get("opponent")
    return Teammate(
        _coerce(Pose, f"pursuers[{j}]", m["pose"]),
        None if law is None else _coerce(LawConfig, f"pursuers[{j}].law", law),
        None if opp is None else _coerce(OpponentConfig, f"pursuers[{j}].opponent", opp),
    )


def _builtin_dir():
    return resources.files("pe_mujoco.spec") / "builtin"


def list_scenarios() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def read_toml_file(path: str | Path, what: str) -> dict[str, Any]:
    """The parsed TOML file at ``path``; ScenarioError naming ``what`` (e.g. "sweep spec")
    if it does not exist or does not parse. The one reader of sweep and falsify specs."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{what} {str(p)!r} does not exist")
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{p}: malformed TOML: {e}") from None


def load_scenario_dict(name_or_path: str | Path) -> dict[str, Any]:
    """The raw nested dict of a built-in scenario name or a TOML file path."""
    p = Path(name_or_path)
    if str(name_or_path) in list_scenarios():
        text = (_builtin_dir() / f"{name_or_path}.toml").read_text()
        src = f"built-in scenario {name_or_path}"
    elif p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file {str(p)!r} does not exist")
        text, src = p.read_text(), str(p)
    else:
        raise ScenarioError(
            f"unknown scenario {str(name_or_path)!r}: allowed {', '.join(list_scenarios())} "
            "or a path to a .toml file"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{src}: malformed TOML: {e}") from None
    data.setdefault("name", p.stem if src == str(p) else str(name_or_path))
    return data


def parse_override(item: str) -> tuple[str, Any]:
    """'a.b=value' -> ('a.b', value); the value is read as a TOML literal, else a string."""
    if "=" not in item:
        raise ScenarioError(f"--set {item!r}: expected key=value (e.g. law.k=0.5)")
    key, raw = item.split("=", 1)
    key, raw = key.strip(), raw.strip()
    if not key:
        raise ScenarioError(f"--set {item!r}: empty key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``data`` with dotted-key overrides applied (validation happens after)."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for key, value in overrides.items():
        parts = key.split(".")
        if len(parts) == 1:
            out[key] = value
        elif len(parts) == 2:
            sec, sub = parts
            if sec not in _SECTIONS and sec != "mujoco":
                raise ScenarioError(
                    f"unknown section in key {key!r}: allowed {', '.join([*_SECTIONS, 'mujoco'])}"
                )
            out.setdefault(sec, {})
            if not isinstance(out[sec], dict):
                raise ScenarioError(f"[{sec}] must be a table")
            out[sec][sub] = value
        else:
            raise ScenarioError(f"key {key!r}: at most one dot (section.key)")
    return out


def get_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """A validated Scenario from a built-in name or TOML path, with dotted-key overrides."""
    data = load_scenario_dict(name_or_path)
    if overrides:
        data = apply_overrides(data, overrides)
    return scenario_from_dict(data, default_name=str(name_or_path))


PAPER_CASES = ("pursuit-case1", "pursuit-case2", "evasion-case1", "evasion-case2")
#: Cases where the theorem applies (issue 17): one the robot can carry out (every guarantee
#: should hold in both models), one where wheel saturation breaks a bound, one evasion.
THEOREM_CASES = ("pursuit-theorem2-envelope", "pursuit-theorem2-saturated", "evasion-theorem3-10s")
#: A team (issue 21): three Theorem-2 pursuers inside the robot's envelope.
TEAM_CASES = ("team-three-pursuers",)
#: What ``pe-mujoco reproduce`` runs: the paper's four cases, THEOREM_CASES, then TEAM_CASES.
REPRODUCE_CASES = PAPER_CASES + THEOREM_CASES + TEAM_CASES
