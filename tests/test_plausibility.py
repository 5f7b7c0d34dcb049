"""Contact plausibility: the monitor against mj_contactForce, the model's contact in slip,
starts and patches without jolts, the envelope verdict and the motor bounds (model tier)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from pe_mujoco.engines.mujoco.plausibility import (
    BUFFER_BYTES,
    FIGURES,
    Envelope,
    PlausibilityMonitor,
    caster_static_load,
    drive_straight,
    envelope_of,
    figures_of,
    replay_contacts,
    verdict,
)
from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config, physical_summary
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.config import MujocoConfig
from pe_mujoco.spec.errors import ConfigError
from pe_mujoco.spec.robots import robot
from pe_mujoco.spec.scenarios import get_scenario

R = robot()  # the default robot (pe_mujoco.spec.robots)

G = 9.81
WEIGHT = R.mass_kg * G
#: what one caster carries at rest (its mount's preload and the ball), N
CASTER_STATIC = caster_static_load(build_physics(MujocoConfig())[1].model)
STATIC = 0.5 * (WEIGHT - 2.0 * CASTER_STATIC)  # N per driven wheel


def _episode(case="pursuit-case1", **over):
    sc = get_scenario(case, {"capture_radius": 0.1, "mujoco.pass_through": True, **over})
    ep = Episode(sc, mujoco_config(sc))
    return ep, ep.run()


def test_monitor_equals_contact_force_replay():
    """Sensor histories read once per control step = every contact, every physics step."""
    ep, tr = _episode(t_final=1.5, **{"mujoco.floor_friction": 0.05})
    fig = figures_of(tr)
    ref = replay_contacts(ep, tr)
    for key in FIGURES:
        for name in (key, f"pursuer_{key}", f"evader_{key}"):
            assert fig[name] == pytest.approx(ref[name], rel=1e-9, abs=1e-12), name
    assert fig["peak_contact_slip_m_s"] > 0.3  # the pursuer's wheels do slide here


@pytest.mark.parametrize("mu", [0.05, 0.15, 0.3])
def test_sliding_wheels_stay_on_the_floor(mu):
    """At speed, paper gains: before the model fix 85 % / 69 % / 0.1 % of the steps had a
    driven wheel off the floor (mu 0.1 / 0.15 / 0.3) and normal forces 30 times the load."""
    _, tr = _episode(t_final=6.0, **{"mujoco.floor_friction": mu})
    fig = figures_of(tr)
    assert fig["unloaded_fraction"] <= 0.01
    assert fig["peak_wheel_load_ratio"] <= 3.0
    assert fig["plausible"], fig["implausible"]


def test_hard_turn_on_ice_keeps_both_wheels_loaded():
    """The old slip test's turn (1.2 m/s, 1 rad/s at mu 0.05): 79 % of steps had fewer than
    two wheels loaded before the fix."""
    physics, sp = build_physics(MujocoConfig(floor_friction=0.05, pass_through=True))
    r = sp.pursuer
    sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0), 1.2, 1.0)
    sp.set_planar_state(C.EVADER, (0.0, 30.0, 0.0))
    sp.forward()
    loads, lat = [], []
    wl, wr = (1.2 - 0.2) / R.rolling_radius_m, (1.2 + 0.2) / R.rolling_radius_m
    for _ in range(1000):
        sp.set_wheel_command(C.PURSUER, wl, wr)
        sp.step()
        loads.append([sp.data.sensor(C.scoped(C.PURSUER, n)).data[0] for n in
                      C.WHEEL_LOAD_SENSORS])  # fmt: skip
        lat.append(sp.velocity_body(C.PURSUER)[1])
    loads = np.array(loads)
    assert np.mean(loads.min(axis=1) < 0.01 * STATIC) <= 0.01
    assert loads.max() <= 3.0 * STATIC
    assert np.max(np.abs(lat)) > 0.2  # and it does slide sideways
    assert r.wheel_geoms.size == 2


def test_home_keyframe_rests_on_the_wheels():
    _, sp = build_physics(MujocoConfig())
    m, d = sp.model, sp.data
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, C.HOME_KEY)
    assert key >= 0
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_step(m, d, 500)
    assert sp.warnings() == {}
    for role in C.ROLES:
        wheels = [d.sensor(C.scoped(role, n)).data[0] for n in C.WHEEL_LOAD_SENSORS]
        casters = [d.sensor(C.scoped(role, n)).data[0] for n in C.CASTER_LOAD_SENSORS]
        assert wheels == pytest.approx([STATIC, STATIC], rel=1e-3)
        # the sprung caster mounts hold their assemblies: the casters touch at zero load
        assert max(casters) <= 1e-3 * WEIGHT
        assert CASTER_STATIC == pytest.approx(0.0, abs=1e-3)  # N
        assert sp.axle_height_m(role) == pytest.approx(R.settled_axle_height_m, abs=2e-6)


def _straight(patches, x0, v=1.0, seconds=2.0, mu=1.0, start_at_speed=True):
    """Drive the pursuer straight along +x from x0; per-step (wheel loads, torques)."""
    _, sp = build_physics(
        MujocoConfig(floor_friction=mu, pass_through=True, low_friction_patches=patches)
    )
    sp.set_planar_state(C.PURSUER, (x0, 0.0, 0.0), v if start_at_speed else 0.0, 0.0)
    sp.set_planar_state(C.EVADER, (0.0, 30.0, 0.0))
    sp.forward()
    loads, tau = drive_straight(sp, v, seconds)
    return loads, tau, sp


def test_patches_are_flush_no_jolt_crossing_or_starting_on_one():
    # crossing a patch of the floor's own friction: nothing may change (no step, no spike)
    same = [[1.0, 0.0, 0.5, 1.0, 1.0]]
    loads, tau, sp = _straight(same, x0=0.0)
    ref, tau_ref, _ = _straight((), x0=0.0)
    assert loads.max() <= 1.05 * STATIC
    # the seam between two flush boxes: < 0.1 N m (the old 2 mm step doubled the torque)
    assert tau.max() <= tau_ref.max() + 0.1
    assert sp.warnings() == {}
    # a low-friction patch: the wheels keep their load on and off it
    loads, _, _ = _straight([[1.0, 0.0, 0.5, 1.0, 0.05]], x0=0.0)
    assert loads.min() >= 0.8 * STATIC and loads.max() <= 1.2 * STATIC
    # starting on a patch is starting at the ride height: no jolt at t = 0
    loads, tau, _ = _straight([[0.0, 0.0, 0.5, 0.5, 0.3]], x0=0.0, seconds=0.2)
    assert loads.max() <= 1.02 * STATIC
    assert tau.max() < 0.5


def test_patch_geometry_checks():
    with pytest.raises(ValueError, match="overlap"):
        build_physics(MujocoConfig(low_friction_patches=[[0, 0, 1, 1, 0.1], [1.5, 0, 1, 1, 0.1]]))


def test_start_above_the_wheel_speed_limit_is_saturated_not_braked():
    """(1.7 m/s, 2 rad/s) needs 21 rad/s on the outer wheel: with a 12 rad/s limit the robot
    starts at the saturated wheel speeds (scale policy), not braked at full torque."""
    _, sp = build_physics(MujocoConfig(pass_through=True, wheel_speed_limit_rad_s=12.0))
    sp.set_planar_state(C.PURSUER, (0.0, 0.0, 0.0), 1.7, 2.0)
    sp.set_planar_state(C.EVADER, (0.0, 30.0, 0.0))
    sp.forward()
    wl, wr = sp.wheel_speed_rad_s(C.PURSUER)
    assert max(abs(wl), abs(wr)) == pytest.approx(12.0)
    assert (wr - wl) / (wr + wl) == pytest.approx(0.2 * 2.0 / 1.7)  # curvature kept
    fwd, lat, wz = sp.velocity_body(C.PURSUER)
    assert fwd == pytest.approx(0.5 * R.rolling_radius_m * (wl + wr))
    sp.step(5)
    assert np.abs(sp.wheel_torque_nm(C.PURSUER)).max() < 0.5


def test_envelope_verdict_names_the_figure():
    env = Envelope.derive(
        1.0, 10.0, com_height_m=0.082, caster_arm_m=0.19, track_m=0.4, wheel_radius_m=0.1,
        weight_n=166.77,
    )  # fmt: skip
    ok = {"unloaded_fraction": 0.0, "peak_wheel_load_ratio": 1.2,
          "peak_caster_load_fraction": 0.02, "contact_energy_injected_j": 0.01}  # fmt: skip
    assert verdict(ok, env) == []
    (msg,) = verdict(dict(ok, peak_caster_load_fraction=0.75), env)
    assert msg == "peak_caster_load_fraction=0.75 > 0.7259"  # (2 tau + mu W |r - h|) / (W L)
    (msg,) = verdict(dict(ok, unloaded_fraction=1e-5), env)  # a wheel may never lift
    assert msg.startswith("unloaded_fraction=1e-05 > 0")
    assert verdict(dict(ok, peak_wheel_load_ratio=math.nan), env)  # not measured = not plausible


def test_envelope_is_derived_from_the_robot():
    """models/README.md, "Plausibility envelope": h, L, b, r, W read from the compiled
    scene; wheels 1 + 2 mu h / b (lateral transfer at a = mu g); casters
    max(mu W h, 2 tau_max + mu W |r - h|) / (W L) (pitch balance with the wheels' spin-up)."""
    _, sp = build_physics(MujocoConfig(floor_friction=2.0, torque_limit_nm=1.0))
    env = envelope_of(sp.model)
    h = (R.mass_kg - 2.0) / R.mass_kg * (R.settled_axle_height_m - 0.02) + (
        2.0 / R.mass_kg
    ) * R.settled_axle_height_m  # chassis 2 cm below the axle, 1 kg wheels on it
    r = R.rolling_radius_m
    h += r - R.settled_axle_height_m  # from the contact points
    assert env.max_caster_load_fraction == pytest.approx(2.0 * h / 0.19, rel=1e-3)  # grip
    assert env.max_wheel_load_ratio == pytest.approx(1.0 + 2.0 * 2.0 * h / R.track_m, rel=1e-3)
    assert env.max_unloaded_fraction == 0.0
    # the default motors (10 N m) on a slippery floor: mu never below 1, the motors' reaction
    slippery = build_physics(MujocoConfig(floor_friction=0.05))[1]
    spin = (2.0 * R.torque_limit_nm / WEIGHT + abs(r - h)) / 0.19
    assert envelope_of(slippery.model).max_caster_load_fraction == pytest.approx(spin, 1e-3)
    assert 0.72 < spin < 0.73


def test_monitor_copies_only_used_columns_into_a_bounded_buffer():
    _, sp = build_physics(MujocoConfig())
    m = sp.model
    for nsim in (1, 32, 512):
        mon = PlausibilityMonitor(m, nsim=nsim)
        assert mon._buf is None  # allocated at the first record (a direct reduction has none)
        mon.record(np.zeros((nsim, m.nhistory)) if nsim > 1 else np.zeros(m.nhistory))
        assert mon._buf.shape == mon.buffer_shape and mon._buf.nbytes <= BUFFER_BYTES
        # one simulation buffers whole history rows (a memcpy), a batch the columns read
        width = m.nhistory if nsim == 1 else len(mon.layout.cols)
        assert mon._buf.shape[-1] == width and len(mon.layout.cols) < m.nhistory
    # per robot: 2 wheel + 2 caster loads, 2 x 3 linvel, 2 x 2 angvel, per sample; + times
    n = mon.layout.n
    assert len(mon.layout.cols) == 2 * 14 * n + n


@pytest.mark.parametrize(
    "field,value",
    [("motor_kv", 1e5), ("torque_limit_nm", 1e4), ("wheel_speed_limit_rad_s", 400.0)],
)
def test_absurd_motor_settings_are_refused(field, value):
    with pytest.raises(ConfigError, match=rf"mujoco\.{field}=.*allowed 0 < value <="):
        MujocoConfig(**{field: value})


def test_summary_reports_plausibility():
    _, tr = _episode(t_final=1.0)
    s = physical_summary(tr)
    for key in FIGURES:
        assert math.isfinite(s[key]) and math.isfinite(s[f"pursuer_{key}"])
    assert s["plausible"] is True and s["implausible"] == ""
    assert s["peak_caster_load_fraction"] <= 0.05  # nominal: casters carry no weight


def test_bench_plausibility_smoke(capsys):
    """experiments/bench_plausibility.py runs (it crashed on the kernel's hook list) and
    prints its ratios and the batch monitor's buffer (within BUFFER_BYTES)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "experiments" / "bench_plausibility.py"
    spec = importlib.util.spec_from_file_location("bench_plausibility", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    best = bench.main(["--smoke"])
    out = capsys.readouterr().out
    assert "ratio to bare" in out and "plausibility hook costs" in out and "batch of 4" in out
    assert best["hook"] > 0 and best["no_hook"] > 0 and best["batch"] > 0


def test_monitor_figures_do_not_depend_on_the_chunking():
    """The buffer's length follows the batch size; the figures must not (bit for bit)."""
    ep, tr = _episode(t_final=1.0, **{"mujoco.floor_friction": 0.3})
    hist = []

    class Grab(PlausibilityMonitor):
        def record(self, history, active=None):
            hist.append(np.array(history))
            super().record(history, active)

    ep2 = Episode(ep.scenario, ep.config)
    mon = Grab(ep2.sp.model, robot=ep2.sp.robot_spec)
    ep2.reset()
    for _ in range(100):
        mujoco.mj_step(ep2.sp.model, ep2.sp.data, ep2.nsub)
        mon.record(ep2.sp.data.history)
    ref = mon.results()[0]
    for chunk in (1, 7, 33):
        other = PlausibilityMonitor(ep2.sp.model, chunk=chunk, robot=ep2.sp.robot_spec)
        for h in hist:
            other.record(h)
        assert other.results()[0] == ref


def test_contact_probe_agrees_with_the_monitor():
    """experiments/contact_probe.py (mj_contactForce after every physics step) gives the
    monitor's (touch sensors) peak wheel load and caster load on a slip-patch smoke row."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(
        "contact_probe", root / "experiments" / "contact_probe.py"
    )
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    (row,) = probe.main(
        [str(root / "experiments" / "studies" / "slip_patches.toml"), "--smoke", "--limit", "1"]
    )
    mon = row["monitor"]
    assert row["steps"] > 0
    assert row["load"] == pytest.approx(mon["peak_wheel_load_ratio"], rel=1e-9)
    assert row["caster"] == pytest.approx(mon["peak_caster_load_fraction"], rel=1e-9, abs=1e-12)
    assert row["unloaded_pct"] == pytest.approx(100.0 * mon["unloaded_fraction"], abs=1e-9)


def _numpy_reduce(mon, H, M):
    """The monitor's reduction in numpy's vectorised form, written here independently of
    the module's two: the accumulators and simulation 0's series, from zero."""
    L, n = mon.layout, mon.layout.n
    order = np.argsort(H[..., L.time_idx], axis=-1)
    Mf = M[..., None]
    out = {}
    for role in L.names:
        a = {k: np.zeros(mon.nsim) for k in ("unl", "cst", "pw", "pc", "ps", "work", "wmin")}
        Fw, Fc = H[..., L.wheel_load[role]], H[..., L.caster_load[role]]
        v, w = H[..., L.linvel[role]], H[..., L.angvel[role]]
        loaded = Fw >= 0.01 * L.static_load[role]
        a["unl"] = ((~loaded.all(axis=-1)) & Mf).sum(axis=(0, 2)).astype(float)
        over = L.caster_static[role] + 0.01 * L.weight[role]
        a["cst"] = ((Fc > over).any(axis=-1) & Mf).sum(axis=(0, 2)).astype(float)
        a["pw"] = np.maximum(0.0, np.where(Mf, Fw.max(-1), 0).max((0, 2)))
        a["pc"] = np.maximum(0.0, np.where(Mf, Fc.max(-1), 0).max((0, 2)))
        r = L.radius
        slip = np.where(
            loaded & Mf[..., None],
            np.hypot(v[..., 0] - r * w[..., 1], v[..., 1] + r * w[..., 0]),
            0.0,
        )
        a["ps"] = np.maximum(0.0, slip.max(axis=(0, 2, 3)))
        P = np.take_along_axis(np.where(Mf, (Fw * v[..., 2]).sum(-1), 0.0), order, axis=-1)
        steps = P.transpose(1, 0, 2).reshape(mon.nsim, -1) * mon.dt
        Wk = np.cumsum(np.concatenate([np.zeros((mon.nsim, 1)), steps], axis=1), axis=1)[:, 1:]
        wmin = np.minimum(np.minimum.accumulate(Wk, axis=1), 0.0)
        a["inj"] = np.maximum(0.0, (Wk - wmin).max(axis=1))
        a["work"], a["wmin"] = Wk[:, -1], wmin[:, -1]
        a["series"] = (Fw[:, 0].min(axis=(1, 2)), Fc[:, 0].max(axis=(1, 2)),
                       slip[:, 0].max(axis=(1, 2)))  # fmt: skip
        out[role] = a
    return out, n


def test_compiled_reduction_equals_numpy_to_the_bit(monkeypatch):
    """The monitor's two reductions, plausibility._reduce (numpy, the Python lane) and
    episode.compiled.monitor_reduce (numba, the compiled lane), give the same accumulators
    and series bit for bit, and both equal an independent numpy reference, on a run's sensor
    histories: one simulation (whole history rows) and a batch of three with masked
    records, in one reduction and in chunks of 7 records (the running sums carried)."""
    from pe_mujoco.engines.mujoco import plausibility
    from pe_mujoco.engines.mujoco.episode import compiled

    ep, _ = _episode(t_final=1.0)
    sp = ep.sp
    ep.reset()
    hist = []
    for _ in range(60):
        mujoco.mj_step(sp.model, sp.data, ep.nsub)
        hist.append(np.array(sp.data.history))
    rng = np.random.default_rng(3)
    names = {"unl": "unloaded", "cst": "caster_steps", "pw": "peak_wheel",
             "pc": "peak_caster", "ps": "peak_slip", "work": "work", "wmin": "work_min",
             "inj": "peak_inject"}  # fmt: skip
    series = ("wheel_load_min_n", "caster_load_max_n", "contact_slip_max_m_s")
    for nsim in (1, 3):
        rows = [np.stack([hist[(i + 7 * s) % len(hist)] for s in range(nsim)]) for i in range(60)]
        mask = rng.random((60, nsim)) < 0.8 if nsim > 1 else np.ones((60, 1), bool)
        runs = {}
        for form, fn in (("numpy", plausibility._reduce), ("numba", compiled.monitor_reduce)):
            monkeypatch.setattr(plausibility, "_reducer", lambda fn=fn: fn)
            for chunk in (64, 7):
                mon = PlausibilityMonitor(sp.model, nsim=nsim, chunk=chunk, series=True,
                                          robot=sp.robot_spec)  # fmt: skip
                for h, m in zip(rows, mask, strict=True):
                    mon.record(h if nsim > 1 else h[0], m if nsim > 1 else None)
                mon._flush()
                runs[form, chunk] = mon
        H = np.stack(rows)[..., mon.layout.cols]
        ref, _ = _numpy_reduce(mon, H, mask)
        for (form, chunk), mon in runs.items():
            for role, a in ref.items():
                for short, key in names.items():
                    got = mon._acc[role][key].tobytes()
                    assert a[short].tobytes() == got, (nsim, form, chunk, role, key)
                for x, name in zip(a["series"], series, strict=True):
                    assert x.tobytes() == mon.series_values(f"{role}_{name}").tobytes()
        assert any(mon._acc[r]["peak_inject"].max() > 0 for r in ref)  # not all zeros
