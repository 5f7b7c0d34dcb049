"""Rerun recordings: read back with rerun's own reader and compared with the trajectories."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader
from scipy.spatial.transform import Rotation

import pe_mujoco.outputs.recording as recording_module
from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.outputs.recording import (
    APP_ID,
    TIMELINE,
    _Batch,
    read_recording,
    record_run,
    yaw_to_quaternion_xyzw,
)
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.spec.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def runs():
    """pursuit-case1 cut to 3 s: kinematic reference and MuJoCo run."""
    from pe_mujoco.engines.mujoco.serial import simulate_mujoco

    scenario = get_scenario("pursuit-case1", {"t_final": 3.0})
    return scenario, {"kinematic": simulate(scenario), "mujoco": simulate_mujoco(scenario)}


@pytest.fixture(scope="module")
def recording(runs, tmp_path_factory):
    scenario, trajs = runs
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    assert record_run(scenario, trajs, path) == path
    return path, read_recording(path)


def _yaw_of_xyzw(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def test_file_holds_one_recording_and_a_blueprint(recording):
    path, _ = recording
    reader = RrdReader(path)
    recs = reader.recordings()
    assert len(recs) == 1 and recs[0].application_id == APP_ID
    assert len(reader.blueprints()) == 1


def _series(data, entity: str) -> np.ndarray:
    return data[entity]["Scalars:scalars"]


@pytest.mark.parametrize("model", ["kinematic", "mujoco"])
def test_polar_errors_and_commands_match_the_trajectory(runs, recording, model):
    _, trajs = runs
    _, data = recording
    tr: Trajectory = trajs[model]
    rho = data[f"/plots/range/{model}"]
    np.testing.assert_allclose(rho[TIMELINE], tr.t, atol=1e-9)
    np.testing.assert_array_equal(rho["Scalars:scalars"][:, 0], tr.rho)
    # delta, gamma, gamma_tilde
    want = np.column_stack([tr.delta, tr.gamma, tr.reorientation_error])
    np.testing.assert_array_equal(_series(data, f"/plots/angles/{model}"), want)
    speed = _series(data, f"/plots/speed/{model}")
    turn = _series(data, f"/plots/turn_rate/{model}")
    np.testing.assert_array_equal(
        speed[:, :2], np.column_stack([tr.cmd_pursuer[:, 0], tr.cmd_evader[:, 0]])
    )
    np.testing.assert_array_equal(
        turn[:, :2], np.column_stack([tr.cmd_pursuer[:, 1], tr.cmd_evader[:, 1]])
    )


@pytest.mark.parametrize("model", ["kinematic", "mujoco"])
def test_poses_and_trails_match_the_trajectory(runs, recording, model):
    _, trajs = runs
    _, data = recording
    tr = trajs[model]
    for role, pose in (("pursuer", tr.pursuer_pose), ("evader", tr.evader_pose)):
        tf = data[f"/world/{model}/{role}"]
        np.testing.assert_allclose(tf[TIMELINE], tr.t, atol=1e-9)
        # rerun stores float32: ~1e-6 relative
        np.testing.assert_allclose(tf["Transform3D:translation"][:, :2], pose[:, :2], atol=1e-5)
        yaw = _yaw_of_xyzw(tf["Transform3D:quaternion"])
        np.testing.assert_allclose(_wrap(yaw - pose[:, 2]), 0.0, atol=1e-5)
        trail = data[f"/world/{model}/{role}_trail"]["Points3D:positions"]
        np.testing.assert_allclose(trail[:, :2], pose[:, :2], atol=1e-5)


def test_mujoco_extra_series_are_logged(runs, recording):
    _, trajs = runs
    _, data = recording
    ex = trajs["mujoco"].extra
    p, e = "pursuer", "evader"
    panels = {
        "wheel_speed": [ex[f"{p}_wheel_speed_rad_s"], ex[f"{p}_wheel_cmd_rad_s"],
                        ex[f"{e}_wheel_speed_rad_s"], ex[f"{e}_wheel_cmd_rad_s"]],
        "wheel_torque": [ex[f"{p}_wheel_torque_nm"], ex[f"{e}_wheel_torque_nm"]],
        "saturation": [ex[f"{p}_saturated"], ex[f"{e}_saturated"]],
        "lateral_slip": [ex[f"{p}_lateral_slip_m_s"], ex[f"{e}_lateral_slip_m_s"]],
        "tilt": [ex[f"{p}_roll_pitch_rad"], ex[f"{e}_roll_pitch_rad"]],
    }  # fmt: skip
    n = len(trajs["mujoco"].t)
    for panel, parts in panels.items():
        want = np.column_stack([np.asarray(a, dtype=float).reshape(n, -1) for a in parts])
        np.testing.assert_array_equal(_series(data, f"/plots/{panel}/mujoco"), want)
    # measured speeds follow the commanded ones in the speed panel
    speed = _series(data, "/plots/speed/mujoco")
    np.testing.assert_array_equal(speed[:, 2], ex[f"{p}_forward_speed_m_s"])
    # the kinematic run has no wheels
    assert "/plots/wheel_speed/kinematic" not in data


def test_series_are_named(recording):
    path, _ = recording
    names = {}
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        if chunk.is_static and "SeriesLines:names" in batch.column_names:
            names[chunk.entity_path] = batch.column("SeriesLines:names").to_pylist()[0]
    assert names["/plots/angles/mujoco"] == ["δ (mujoco)", "γ (mujoco)", "γ̃ (mujoco)"]
    assert names["/plots/speed/kinematic"] == ["v pursuer (kinematic)", "v evader (kinematic)"]
    assert "pursuer left cmd (mujoco)" in names["/plots/wheel_speed/mujoco"]


def test_bounds_and_events(runs, recording):
    scenario, trajs = runs
    _, data = recording
    levels = _series(data, "/plots/range/bounds/levels")
    assert levels.shape == (2, 2)  # max-range bound and capture radius, at t0 and t_end
    assert levels[0, 0] == levels[1, 0] > 15.0
    np.testing.assert_array_equal(levels[:, 1], scenario.capture_radius)
    for model, tr in trajs.items():
        ev = data[f"/events/{model}"]
        assert ev[TIMELINE][0] == pytest.approx(tr.t[0])
        assert ev[TIMELINE][-1] == pytest.approx(tr.t[-1])
        assert "start" in str(ev["TextLog:text"][0])


def test_a_bare_trajectory_and_bad_keys(runs, tmp_path):
    scenario, trajs = runs
    path = record_run(scenario, trajs["kinematic"], tmp_path / "one.rrd")
    assert "/plots/range/kinematic" in read_recording(path, prefix="/plots/range")
    with pytest.raises(ValueError, match="at least one"):
        record_run(scenario, {}, tmp_path / "none.rrd")
    with pytest.raises(ValueError, match="without '/'"):
        record_run(scenario, {"a/b": trajs["kinematic"]}, tmp_path / "bad.rrd")


def test_evasion_logs_phi_and_delta_tilde(tmp_path):
    scenario = get_scenario("evasion-case1", {"t_final": 2.0})
    tr = simulate(scenario)
    data = read_recording(record_run(scenario, {"kinematic": tr}, tmp_path / "e.rrd"))
    angles = _series(data, "/plots/angles/kinematic")  # delta, gamma, delta_tilde, phi
    np.testing.assert_array_equal(angles[:, 2], tr.reorientation_error)
    np.testing.assert_allclose(angles[:, 3], tr.gamma - np.pi)
    levels = _series(data, "/plots/range/bounds/levels")  # rho_min, capture radius
    np.testing.assert_array_equal(levels[:, 0], scenario.rho_min)


def _component_schemas(path: Path, entity: str) -> dict[str, tuple[str, dict]]:
    out: dict[str, tuple[str, dict]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path != entity:
            continue
        for f in chunk.to_record_batch().schema:
            meta = dict(f.metadata or {})
            if meta.get(b"rerun:kind") == b"data":
                out[f.name] = (str(f.type), meta)
    return out


def test_batched_columns_match_rerun_archetype_api(tmp_path):
    """The record-batch path writes the same component columns as log / send_columns."""
    t = np.linspace(0.0, 1.0, 11)
    v = np.column_stack([np.sin(t), np.cos(t)])
    pos = np.column_stack([t, 2 * t, 0 * t])
    quat = yaw_to_quaternion_xyzw(t)
    colors = [(10, 20, 30), (40, 50, 60)]

    fast_path, slow_path = tmp_path / "fast.rrd", tmp_path / "slow.rrd"
    rec = rr.RecordingStream("t", recording_id="fast")
    rec.save(fast_path)
    b = _Batch()
    b.scalars("s", t, v, ["a", "b"], colors, width=1.0)
    b.columns("p", t, rr.Transform3D.columns(translation=pos, quaternion=quat))
    b.static("p/box", rr.Boxes3D(half_sizes=[(1, 2, 3)], colors=[(1, 2, 3)]))
    b.send(rec)
    rec.disconnect()

    rec = rr.RecordingStream("t", recording_id="slow")
    rec.save(slow_path)
    idx = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.log("s", rr.SeriesLines(colors=colors, names=["a", "b"], widths=[1.0, 1.0]), static=True)
    rec.send_columns("s", indexes=idx, columns=rr.Scalars.columns(scalars=v))
    rec.send_columns(
        "p", indexes=idx, columns=rr.Transform3D.columns(translation=pos, quaternion=quat)
    )
    rec.log("p/box", rr.Boxes3D(half_sizes=[(1, 2, 3)], colors=[(1, 2, 3)]), static=True)
    rec.disconnect()

    for entity in ("/s", "/p", "/p/box"):
        fast, slow = _component_schemas(fast_path, entity), _component_schemas(slow_path, entity)
        assert fast and fast == slow, entity
    f, s = read_recording(fast_path), read_recording(slow_path)
    for entity in ("/s", "/p"):
        for col in s[entity]:
            np.testing.assert_array_equal(f[entity][col], s[entity][col])


def test_quaternion_convention_matches_scipy():
    rng = np.random.default_rng(0)
    yaw = rng.uniform(-4, 4, 20)
    rp = rng.uniform(-0.3, 0.3, (20, 2))
    want = Rotation.from_euler("ZYX", np.column_stack([yaw, rp[:, 1], rp[:, 0]])).as_quat()
    got = yaw_to_quaternion_xyzw(yaw, rp)
    # q and -q are the same rotation
    sign = np.sign(np.sum(got * want, axis=1, keepdims=True))
    np.testing.assert_allclose(got * sign, want, atol=1e-12)


def test_overhead_experiment_smoke_rerun(capsys):
    spec = importlib.util.spec_from_file_location(
        "pe_overhead", ROOT / "experiments" / "overhead.py"
    )
    overhead = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(overhead)
    # this checkout as its own baseline: the pairs' ratio is computed, near 1
    out = overhead.run(["--smoke", "--no-video", "--baseline", str(ROOT), "--breakdown"])
    assert out["rerun_overhead_ratio"] > 0.0 and out["rerun_samples"] > 100
    assert out["rerun_overhead_ratio_min"] <= out["rerun_overhead_ratio"]
    assert out["rerun_overhead_ratio"] <= out["rerun_overhead_ratio_max"]
    assert out["rerun_record_over_baseline"] > 0.0
    assert out["rerun_target_met"] == float(out["rerun_overhead_ratio_worst"] <= 0.05)
    assert out["breakdown_empty_file_s"] > 0.0 and out["breakdown_static_chunk_s"] > 0.0
    # the blueprint's part: a difference of paired wall times, below the whole recording
    assert out["rerun_blueprint_s"] < out["rerun_record_s"]
    text = capsys.readouterr().out
    assert "overhead" in text and "the target <= 5 %" in text and "baseline" in text
    assert "of which the blueprint" in text


def test_event_text_gives_the_event_located_time(runs, tmp_path):
    """The capture time between two samples (what summary.json says), not the sample's."""
    import dataclasses

    scenario, trajs = runs
    tr = trajs["mujoco"]
    located = float(tr.t[-1]) - 0.0037
    tr = dataclasses.replace(tr, captured=True, capture_time=located, status="captured")
    data = read_recording(record_run(scenario, {"mujoco": tr}, tmp_path / "c.rrd"))
    text = str(data["/events/mujoco"]["TextLog:text"][-1])
    assert f"capture at t = {located:.4f} s" in text
    assert f"sample at {tr.t[-1]:.3f} s" in text


