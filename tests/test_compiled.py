"""The compiled control step (pe_mujoco.engines.mujoco.episode.compiled) against the Python
path it replaces (PE_MUJOCO_COMPILED=0), to the bit: for every registered law (each of its
roles) and opponent, for the latency, noise and measured-speed options, the wheel layers'
limits and policies, and teams under both threat rules; serial runs (every Trajectory series)
and batched rows (every metric). A law or opponent without a compiled form must be listed in
PYTHON_PATH (it then runs on the Python path with one note), so a new registry entry fails
here until it has one or is listed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch
from pe_mujoco.engines.mujoco.episode import compiled
from pe_mujoco.engines.mujoco.episode.plan import build_plan
from pe_mujoco.engines.mujoco.serial import Episode
from pe_mujoco.spec.registry import LAWS, OPPONENTS
from pe_mujoco.spec.scenarios import get_scenario

#: Registered laws with no compiled form (the Python path): none. (The half-global law had
#: none while its scalar form called numpy's tan, an ulp off libm's on ~0.5 % of inputs.)
PYTHON_PATH: set[str] = set()
BASES = {"pursuit": "pursuit-case2", "evasion": "evasion-case1"}
SHORT = {"t_final": 1.5, "capture_radius": 0.1}
CASES = [
    (role, law, opp) for law, entry in LAWS.items() for role in entry.roles for opp in OPPONENTS
]


def _scenario(role, law, opp, **extra):
    return get_scenario(
        BASES[role],
        {**SHORT, "law.kind": law, "opponent.kind": opp, **OPPONENTS[opp].example, **extra},
    )


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def _serial_both(sc, monkeypatch, seed=3):
    monkeypatch.setenv(compiled.ENV, "1")
    a = Episode(sc, seed=seed).run()
    monkeypatch.setenv(compiled.ENV, "0")
    b = Episode(sc, seed=seed).run()
    monkeypatch.setenv(compiled.ENV, "1")
    return a, b


def _assert_same_run(a, b, what):
    assert (a.status, a.captured, a.capture_time, a.meta["event_time"]) == (
        b.status, b.captured, b.capture_time, b.meta["event_time"]), what  # fmt: skip
    for key in ("t", "rho", "delta", "gamma", "cmd_pursuer", "cmd_evader", "pursuer_pose",
                "evader_pose"):  # fmt: skip
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), (what, key)
    assert a.extra.keys() == b.extra.keys(), what
    for key, x in a.extra.items():
        assert np.array_equal(x, b.extra[key], equal_nan=True), (what, key)
    # the plausibility figures: the compiled step copies the monitor's records itself
    fa, fb = a.meta["hooks"]["plausibility"], b.meta["hooks"]["plausibility"]
    assert fa.keys() == fb.keys() and all(_same(fa[k], fb[k]) for k in fa), what


def _assert_same_rows(ra, rb, what):
    for x, y in zip(ra, rb, strict=True):
        for key in x:
            if key != "wall_time_s":
                assert _same(x[key], y[key]), (what, key, x[key], y[key])


def test_every_registered_law_and_opponent_has_a_compiled_form_or_is_listed():
    for role, law, opp in CASES:
        why = compiled.compiled_form(build_plan(_scenario(role, law, opp)))
        assert (why is None) == (law not in PYTHON_PATH), (role, law, opp, why)


@pytest.mark.parametrize("role", sorted(BASES))
def test_the_compiled_step_is_the_python_step_to_the_bit(role, monkeypatch):
    """Every law of the role against every opponent, serial and batched."""
    cases = [c for c in CASES if c[0] == role and c[1] not in PYTHON_PATH]
    scs = [_scenario(*c) for c in cases]
    for case, sc in zip(cases, scs, strict=True):
        _assert_same_run(*_serial_both(sc, monkeypatch), case)
    eps = [BatchEpisode(sc, seed=4) for sc in scs]
    ra = run_batch(eps)
    monkeypatch.setenv(compiled.ENV, "0")
    rb = run_batch(eps)
    _assert_same_rows(ra, rb, role)
    assert {r["status"] for r in ra} <= {"captured", "time_limit", "safety_breach"}


OPTIONS = [
    {"mujoco.pose_noise_m": 0.02, "mujoco.heading_noise_rad": 0.01, "mujoco.latency_steps": 3},
    {"mujoco.measured_opponent_speed": True},
    {"mujoco.hold_compensation": False, "mujoco.saturation_policy": "clip",
     "mujoco.max_linear_acceleration": 2.0, "mujoco.max_linear_jerk": 20.0,
     "mujoco.max_angular_acceleration": 10.0, "mujoco.max_angular_jerk": 100.0},
    {"mujoco.saturation_policy": "steer-first", "mujoco.servo_lag_s": 0.004,
     "mujoco.wheel_speed_limit_rad_s": 12.0},
]  # fmt: skip


@pytest.mark.parametrize("opts", OPTIONS, ids=["noise+latency", "measured", "limits", "steer"])
def test_options_compile_to_the_bit(opts, monkeypatch):
    scs = [
        _scenario("pursuit", "global", "sinusoids", **opts),
        _scenario("pursuit", "pure-pursuit", "constant", **opts),
        _scenario("evasion", "global", "tanh-los", **opts),
        _scenario("evasion", "global", "knots", **opts),
    ]
    for sc in scs:
        assert compiled.compiled_form(build_plan(sc)) is None
        _assert_same_run(*_serial_both(sc, monkeypatch), (sc.name, opts))
    for group in (scs[:2], scs[2:]):  # one role per batch
        eps = [BatchEpisode(sc, seed=7) for sc in group]
        ra = run_batch(eps)
        monkeypatch.setenv(compiled.ENV, "0")
        rb = run_batch(eps)
        monkeypatch.setenv(compiled.ENV, "1")
        _assert_same_rows(ra, rb, opts)


@pytest.mark.parametrize("rule", ["nearest", "weighted"])
@pytest.mark.parametrize("role", sorted(BASES))
def test_teams_compile_to_the_bit(rule, role, monkeypatch):
    opp = "tanh-los" if role == "evasion" else "sinusoids"
    extra = {"team.n": 3, "team.evader_rule": rule, "t_final": 2.0,
             "mujoco.pose_noise_m": 0.01}  # fmt: skip
    sc = _scenario(role, "global", opp, **extra)
    a, b = _serial_both(sc, monkeypatch)
    _assert_same_run(a, b, (rule, role))
    assert np.array_equal(a.extra["team_target"], b.extra["team_target"])
    eps = [BatchEpisode(sc, seed=s) for s in (1, 2)]
    ra = run_batch(eps)
    monkeypatch.setenv(compiled.ENV, "0")
    rb = run_batch(eps)
    _assert_same_rows(ra, rb, (rule, role))


class _OwnLaw:
    """A user's own pursuit law, not a class the compiled step knows: the half-global law
    through numpy's ``command`` (its form before it had a compiled one)."""

    def __init__(self, law) -> None:
        self.law = law

    def command(self, *args, **kwargs):
        return self.law.command(*args, **kwargs)

    def command_scalar(self, t, rho, delta, gamma, opponent_speed=None):
        v, w = self.law.command(t, rho, delta, gamma, opponent_speed)
        return float(v), float(w)

    def reorientation_error(self, rho, delta, gamma):
        return self.law.reorientation_error(rho, delta, gamma)


