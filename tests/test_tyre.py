"""The tyre (pe_mujoco.engines.mujoco.tyre): friction demand saturating with slip speed.

A wheel that spins against the motion on a mu 0.02 patch and meets the mu 1 floor keeps its
load (MuJoCo's plain soft friction throws it off the floor); nominal runs, whose slip stays
below the saturation speed, are unchanged bit for bit; both kernels run the same tyre."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch
from pe_mujoco.engines.mujoco.plausibility import FIGURES, caster_static_load
from pe_mujoco.engines.mujoco.serial import Episode, build_physics, physical_summary
from pe_mujoco.engines.mujoco.tyre import TyreHook, friction_timeconst, saturation_slip
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.config import MujocoConfig
from pe_mujoco.spec.errors import ConfigError
from pe_mujoco.spec.scenarios import get_scenario


def test_friction_timeconst_saturates_the_demand():
    tc0, s_sat = 0.004, 0.1
    s = np.array([0.0, 0.05, 0.1, 0.5, 4.5])
    tc = friction_timeconst(tc0, s, s_sat)
    assert tc[:3] == pytest.approx([tc0] * 3)  # below s_sat: the model's own rows
    b0 = 2.0 / (0.95 * tc0)
    demand = 2.0 / (0.95 * tc) * s  # B_f(s) s
    assert demand == pytest.approx(b0 * np.minimum(s, s_sat))
    off = saturation_slip(0.0)  # the config's 0: off
    assert friction_timeconst(tc0, s, off) == pytest.approx([tc0] * 5)
    assert saturation_slip(0.1) == 0.1
    with pytest.raises(ConfigError, match="tyre_saturation_slip_m_s"):
        MujocoConfig(tyre_saturation_slip_m_s=-0.1)


def _regrip(s_sat: float, seconds: float = 1.5):
    """The pursuer at 1 m/s on a mu 0.02 patch (|x| <= 1 m), 0.5 m before its edge, both
    wheels commanded at -20 rad/s: they spin backwards on the patch (slip ~3 m/s), the robot
    coasts over the edge onto the mu 1 floor and re-grips. Per physics step, the driven
    wheels' loads (N); the tyre set before each 10 ms hold, as in an episode."""
    _, sp = build_physics(
        MujocoConfig(pass_through=True, low_friction_patches=[[0.0, 0.0, 1.0, 1.0, 0.02]])
    )
    sp.set_planar_state(C.PURSUER, (0.5, 0.0, 0.0), 1.0, 0.0)
    sp.set_planar_state(C.EVADER, (0.0, 30.0, 0.0))
    sp.forward()
    tyre = TyreHook()
    tyre.attach(sp, s_sat)
    loads, xmax = [], 0.0
    for k in range(int(round(seconds / 0.01))):
        tyre.control_step(k, sp)
        for _ in range(5):
            sp.set_wheel_command(C.PURSUER, -20.0, -20.0)
            sp.step()
            loads.append([sp.data.sensor(C.scoped(C.PURSUER, n)).data[0]
                          for n in C.WHEEL_LOAD_SENSORS])  # fmt: skip
            xmax = max(xmax, float(sp.data.qpos[0]))
    tyre.finish(0)
    m = sp.model
    static = 0.5 * (float(m.body_subtreemass[sp.robots[C.PURSUER].frame_body]) * 9.81
                    - 2.0 * caster_static_load(m, C.PURSUER))  # fmt: skip
    assert sp.warnings() == {}
    return np.array(loads) / static, xmax


def test_regrip_at_a_patch_edge_keeps_the_wheels_on_the_floor():
    plain, x_plain = _regrip(0.0)
    tyre, x_tyre = _regrip(C.TYRE_SATURATION_SLIP_M_S)
    assert x_plain > 1.0 and x_tyre > 1.0  # both crossed the edge onto the mu 1 floor
    # MuJoCo's plain soft friction: the re-grip throws a wheel off the floor (measured 7.6x)
    assert plain.max() > 3.0 and plain.min() < 0.01
    # the tyre: measured 1.11x, the lightest wheel at 0.51 of its static load
    assert tyre.max() <= 2.0 and tyre.min() >= 0.3


def test_nominal_runs_are_unchanged():
    """Nominal slip (the soft friction's creep, 4-7 mm/s) stays below s_sat: same run."""
    sc = get_scenario("pursuit-case1", {"capture_radius": 0.1, "t_final": 3.0,
                                        "mujoco.pass_through": True})  # fmt: skip
    on = Episode(sc).run()
    off_cfg = dataclasses.replace(Episode(sc).config, tyre_saturation_slip_m_s=0.0)
    off = Episode(sc, off_cfg).run()
    assert np.array_equal(on.rho, off.rho) and np.array_equal(on.delta, off.delta)


def test_batch_runs_the_serial_tyre_at_a_patch_edge():
    patch = [[0.0, 0.0, 2.0, 2.0, 0.02]]
    scs = [
        get_scenario("pursuit-case2", {
            "capture_radius": 0.1, "t_final": 4.0, "evader.y": y, "omega_max": 1.0,
            "mujoco.start_at_speed": False, "mujoco.low_friction_patches": patch,
        })
        for y in (-3.0, -4.0)
    ]  # fmt: skip
    rows = run_batch([BatchEpisode(s) for s in scs])
    for s, r in zip(scs, rows, strict=True):
        ps = physical_summary(Episode(s).run())
        assert ps["peak_contact_slip_m_s"] > C.TYRE_SATURATION_SLIP_M_S  # the tyre acted
        for key in FIGURES:
            assert r[key] == pytest.approx(ps[key], rel=1e-9, abs=1e-9), key