def _static_values(path: Path, entity: str) -> dict[str, list]:
    out: dict[str, list] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path == entity and chunk.is_static:
            batch = chunk.to_record_batch()
            for f in batch.schema:
                if (f.metadata or {}).get(b"rerun:kind") == b"data":
                    out[f.name] = batch.column(f.name).to_pylist()
    return out


def test_robot_entities_match_rerun_archetype_api(runs, tmp_path):
    """The robots' columns and statics built as Arrow directly (and cached per robot,
    colour and model) are what rerun's archetypes write: same schemas, same values."""
    from pe_mujoco.spec import constants as C

    scenario, trajs = runs
    tr = trajs["kinematic"]  # a wireframe body
    fast = record_run(scenario, {"kinematic": tr}, tmp_path / "fast.rrd")
    robot = scenario.mujoco.robot_spec
    hx, hy, hz = robot.chassis_half_extents_m
    r, half_track = robot.wheel_radius_m, 0.5 * robot.track_m
    rgb = list(recording_module.ROLE_RGB[C.PURSUER])
    pose = np.asarray(tr.pursuer_pose, dtype=float)
    n = len(tr.t)
    trail = np.column_stack([pose[:, 0], pose[:, 1], np.full(n, recording_module.TRAIL_HEIGHT_M)])
    slow = tmp_path / "slow.rrd"
    rec = rr.RecordingStream("t", recording_id="slow")
    rec.save(slow)
    idx = [rr.TimeColumn(TIMELINE, duration=tr.t)]
    base = "world/kinematic/pursuer"
    translation = np.column_stack([pose[:, :2], np.full(n, robot.settled_axle_height_m)])
    rec.send_columns(base, indexes=idx, columns=rr.Transform3D.columns(
        translation=translation, quaternion=yaw_to_quaternion_xyzw(pose[:, 2])))  # fmt: skip
    rec.log(base, rr.Boxes3D(
        centers=[(0.0, 0.0, 0.05), (0.0, half_track, 0.0), (0.0, -half_track, 0.0)],
        half_sizes=[(hx, hy, hz), (r, 0.025, r), (r, 0.025, r)],
        colors=[[*rgb, 255], [30, 30, 30, 255], [30, 30, 30, 255]],
        fill_mode="majorwireframe"), static=True)  # fmt: skip
    rec.log(base, rr.Arrows3D(origins=[(0.0, 0.0, 2 * hz + 0.06)],
                              vectors=[(recording_module.HEADING_ARROW_M, 0.0, 0.0)],
                              colors=[[*rgb, 255]], radii=0.02), static=True)  # fmt: skip
    rec.log(f"{base}_trail", rr.Points3D.from_fields(
        colors=[[*rgb, 255]], radii=recording_module.TRAIL_RADIUS_M), static=True)  # fmt: skip
    rec.send_columns(f"{base}_trail", indexes=idx, columns=rr.Points3D.columns(positions=trail))
    rec.log(f"{base}_trail", rr.LineStrips3D([trail], colors=[[*rgb, 70]], radii=0.01),
            static=True)  # fmt: skip
    rec.disconnect()
    for entity in (f"/{base}", f"/{base}_trail"):
        assert _component_schemas(fast, entity) == _component_schemas(slow, entity), entity
        want = _static_values(slow, entity)
        assert want and _static_values(fast, entity) == want, entity
        f, s = read_recording(fast)[entity], read_recording(slow)[entity]
        assert f.keys() == s.keys()
        # rerun's TimeColumn truncates to the ns, the batch rounds: 1 ns apart at most
        np.testing.assert_allclose(f[TIMELINE], s[TIMELINE], rtol=0, atol=1.01e-9)
        for col in set(s) - {TIMELINE}:
            np.testing.assert_array_equal(f[col], s[col])


