"""What a recording holds does not depend on how record_run sends it.

record_run reuses rerun chunks made once per process (the blueprint's but its range axis,
the constant statics': the robots' bodies, the series' styles). These tests compare the
whole file, both stores, entity by entity and component by component (Arrow type, rerun
metadata, every row's index and values), with a reference written the plain way:
everything built, every chunk converted afresh, rerun's own blueprint API.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import rerun as rr
from rerun.chunk import RrdReader

import pe_mujoco.outputs.recording as R
from pe_mujoco.engines.kinematic import simulate
from pe_mujoco.spec.scenarios import get_scenario

_UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def _reference(scenario, trajs, path: Path, guarantees=None) -> Path:
    """The recording as written before the reused chunks."""
    rec = rr.RecordingStream(R.APP_ID, recording_id="reference")
    rec.save(path)
    rec.send_recording_name(f"{scenario.name} ({', '.join(trajs)})")
    w = R._Batch(reuse_statics=False)
    R._log_scene(w, scenario)
    order = R._model_order(trajs)
    panels: set[str] = set()
    for key, traj in trajs.items():
        R._log_robots(w, key, order[key], traj, scenario.mujoco.robot_spec)
        panels |= R._log_series(w, key, order[key], traj, scenario)
        R._log_events(w, key, order[key], scenario, traj, (guarantees or {}).get(key))
    top = R._log_bounds(w, scenario, trajs)
    rec.send_blueprint(R.build_blueprint(scenario, panels, top))
    w.send(rec)
    rec.disconnect()
    return path


def _blank(value: str) -> str:
    return _UUID.sub("ID", value)


def _content(path: Path) -> dict[tuple, list]:
    """{(store, entity, static, component, Arrow type, field metadata): sorted rows of
    (index values, component values)} of both stores; what rerun draws per file (the
    blueprint's view and container ids, the start time, wall-clock log times) left out.
    Also checks that no row id appears twice in a store."""
    reader = RrdReader(path)
    (recording,), (blueprint,) = reader.recordings(), reader.blueprints()
    out: dict[tuple, list] = {}
    for kind, store in (("recording", recording), ("blueprint", blueprint)):
        row_ids: list = []
        for chunk in reader.stream(store=store).to_chunks():
            batch = chunk.to_record_batch()
            kinds = {f.name: (f.metadata or {}).get(b"rerun:kind") for f in batch.schema}
            # log_time: the wall clock rerun's own blueprint API adds (differs per file)
            index = [n for n, k in kinds.items() if k == b"index" and n != "log_time"]
            rows = list(zip(*(batch.column(n).to_pylist() for n in index), strict=True))
            row_ids += batch.column("rerun.controls.RowId").to_pylist()
            for f in batch.schema:
                if kinds[f.name] != b"data":
                    continue
                values = [str(v) for v in batch.column(f.name).to_pylist()]
                if kind == "blueprint":
                    values = ["ID" if f.name.endswith(":root_container") else _blank(v)
                              for v in values]  # fmt: skip
                if f.name == "RecordingInfo:start_time":
                    values = ["T"] * len(values)
                meta = tuple(sorted((f.metadata or {}).items()))
                key = (kind, _blank(chunk.entity_path), chunk.is_static, f.name, str(f.type), meta)
                idx = rows if rows else [()] * len(values)
                out.setdefault(key, []).extend(zip(idx, values, strict=True))
        assert len(set(map(str, row_ids))) == len(row_ids), f"a row id twice in the {kind} store"
    return {k: sorted(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def cases():
    """pursuit-case1 cut to 2 s, both models; evasion-case1 cut to 2 s, MuJoCo."""
    from pe_mujoco.engines.mujoco.serial import simulate_mujoco

    out = []
    runs = (("pursuit-case1", ("kinematic", "mujoco")), ("evasion-case1", ("mujoco",)))
    for name, models in runs:
        scenario = get_scenario(name, {"t_final": 2.0})
        engines = {"kinematic": simulate, "mujoco": simulate_mujoco}
        out.append((scenario, {m: engines[m](scenario) for m in models}))
    return out


def test_recording_holds_what_the_plain_send_writes(cases, tmp_path):
    """Each case recorded twice (the second from the reused chunks), then the first case
    again after the other: every file holds exactly the reference's entities, components,
    types, metadata and values."""
    for i, (scenario, trajs) in enumerate([*cases, cases[0]]):
        want = _content(_reference(scenario, trajs, tmp_path / f"ref{i}.rrd"))
        assert want
        for j in range(2):
            got = _content(R.record_run(scenario, trajs, tmp_path / f"rec{i}_{j}.rrd"))
            assert got.keys() == want.keys(), (scenario.name, j)
            for key in want:
                assert got[key] == want[key], (scenario.name, j, key[:4])


def test_a_lost_or_altered_part_is_seen(cases, tmp_path, monkeypatch):
    """The comparison above fails when a part goes missing or a value changes."""
    scenario, trajs = cases[0]
    want = _content(_reference(scenario, trajs, tmp_path / "ref.rrd"))
    monkeypatch.setattr(R, "_log_scene", lambda w, s: None)  # the world's coordinates lost
    lost = _content(R.record_run(scenario, trajs, tmp_path / "lost.rrd"))
    assert lost.keys() != want.keys()
    monkeypatch.undo()
    robots = R._robots
    monkeypatch.setattr(R, "_robots", lambda tr: [(n, p + 1e-9, c) for n, p, c in robots(tr)])
    moved = _content(R.record_run(scenario, trajs, tmp_path / "moved.rrd"))
    assert moved.keys() == want.keys() and moved != want


def _overhead_module():
    import importlib.util

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(
        "pe_overhead2", root / "experiments" / "overhead.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_overhead_splits_a_recordings_cpu_and_loops(capsys):
    """overhead.py's CPU split (the caller's thread, rerun's threads), the blueprint-alone
    part of --breakdown, and --record-loop (recordings only, for a profiler)."""
    overhead = _overhead_module()
    out = overhead.run(["--smoke", "--no-video", "--breakdown"])
    assert out["rerun_record_caller_cpu_s"] > 0.0 and out["rerun_record_rerun_threads_cpu_s"] > 0.0
    assert out["breakdown_empty_file_cpu_s"] > 0.0
    assert "breakdown_blueprint_s" in out and "breakdown_blueprint_cpu_s" in out
    text = capsys.readouterr().out
    assert "CPU of a recording" in text and "the blueprint alone" in text
    loop = overhead.run(["--record-loop", "2"])
    assert loop["loop_record_s"] > 0.0 and loop["loop_caller_cpu_s"] > 0.0
    assert "2 recordings" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        overhead.run(["--record-loop", "0"])
    assert e.value.code == 2
    assert "--record-loop 0: allowed an integer >= 1" in capsys.readouterr().err
