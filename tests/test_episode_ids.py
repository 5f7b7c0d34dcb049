"""Episode ids survive growth: a value equal to its default never enters an id, in any
section, so a new config field with a default keeps every finished sweep row's id."""

from __future__ import annotations

import dataclasses
import json
import sys
import textwrap
from pathlib import Path

from pe_mujoco.spec.config import FrictionPatch, MujocoConfig
from pe_mujoco.spec.scenarios import (
    LawConfig,
    OpponentConfig,
    Pose,
    Scenario,
    get_scenario,
    non_default,
)
from pe_mujoco.studies.sweep import load_spec, resolve
from pe_mujoco.studies.sweep.resolution import ID_SCHEME

REPO = Path(__file__).resolve().parents[1]
STUDIES = sorted(
    p for p in (REPO / "experiments" / "studies").glob("*.toml") if not p.stem.startswith("falsify")
)
#: the one-on-one example files (a team's file is no sweep base: sweeps run one pair)
EXAMPLES = sorted(p for p in (REPO / "experiments" / "examples").glob("*.toml")
                  if get_scenario(p).n_pursuers == 1)  # fmt: skip
CONFIGS = (Pose, LawConfig, OpponentConfig, MujocoConfig, FrictionPatch, Scenario)


def _spec(tmp: Path, text: str):
    p = tmp / f"spec{len(list(tmp.glob('*.toml')))}.toml"
    p.write_text(textwrap.dedent(text))
    return load_spec(p)


def _ids(tmp: Path) -> dict[str, list[str]]:
    specs = [load_spec(p) for p in STUDIES]
    for p in EXAMPLES:  # a scenario file: its episode in both models, two seeds
        text = f'name = "{p.stem}"\nbase = "{p}"\nmodels = ["kinematic", "mujoco"]\nseeds = 2\n'
        specs.append(_spec(tmp, text))
    return {s.name: [t.episode_id for _, t in resolve(s)] for s in specs}


def _grown(cls):
    """``cls`` with one more field, with a default, as a later version might add."""
    return dataclasses.make_dataclass(
        cls.__name__,
        [("added_later", float, dataclasses.field(default=0.5))],
        bases=(cls,),
        frozen=True,
    )


def test_study_and_example_ids_survive_a_new_field_in_every_config_dataclass(monkeypatch, tmp_path):
    before = _ids(tmp_path)
    assert STUDIES and EXAMPLES and all(before.values())
    for cls in CONFIGS:
        grown = _grown(cls)
        for mod in [m for name, m in sys.modules.items() if name.startswith("pe_mujoco")]:
            for attr, value in list(vars(mod).items()):
                if value is cls:
                    monkeypatch.setattr(mod, attr, grown)
                elif isinstance(value, dict):  # a table of sections (scenarios._SECTIONS)
                    for k, v in list(value.items()):
                        if v is cls:
                            monkeypatch.setitem(value, k, grown)
    sc = get_scenario("pursuit-case1")
    assert type(sc).__name__ == "Scenario" and hasattr(sc, "added_later")  # the patch took
    assert hasattr(sc.law, "added_later") and hasattr(sc.mujoco, "added_later")
    assert _ids(tmp_path) == before


def test_a_value_written_out_at_its_default_leaves_the_id_as_it_was(tmp_path):
    spec = """
        name = "ids"
        base = "pursuit-case2"
        models = ["kinematic", "mujoco"]
        [grid]
        "law.k" = [0.1, 0.2]
    """
    spec = textwrap.dedent(spec)
    explicit = spec + '[set]\ncapture_radius = 0.01\n"mujoco.latency_steps" = 0\n'
    a = [t.episode_id for _, t in resolve(_spec(tmp_path, spec))]
    b = [t.episode_id for _, t in resolve(_spec(tmp_path, explicit))]
    assert a == b and len(set(a)) == 4
    # and a value that differs from the default does change it
    c = [
        t.episode_id
        for _, t in resolve(_spec(tmp_path, spec + '[set]\n"mujoco.latency_steps" = 1\n'))
    ]
    assert set(c).isdisjoint(a)


def test_non_default_drops_defaults_at_every_depth():
    sc = dataclasses.replace(
        get_scenario("pursuit-case1"), capture_radius=0.01, mujoco=MujocoConfig()
    )
    d = non_default(sc)
    assert "capture_radius" not in d and "stl" not in d and "mujoco" not in d
    assert d["law"] == {
        k: v for k, v in dataclasses.asdict(sc.law).items() if v != getattr(LawConfig(), k)
    }
    assert non_default(Pose()) == {} and non_default(Pose(1.0, 0.0, 0.0)) == {"x": 1.0}
    patched = non_default(dataclasses.replace(sc, mujoco=MujocoConfig(latency_steps=2)))
    assert patched["mujoco"] == {"latency_steps": 2}


def test_old_scheme_folder_is_refused_with_one_line(tmp_path, capsys):
    from pe_mujoco.cli.main import main

    spec = tmp_path / "s.toml"
    spec.write_text(
        'name = "s"\nbase = "pursuit-case2"\n[set]\nt_final = 0.5\ncapture_radius = 0.3\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 0
    rec = json.loads((out / "spec.json").read_text())
    assert rec.pop("id_scheme") == ID_SCHEME == 2
    (out / "spec.json").write_text(json.dumps(rec))  # a folder from before schemes were kept
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "id scheme 1" in err[0], err
    assert main(["sweep", str(spec), "--out", str(out), "--extend"]) == 2