def test_verdict_markers_come_from_the_given_guarantees_block(runs, tmp_path):
    """record_run(guarantees=...) marks what the summary's block says (the console's
    verdicts), without judging the run again; without it the run is judged here."""
    import copy

    from pe_mujoco.theory.guarantees import guarantees_block
    from pe_mujoco.theory.summary import theorem_bounds

    scenario, trajs = runs
    tr = trajs["kinematic"]
    block = guarantees_block(scenario, tr, theorem_bounds(scenario))
    assert not block["broken"]  # the run holds its guarantees: no marker of its own
    name = next(iter(block["verdicts"]))
    given = copy.deepcopy(block)
    given["broken"] = [name]
    given["verdicts"][name].update(holds=False, first_violation_time=1.25)
    path = record_run(scenario, {"kinematic": tr}, tmp_path / "v.rrd",
                      guarantees={"kinematic": given})  # fmt: skip
    data = read_recording(path)
    # one TextLog entity: start, the violation, the end, in time order
    log = data["/events/kinematic"]
    np.testing.assert_allclose(log[TIMELINE], [tr.t[0], 1.25, tr.t[-1]])
    levels = [str(v) for v in log["TextLog:level"]]
    assert "WARN" in levels[1] and "INFO" in levels[0] and "INFO" in levels[2]
    assert given["verdicts"][name]["label"] in str(log["TextLog:text"][1])
    assert "start" in str(log["TextLog:text"][0])
    # one Points3D entity: the violation's marker at the pursuer, then the end's
    marks = data["/world/kinematic/events"]
    np.testing.assert_allclose(marks[TIMELINE], [1.25, tr.t[-1]])
    p = np.asarray(tr.pursuer_pose)
    at = [np.interp(1.25, tr.t, p[:, 0]), np.interp(1.25, tr.t, p[:, 1]), 0.6]
    np.testing.assert_allclose(marks["Points3D:positions"][0], at, rtol=1e-6)
    np.testing.assert_allclose(marks["Points3D:positions"][1], [*p[-1, :2], 0.5], rtol=1e-6)
    assert given["verdicts"][name]["label"] in str(marks["Points3D:labels"][0])
    assert not any(e.endswith(("/verdicts", "/violations")) for e in data)
    # the markers' columns are what rerun's own Points3D.columns writes
    slow = tmp_path / "slow.rrd"
    rec = rr.RecordingStream("t", recording_id="slow")
    rec.save(slow)
    rec.send_columns("world/kinematic/events",
                     indexes=[rr.TimeColumn(TIMELINE, duration=marks[TIMELINE])],
                     columns=rr.Points3D.columns(
                         positions=marks["Points3D:positions"], radii=[0.1, 0.08],
                         colors=[(255, 140, 0, 255), (255, 255, 255, 255)],
                         labels=[str(v[0]) for v in marks["Points3D:labels"]]))  # fmt: skip
    rec.disconnect()
    entity = "/world/kinematic/events"
    assert _component_schemas(path, entity) == _component_schemas(slow, entity)
    want = read_recording(slow)[entity]
    for col in set(want) - {TIMELINE}:
        np.testing.assert_array_equal(marks[col], want[col], err_msg=col)
    own = read_recording(record_run(scenario, {"kinematic": tr}, tmp_path / "own.rrd"))
    assert len(own["/events/kinematic"][TIMELINE]) == 2  # start and end: nothing broken
    assert len(own["/world/kinematic/events"][TIMELINE]) == 1


_UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def _blueprint_rows(path: Path) -> list[tuple[str, str, str]]:
    """The blueprint's (entity, component, values) rows, the views' ids blanked out."""
    reader = RrdReader(path)
    rows = []
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch = chunk.to_record_batch()
        for f in batch.schema:
            if (f.metadata or {}).get(b"rerun:kind") == b"data":
                values = str(batch.column(f.name).to_pylist())
                if f.name.endswith(":root_container"):  # a container's id, as 16 bytes
                    values = "ID"
                rows.append((_UUID.sub("ID", chunk.entity_path), f.name.split(":", 1)[-1],
                             _UUID.sub("ID", values)))  # fmt: skip
    return sorted(rows)


@pytest.mark.parametrize("top", [7.5, None])
def test_replayed_blueprint_is_the_built_one(runs, tmp_path, top):
    """record_run's layout, replayed from rows cached per scenario and panels with the
    run's range axis put in, writes what rerun writes for build_blueprint."""
    scenario, _ = runs
    panels = {"range", "angles", "speed", "wheel_speed"}
    layouts = {
        "built": recording_module.build_blueprint(scenario, panels, top),
        "replayed": recording_module._replayed_blueprint(scenario, panels, top),
    }
    written = {}
    for name, bp in layouts.items():
        written[name] = tmp_path / f"{name}.rrd"
        rec = rr.RecordingStream(APP_ID, recording_id=name)
        rec.save(written[name])
        rec.send_blueprint(bp)
        rec.disconnect()
    built, replayed = _blueprint_rows(written["built"]), _blueprint_rows(written["replayed"])
    assert built and replayed == built
    reader = RrdReader(written["replayed"])
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():  # at blueprint = 0
        assert chunk.to_record_batch().column("blueprint").to_pylist() == [0]
    axes = [json.loads(v) for e, c, v in built if e.endswith("/ScalarAxis") and c == "range"]
    if top is None:
        assert axes == []
    else:
        np.testing.assert_allclose(np.ravel(axes), [0.0, recording_module.RANGE_AXIS_MARGIN * top])