def test_a_law_without_a_compiled_form_runs_on_the_python_path_with_one_note(capsys, monkeypatch):
    from pe_mujoco.spec.registry import LawKind

    entry = LAWS["half-global"]
    monkeypatch.setitem(LAWS, "half-global",
                        LawKind(entry.roles, lambda s: _OwnLaw(entry.build(s))))  # fmt: skip
    sc = _scenario("pursuit", "half-global", "constant")
    plan = build_plan(sc)
    assert "_OwnLaw" in compiled.compiled_form(plan)
    compiled._NOTED.clear()
    rows = run_batch([BatchEpisode(sc), BatchEpisode(sc, seed=1)])
    Episode(sc).run()
    err = capsys.readouterr().err
    assert err.count("pe-mujoco: note: law _OwnLaw") == 1
    assert rows[0]["status"] in ("captured", "time_limit")


def test_cpython_hypot_and_numpy_sum_are_reproduced():
    rng = np.random.default_rng(0)
    x = rng.normal(size=20000) * rng.choice([1e-300, 1e-3, 1.0, 1e3, 1e300], 20000)
    y = rng.normal(size=20000) * rng.choice([1e-310, 1e-3, 1.0, 1e3], 20000)
    special = [(0.0, 0.0), (-0.0, 3.0), (math.inf, 1.0), (1.0, -math.inf), (math.nan, 1.0),
               (5e-324, 5e-324), (3.0, 4.0)]  # fmt: skip
    for a, b in [*zip(x.tolist(), y.tolist(), strict=True), *special]:
        got, want = compiled._hypot(a, b), math.hypot(a, b)
        assert got == want or (math.isnan(got) and math.isnan(want)), (a, b)
    for n in (*range(1, 20), 64, 128):
        for _ in range(200):
            v = rng.normal(size=n) * rng.choice([1e-3, 1.0, 1e3], n)
            assert compiled._np_sum(v, n) == float(np.sum(v)), v