def test_a_run_that_raised_leaves_no_raised_rows_to_the_next():
    """The tyre restores the model's own time constants at the end, and takes them from the
    first attach to a ScenePhysics, so a run that raised mid-slide cannot pass its raised
    rows on to the next run on the same physics."""
    _, sp = build_physics(MujocoConfig(low_friction_patches=[[0.0, 0.0, 1.0, 1.0, 0.02]]))
    own = sp.model.pair_solreffriction[:, 0].copy()
    tyre = TyreHook()
    tyre.attach(sp, 0.1)
    sp.model.pair_solreffriction[:, 0] *= 7.0  # as if a run had raised them, then raised
    again = TyreHook()
    again.attach(sp, 0.1)
    assert np.array_equal(again.tc0, own[again.L.pairs])
    again.finish(0)
    assert np.array_equal(sp.model.pair_solreffriction[:, 0], own)


@pytest.mark.parametrize("form", ["python", "numba"])
def test_compiled_sample_equals_the_python_floats_path(form):
    """Both lanes' per-sample slip check, tyre.sample_step (plain Python) and its numba
    compilation episode.compiled.tyre_step, write the rows and say hot exactly as a reference
    on Python floats (the sensordata gathered, each wheel's slip, Python's max, the rows from
    friction_timeconst), on sensordata from slow creep to sliding wheels."""
    from math import sqrt

    from pe_mujoco.engines.mujoco import tyre

    if form == "numba":
        from pe_mujoco.engines.mujoco.episode.compiled import tyre_step as sample_step
    else:
        sample_step = tyre.sample_step

    _, sp = build_physics(MujocoConfig())
    hook = TyreHook()
    hook.attach(sp, 0.1)
    rng = np.random.default_rng(7)
    ref_rows = hook.rows.copy()
    ref_hot = hot = True
    for scale in (1e-3, 0.05, 0.3, 2.0, 1e-3, 1e-3, 0.5):
        sd = rng.normal(0.0, scale, size=hook.sd.shape)
        x, r = sd[hook.idx].tolist(), hook.L.radius
        slips = []
        for i in range(0, hook.idx.size, 4):
            sx, sy = x[i] - r * x[i + 3], x[i + 1] + r * x[i + 2]
            slips.append(sqrt(sx * sx + sy * sy))
        new_hot = max(slips) > 0.1
        if new_hot or ref_hot:
            s = np.array(slips)[hook.L.wheel]
            ref_rows[hook.flat] = friction_timeconst(hook.tc0, s, 0.1)
        ref_hot = new_hot
        rows = hook.rows.copy()
        hot = sample_step(
            sd, hook.idx, r, 0.1, hot, rows, hook.flat, hook.tc0, hook.wheel, hook.slips
        )
        hook.rows[:] = rows
        assert hot == ref_hot and rows.tobytes() == ref_rows.tobytes(), scale
    hook.finish(0)


class _FakeBatch:
    """What BatchTyreHook reads of a mujoco.batch.Batch: expanded time constants, bound
    sensordata."""

    def __init__(self, model, n: int, rng) -> None:
        self.tc = np.repeat(model.pair_solreffriction[None].copy(), n, axis=0)
        self.sd = rng.normal(0.0, 1e-3, size=(n, model.nsensordata))

    def expand(self, name):
        assert name == "pair_solreffriction"
        return self.tc

    def bind(self, name):
        assert name == "sensordata"
        return self.sd


def test_the_batched_tyres_two_forms_write_the_same_rows():
    """BatchTyreHook's numpy form (the Python lane) and its compiled form (compiled.
    batch_tyre_step) write the same time constants and hot flags bit for bit, on 5
    simulations with per-simulation saturation slips (one off), from creep to sliding, a
    NaN slip and a subset of simulations sampled."""
    from pe_mujoco.engines.mujoco.tyre import BatchTyreHook

    _, sp = build_physics(MujocoConfig())
    plans = [dataclasses.make_dataclass("P", [("config", object)])(MujocoConfig(
        tyre_saturation_slip_m_s=s)) for s in (0.1, 0.05, 0.2, 0.0, 0.1)]  # fmt: skip
    from pe_mujoco.engines.mujoco.episode.compiled import batch_tyre_step

    hooks = {}
    for form, kernel in (("numpy", None), ("numba", batch_tyre_step)):
        rng = np.random.default_rng(11)
        fake = _FakeBatch(sp.model, len(plans), rng)
        hook = BatchTyreHook(kernel)
        hook.start(plans, fake, sp)
        trace = []
        for k, scale in enumerate((1e-3, 0.05, 0.3, 2.0, 1e-3, 0.5, 1e-3)):
            fake.sd[:] = rng.normal(0.0, scale, size=fake.sd.shape)
            if k == 5:
                fake.sd[2, hook.L.cols[1, 0]] = np.nan
            ids = np.arange(len(plans)) if k % 2 == 0 else np.array([0, 2, 3])
            hook.control_step(k, fake, ids)
            trace.append((fake.tc.copy(), hook.hot.copy()))
        hooks[form] = trace
    for (a, ha), (b, hb) in zip(hooks["numpy"], hooks["numba"], strict=True):
        assert a.tobytes() == b.tobytes() and np.array_equal(ha, hb)
    hot = [h for _, h in hooks["numba"]]
    assert any(h.any() for h in hot) and not all(h.all() for h in hot)
