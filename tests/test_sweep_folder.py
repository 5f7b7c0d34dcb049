"""An output folder belongs to one spec, one sweep at a time; every mistake is one line, exit
2, before anything is computed (pe_mujoco.studies.sweep.folder, pe_mujoco.studies.sweep.runner)."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.cli.main import main
from pe_mujoco.studies.sweep import SweepFolder, load_spec, read_results

SPEC = """name = "f"
base = "pursuit-case2"
[set]
capture_radius = 0.1
t_final = 2.0
[grid]
"law.k" = [0.1, 0.2]
"ic.rho0" = [1.0, 2.0]
[smoke]
grid = { "law.k" = [0.1] }
"""


def _run(tmp_path, text, *extra, name="f.toml"):
    p = tmp_path / name
    p.write_text(text)
    return main(["sweep", str(p), "--workers", "1", "--no-progress", *extra])


def _one_line_error(capsys, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pe-mujoco: error:"), err
    for w in words:
        assert w in err[0], err[0]
    return err[0]


def test_changed_spec_refused_reordered_accepted_extend_allowed(tmp_path, capsys):
    out = str(tmp_path / "o")
    assert _run(tmp_path, SPEC, "--out", out) == 0
    capsys.readouterr()
    assert len(read_results(out)["episode_id"]) == 4
    # reordered keys (and grid values): the same episodes, resumed with nothing to run
    reordered = SPEC.replace('"law.k" = [0.1, 0.2]\n"ic.rho0" = [1.0, 2.0]',
                             '"ic.rho0" = [2.0, 1.0]\n"law.k" = [0.1, 0.2]')  # fmt: skip
    reordered = reordered.replace("capture_radius = 0.1\nt_final = 2.0",
                                  "t_final = 2.0\ncapture_radius = 0.1")  # fmt: skip
    assert _run(tmp_path, reordered, "--out", out) == 0
    assert "4 already done, 0 run" in capsys.readouterr().err
    # a changed value: refused, naming the key and both ways on
    changed = SPEC.replace("t_final = 2.0", "t_final = 3.0")
    assert _run(tmp_path, changed, "--out", out) == 2
    _one_line_error(capsys, "set.t_final: 2.0 -> 3.0", "new --out", "--extend")
    assert len(read_results(out)["episode_id"]) == 4  # nothing touched
    assert _run(tmp_path, changed, "--out", out, "--extend") == 0
    capsys.readouterr()
    assert len(read_results(out)["episode_id"]) == 8
    assert _run(tmp_path, SPEC, "--out", out) == 0  # either spec now resumes
    assert "4 already done, 0 run" in capsys.readouterr().err


def test_smoke_runs_go_to_their_own_table(tmp_path, capsys):
    out = tmp_path / "o"
    assert _run(tmp_path, SPEC, "--out", str(out), "--smoke") == 0
    assert _run(tmp_path, SPEC, "--out", str(out)) == 0
    assert len(read_results(out / "smoke")["episode_id"]) == 2
    assert len(read_results(out)["episode_id"]) == 4


def test_a_second_sweep_into_a_locked_folder_is_refused(tmp_path, capsys):
    spec_path = tmp_path / "f.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "o"
    with SweepFolder(out, load_spec(spec_path)):  # as a running sweep holds it
        assert _run(tmp_path, SPEC, "--out", str(out)) == 2
        _one_line_error(capsys, "another sweep", f"pid {os.getpid()}")
    assert _run(tmp_path, SPEC, "--out", str(out)) == 0  # released


def test_two_concurrent_sweep_processes_one_refused(tmp_path):
    import subprocess
    import sys

    spec_path = tmp_path / "f.toml"
    # four evasion episodes that run to a long t_final (~2 s each): the first sweep still
    # holds the folder when the second process has started (sweeps are fast now)
    spec_path.write_text(
        SPEC.replace('base = "pursuit-case2"', 'base = "evasion-case1"')
        .replace("capture_radius = 0.1\nt_final = 2.0", "t_final = 20000.0\nsample_dt = 1.0")
        .replace('"ic.rho0" = [1.0, 2.0]', '"ic.rho0" = [8.0, 9.0]')
    )
    assert "20000" in spec_path.read_text() and "8.0" in spec_path.read_text()
    cmd = [sys.executable, "-m", "pe_mujoco.cli.main", "sweep", str(spec_path), "--out",
           str(tmp_path / "o"), "--workers", "1", "--no-progress"]  # fmt: skip
    a = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 30
    while time.time() < deadline and not (tmp_path / "o" / "results.csv").exists():
        time.sleep(0.05)
    b = subprocess.run(cmd, stderr=subprocess.PIPE, text=True, timeout=60)
    a.wait(timeout=120)
    assert sorted([a.returncode, b.returncode]) == [0, 2]
    assert "another sweep" in b.stderr
    ids = read_results(tmp_path / "o")["episode_id"]
    assert len(ids) == len(set(ids)) == 4


def _deny_writes(monkeypatch, path) -> None:
    """os.access answers "not writable" for ``path``, as it does for a user without write
    permission (root, who runs CI, may write anywhere, so the real check cannot fail)."""
    real = os.access

    def access(p, mode, *args, **kwargs):
        if Path(p) == Path(path) and mode & os.W_OK:
            return False
        return real(p, mode, *args, **kwargs)

    monkeypatch.setattr(os, "access", access)


@pytest.mark.parametrize(
    "case",
    ["under_a_file", "unwritable", "readonly_table", "proc"],
)
def test_output_folder_mistakes_are_one_line_before_computing(tmp_path, capsys, monkeypatch, case):
    if case == "under_a_file":
        (tmp_path / "file").write_text("x")
        out, word = tmp_path / "file" / "o", "cannot create"
    elif case == "unwritable":
        out = tmp_path / "ro"
        out.mkdir()
        out.chmod(0o500)
        word = "not writable"
        if os.access(out, os.W_OK):  # root writes anywhere: the OS answers as for a user
            _deny_writes(monkeypatch, out)
    elif case == "readonly_table":
        out = tmp_path / "o"
        assert _run(tmp_path, SPEC, "--out", str(out)) == 0
        capsys.readouterr()
        lines = (out / "results.csv").read_text().splitlines()
        (out / "results.csv").write_text("\n".join(lines[:2]) + "\n")  # 1 of 4 rows left
        (out / "results.csv").chmod(0o444)
        word = "not writable"
        if os.access(out / "results.csv", os.W_OK):  # root: as for a user
            _deny_writes(monkeypatch, out / "results.csv")
    else:
        out, word = "/proc/x", "cannot create"
    t0 = time.perf_counter()
    assert _run(tmp_path, SPEC, "--out", str(out)) == 2
    assert time.perf_counter() - t0 < 5.0
    _one_line_error(capsys, word)
    if case == "readonly_table":
        assert len(read_results(out)["episode_id"]) == 1


def test_empty_or_header_torn_table_starts_afresh(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    for content in ("", "episode_id,swe"):
        (out / "results.csv").write_text(content)
        assert _run(tmp_path, SPEC, "--out", str(out)) == 0
        assert len(read_results(out)["episode_id"]) == 4
        (out / "results.csv").unlink()


@pytest.mark.parametrize("out", ["/proc/x", "FILE/x"])
def test_run_out_mistakes_are_one_line_before_computing(tmp_path, capsys, out):
    (tmp_path / "FILE").write_text("x")
    out = out.replace("FILE", str(tmp_path / "FILE"))
    t0 = time.perf_counter()
    assert main(["run", "pursuit-case1", "--model", "mujoco", "--out", out]) == 2
    assert time.perf_counter() - t0 < 3.0  # refused before the 18 s MuJoCo run
    _one_line_error(capsys, "cannot create the folder")


def test_fast_table_reader_equals_the_csv_module_reader(tmp_path):
    """read_results' pyarrow path gives the csv-module reader's columns exactly: quoted
    messages with commas, quotes and newlines, NaN and empty cells, a swept column of
    numbers and one of words, a torn last line (dropped by both)."""
    from pe_mujoco.studies.sweep.rows import METRIC_COLUMNS, PARAM_COLUMNS
    from pe_mujoco.studies.sweep.table import ResultsTable, _read_arrow, _read_python

    columns = [*PARAM_COLUMNS, "p:law.k", "p:law.kind", *METRIC_COLUMNS]
    table = ResultsTable(tmp_path / "results.csv", columns)
    rng = np.random.default_rng(0)
    rows = []
    for i in range(40):
        r = {c: float(rng.normal()) for c in columns}
        r.update(episode_id=f"{i:016x}", sweep="s", model="mujoco", role="pursuit",
                 law="global", opponent="sinusoids", saturation_policy="steer-first",
                 status="captured" if i % 3 else "error", warnings="", implausible="",
                 message='bad, "quoted"\nline' if i % 4 == 0 else "",
                 captured=bool(i % 2), safety_breached=False, conditions_hold=True,
                 seed=i, latency_steps=i % 3, **{"p:law.k": repr(0.1 * i),
                 "p:law.kind": "global" if i % 2 else "half-global"})  # fmt: skip
        r["k"] = math.nan if i % 5 == 0 else r["k"]
        rows.append(r)
    table.append(rows)
    with open(tmp_path / "results.csv", "a") as f:
        f.write("deadbeef00000000,s,mujoco,3")  # a killed run's torn line
    fast, ref = _read_arrow(tmp_path / "results.csv"), _read_python(tmp_path / "results.csv")
    assert list(fast) == list(ref) == columns
    for c in columns:
        assert fast[c].dtype == ref[c].dtype, c
        if ref[c].dtype.kind == "f":
            np.testing.assert_array_equal(fast[c], ref[c], err_msg=c)
        else:
            assert list(fast[c]) == list(ref[c]), c
    assert len(ref["episode_id"]) == 40 and ref["message"][0] == 'bad, "quoted"\nline'
    assert np.isnan(ref["k"][0]) and ref["p:law.k"].dtype == float