def test_the_compiled_laws_are_the_controllers_own_functions():
    """One definition: the kernel compiles controllers/' scalar cores, not copies of them."""
    from controllers import baselines, evasion, pursuit, strategies, wheels

    pairs = [
        (compiled._pursuit, pursuit.pursuit_law_scalar_core),
        (compiled._evasion, evasion.evasion_law_scalar_core),
        (compiled._pure, baselines.pure_pursuit_scalar_core),
        (compiled._half, baselines.half_global_scalar_core),
        (compiled._tanh_los, strategies.tanh_los_scalar_core),
        (compiled._rate_limit, wheels.rate_limit),
        (compiled._sat, wheels._saturate),
    ]
    for jitted, source in pairs:
        assert jitted.py_func is source
    args = (2.0, 0.3, -1.1, 1.0, 0.2, 1.0, 5.0, 0.1)
    assert compiled._pursuit(*args) == pursuit.pursuit_law_scalar_core(*args)


@pytest.mark.parametrize("role", sorted(BASES))
def test_measured_speed_against_every_opponent_compiles_to_the_bit(role, monkeypatch):
    """With the measured opponent speed the plan does not tabulate a time-only opponent (the
    Python path calls its numpy ``command`` each sample); the compiled step tabulates the same
    function on the block's times: the same doubles, for every registered opponent."""
    for opp in OPPONENTS:
        sc = _scenario(role, "global", opp, **{"mujoco.measured_opponent_speed": True})
        _assert_same_run(*_serial_both(sc, monkeypatch), (role, opp))


def test_a_chassis_contact_ends_the_compiled_run_as_the_python_one(monkeypatch):
    """Without pass-through the compiled step leaves an episode pending near the evader, the
    kernel reads MuJoCo's contacts and resumes it: the same contact, at the same sample."""
    sc = get_scenario("pursuit-case2", {"t_final": 8.0, "capture_radius": 0.1, "evader.x": 3.0,
                                        "evader.y": 0.5, "mujoco.pass_through": False})  # fmt: skip
    a, b = _serial_both(sc, monkeypatch)
    assert a.status == "contact"
    _assert_same_run(a, b, "contact")
    eps = [BatchEpisode(sc, seed=s) for s in (0, 1)]
    ra = run_batch(eps)
    monkeypatch.setenv(compiled.ENV, "0")
    rb = run_batch(eps)
    assert [r["status"] for r in ra] == ["contact", "contact"]
    _assert_same_rows(ra, rb, "contact")


def test_a_sliding_tyre_run_compiles_to_the_bit(monkeypatch):
    """Wheels spinning on a mu 0.02 patch (the tyre acts: the compiled step's tyre sample
    writes the friction rows) end as on the Python path: every series, the figures."""
    patch = [[0.0, 0.0, 2.0, 2.0, 0.02]]
    sc = get_scenario("pursuit-case2", {
        "capture_radius": 0.1, "t_final": 2.5, "evader.y": -3.0, "omega_max": 1.0,
        "mujoco.start_at_speed": False, "mujoco.low_friction_patches": patch,
    })  # fmt: skip
    a, b = _serial_both(sc, monkeypatch)
    assert a.meta["hooks"]["plausibility"]["peak_contact_slip_m_s"] > 0.1  # the tyre acted
    _assert_same_run(a, b, "tyre")
