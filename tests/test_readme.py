"""The README's commands and examples run as written.

Each fenced block is extracted from README.md: the Python examples are executed, the example
scenario (TOML) is run with ``--model both`` (as the README suggests), every command and
flag of the command-line summary must exist in the parser, every inline ``--set KEY=VALUE``
example must be accepted, and the ``make`` targets must exist. The two ``make`` commands
themselves (minutes) are not run here.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import pytest

from pe_mujoco.cli.main import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```$", README, flags=re.S | re.M)


def test_the_readme_has_the_blocks_this_test_reads():
    # the example scenario, then the team tables (section "Teams")
    assert len(_blocks("python")) >= 1 and len(_blocks("toml")) == 2
    assert len(_blocks("text")) >= 1 and len(_blocks("bash")) >= 1


def test_team_tables_of_the_readme_parse_into_the_example_scenario():
    """The "Teams" block's two forms, each in the example scenario: [team] as written, and
    the [[pursuers]] list in place of its [pursuer]."""
    import tomllib

    from pe_mujoco.spec.scenarios import scenario_from_dict

    example, team = _blocks("toml")
    generated, listed = team.split("# or, instead of [pursuer] and team.n:")
    base = tomllib.loads(example)
    a = scenario_from_dict({**base, **tomllib.loads(generated)})
    assert a.n_pursuers == 3 and a.team.evader_rule == "nearest"
    data = {k: v for k, v in base.items() if k != "pursuer"}
    b = scenario_from_dict({**data, **tomllib.loads(listed)})
    assert b.n_pursuers == 2 and [p.law.k for p in b.pairs()] == [base["law"]["k"], 20.0]


@pytest.mark.parametrize("code", _blocks("python"), ids=lambda c: c.splitlines()[0][:40])
def test_python_examples_run(code, capsys):
    exec(compile(code, "README.md", "exec"), {"__name__": "readme_example"})
    out = capsys.readouterr().out
    assert out.strip()  # every example prints what it found


def test_example_scenario_runs_and_both_models_end_by_the_same_event(tmp_path, capsys):
    toml = _blocks("toml")[0]
    path = tmp_path / "mine.toml"
    path.write_text(toml)
    assert main(["show", str(path)]) == 0
    assert main(["run", str(path), "--model", "both", "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "error" not in err and "rho_min" not in err
    comp = json.loads((tmp_path / "out" / "comparison.json").read_text())
    assert comp["same_event"] and comp["status_mujoco"] == comp["status_kinematic"] == "captured"
    assert 0.99 < comp["capture_time_ratio"] < 1.01


def _subcommands() -> dict:
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


def test_command_line_summary_matches_the_parser():
    (text,) = [b for b in _blocks("text") if "pe-mujoco list" in b]
    subs = _subcommands()
    command = None
    for line in text.splitlines():
        words = line.split("#")[0].split()
        if words[:1] == ["pe-mujoco"]:
            command = words[1]
            assert command in subs, command
        flags = re.findall(r"(--[a-z][a-z-]*)", line.split("#")[0])
        helptext = subs[command].format_help() if command != "bench" else ""
        if command == "bench":  # its options are experiments/bench.py's
            helptext = (ROOT / "experiments" / "bench.py").read_text()
        for flag in flags:
            assert flag in helptext, f"{command} {flag}"


def test_inline_set_examples_are_accepted():
    found = re.findall(r"--set ([a-z][\w.]*=[^`\s]+)", README)
    examples = sorted({ex for ex in found if "KEY=VALUE" not in ex})  # not the placeholder
    assert "mujoco.floor_friction=0.3" in examples and len(examples) >= 5
    for ex in examples:
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["show", "pursuit-case1", "--set", ex]) == 0, ex


def test_make_targets_exist():
    makefile = (ROOT / "Makefile").read_text()
    for block in _blocks("bash"):
        for target in re.findall(r"^make (\w+)", block, flags=re.M):
            assert re.search(rf"^{target}:", makefile, flags=re.M), target


def test_help_of_load_points_to_the_task_docs():
    import pe_mujoco

    doc = pe_mujoco.load.__doc__
    for words in (
        "law__k=0.5",
        "pe_mujoco.engines.mujoco.tasks",
        "reward",
        "termination",
        "law_policy",
    ):
        assert words in doc, words
    tasks_doc = __import__("pe_mujoco.engines.mujoco.tasks", fromlist=["x"]).__doc__
    assert "Observables" in tasks_doc and "Reward" in tasks_doc and "Termination" in tasks_doc


def test_the_suite_line_is_the_one_the_suite_writes():
    """The README's test count and time: one marked line in the form the conftest hook
    writes after a whole ``make test`` run, and make test sets the variable that asks it."""
    from conftest import SUITE_LINE_RE, SUITE_MARKERS, SUITE_RECORD_ENV

    a, b = SUITE_MARKERS
    found = re.findall(re.escape(a) + "(.*?)" + re.escape(b), README, flags=re.S)
    assert len(found) == 1, found
    m = re.fullmatch(SUITE_LINE_RE, found[0])
    assert m, found[0]
    assert int(m.group(1)) >= 500 and int(m.group(6)) >= 1
    assert (
        f"{SUITE_RECORD_ENV}=README.md $(BIN)/python -m pytest" in (ROOT / "Makefile").read_text()
    )


def test_a_whole_suite_run_rewrites_the_marked_line_and_a_selection_does_not(tmp_path):
    import os
    import subprocess
    import sys

    from conftest import SUITE_LINE_RE, SUITE_MARKERS, SUITE_RECORD_ENV

    a, b = SUITE_MARKERS
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "conftest.py").write_text((ROOT / "tests" / "conftest.py").read_text())
    (tmp_path / "tests" / "test_x.py").write_text("def test_a():\n    pass\n\n"
                                                  "def test_b():\n    pass\n")  # fmt: skip
    (tmp_path / "pytest.ini").write_text("[pytest]\ntestpaths = tests\n")
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\nrun: {a}old{b}.\nend\n")
    env = {
        **os.environ,
        SUITE_RECORD_ENV: str(readme),
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    run = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
    subprocess.run([*run, "-k", "test_a"], cwd=tmp_path, env=env, check=True,
                   capture_output=True)  # fmt: skip
    assert readme.read_text() == f"intro\nrun: {a}old{b}.\nend\n"  # a selection: untouched
    p = subprocess.run(run, cwd=tmp_path, env=env, check=True, capture_output=True, text=True)
    text = readme.read_text()
    line = re.search(re.escape(a) + "(.*?)" + re.escape(b), text).group(1)
    m = re.fullmatch(SUITE_LINE_RE, line)
    assert m and m.group(1) == "2" and m.group(2) == "none skipped", line
    assert text.startswith("intro\nrun: ") and text.endswith(f"{b}.\nend\n")
    assert "suite record ->" in p.stdout
