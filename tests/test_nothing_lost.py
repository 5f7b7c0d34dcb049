"""Nothing lost, nothing mixed, nothing silent (issue 19): a results table survives a crash
while it is repaired; a folder refuses another spec, another provenance and a second run even
when its lock file is deleted; failed rows are replaced, never doubled, and a sweep that ends
with them exits 3; a full disk is one line; SIGTERM ends a sweep as Ctrl-C does
(pe_mujoco.studies.guard, pe_mujoco.studies.sweep.table, pe_mujoco.spec.files)."""

from __future__ import annotations

import csv
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import SHORT_PURSUIT_TOML

from pe_mujoco.cli.main import main
from pe_mujoco.studies import guard
from pe_mujoco.studies.sweep import ResultsTable, SweepFolder, load_spec, read_results

SPEC = """name = "f"
base = "pursuit-case2"
[set]
capture_radius = 0.1
t_final = 2.0
[grid]
"law.k" = [0.1, 0.2]
"ic.rho0" = [1.0, 2.0]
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


def _rows(path: Path) -> list[list[str]]:
    with open(path / "results.csv" if path.is_dir() else path, newline="") as f:
        return list(csv.reader(f))


@pytest.fixture
def swept(tmp_path, capsys):
    """A finished four-episode sweep in tmp_path/o."""
    out = tmp_path / "o"
    assert _run(tmp_path, SPEC, "--out", str(out)) == 0
    capsys.readouterr()
    return out


# --- 1. crash-safe tables ---------------------------------------------------------------------
def _torn(out: Path) -> bytes:
    """The table with a torn last line, as a killed sweep leaves it; returns its bytes."""
    raw = (out / "results.csv").read_bytes()
    torn = raw + raw.splitlines(keepends=True)[-1][:40]
    (out / "results.csv").write_bytes(torn)
    return torn


def test_table_survives_a_full_disk_during_its_repair(swept, monkeypatch):
    torn = _torn(swept)
    header = _rows(swept)[0]
    real = os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(guard.UserError, match="disk is full while rewriting"):
        ResultsTable(swept / "results.csv", header)
    monkeypatch.setattr(os, "fsync", real)
    assert (swept / "results.csv").read_bytes() == torn  # untouched, not emptied
    assert not [p for p in swept.iterdir() if ".tmp" in p.name]  # no partial file left
    t = ResultsTable(swept / "results.csv", header)
    assert len(t.done) == 4 and t.n_dropped == 1
    assert (swept / "results.csv").read_bytes() == torn[: torn.rfind(b"\n") + 1]


def test_table_survives_sigkill_during_its_repair(swept):
    """A real SIGKILL at the rename of the repair (the worst moment): the table is whole."""
    torn = _torn(swept)
    code = (
        "import os, signal, csv, sys\n"
        "from pe_mujoco.studies.sweep import ResultsTable\n"
        "os.replace = lambda *a: os.kill(os.getpid(), signal.SIGKILL)\n"
        "p = sys.argv[1]\n"
        "ResultsTable(p, next(csv.reader(open(p))))\n"
    )
    r = subprocess.run([sys.executable, "-c", code, str(swept / "results.csv")], timeout=120)
    assert r.returncode == -signal.SIGKILL
    assert (swept / "results.csv").read_bytes() == torn
    assert len(read_results(swept)["episode_id"]) == 4


def test_a_corrupt_cell_is_a_torn_row_and_columns_keep_their_kind(swept, tmp_path, capsys):
    import pyarrow.parquet as pq

    rows = _rows(swept)
    j = rows[0].index("max_range")
    before = {r[0]: list(r) for r in rows[1:]}
    rows[2][j] = "1.2.3"
    with open(swept / "results.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    assert len(read_results(swept)["episode_id"]) == 3  # not counted as done
    assert _run(tmp_path, SPEC, "--out", str(swept)) == 0
    assert "3 already done, 1 run" in capsys.readouterr().err
    w = rows[0].index("wall_time_s")
    after = {r[0]: r for r in _rows(swept)[1:]}
    for r in (*after.values(), *before.values()):
        r[w] = ""  # the one column that differs run to run
    assert len(_rows(swept)) == 5 and after == before  # rerun to the same row
    assert pq.read_table(swept / "results.parquet").schema.field("max_range").type == "double"


def test_a_full_disk_while_appending_is_one_line_and_keeps_the_table(tmp_path, capsys):
    from pe_mujoco.studies.sweep import table as table_mod

    calls = {"n": 0}
    real = os.fsync

    def fsync(fd):
        calls["n"] += 1
        if calls["n"] > 3:  # the header and the first rows go through, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd)

    monkeypatch = pytest.MonkeyPatch()
    monkeypatch.setattr(table_mod.os, "fsync", fsync)
    try:
        rc = _run(tmp_path, SPEC.replace("[0.1, 0.2]", "[0.1, 0.2, 0.3]"), "--out",
                  str(tmp_path / "o"))  # fmt: skip
    finally:
        monkeypatch.undo()
    line = _one_line_error(capsys, "disk is full", str(tmp_path / "o"), "rows kept")
    assert rc == 2, line
    raw = (tmp_path / "o" / "results.csv").read_bytes()
    assert raw.endswith(b"\n")  # the partial write truncated away


def test_a_resume_on_a_full_disk_is_refused_before_running(swept, tmp_path, capsys, monkeypatch):
    class Full:
        f_bavail, f_frsize = 10, 4096

    monkeypatch.setattr(os, "statvfs", lambda p: Full())
    assert _run(tmp_path, SPEC.replace("2.0]", "3.0]"), "--out", str(swept), "--extend") == 2
    _one_line_error(capsys, "disk is full", "nothing was run")
    assert len(read_results(swept)["episode_id"]) == 4


# --- 2. one guard for every folder --------------------------------------------------------------
def test_a_deleted_lock_file_does_not_let_a_second_sweep_in(tmp_path, capsys):
    spec_path = tmp_path / "f.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "o"
    with SweepFolder(out, load_spec(spec_path)):  # as a running sweep holds it
        (out / ".lock").unlink()
        assert _run(tmp_path, SPEC, "--out", str(out)) == 2
        _one_line_error(capsys, "another sweep")
    assert _run(tmp_path, SPEC, "--out", str(out)) == 0  # released


def test_rows_and_spec_json_carry_the_spec_hash_and_provenance(swept):
    rec = json.loads((swept / "spec.json").read_text())
    assert set(rec["provenance"]) == {*guard.COMPARED, "commit", "code_files"}
    assert "pe_mujoco/studies/guard.py" in rec["provenance"]["code_files"]
    assert "controllers/verdicts.py" in rec["provenance"]["code_files"]
    cols = read_results(swept)
    assert set(cols["spec_hash"]) == {rec["spec_hash"]}
    assert set(cols["provenance"]) == {guard.provenance_stamp(rec["provenance"])}


@pytest.fixture
def checkout(tmp_path, monkeypatch):
    """A git checkout of its own (sources, a README) whose commit and sources the guard
    records instead of this one's; the cached provenance is cleared before and after."""
    src = tmp_path / "checkout"
    for rel, text in {"pe_mujoco/law.py": "K = 1\n", "controllers/gain.py": "G = 2\n",
                      "README.md": "# notes\n"}.items():  # fmt: skip
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(text)

    def git(*args):
        ident = ["-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
        subprocess.run(["git", "-C", str(src), *ident, *args], check=True, capture_output=True)

    git("init", "-q")
    git("add", "-A")
    git("commit", "-qm", "first")
    monkeypatch.setattr(guard, "REPO_ROOT", src)
    guard.provenance.cache_clear()
    yield src, git
    guard.provenance.cache_clear()


def test_a_readme_commit_does_not_block_a_resume_but_a_source_change_does(
    checkout, tmp_path, capsys
):
    """Issue 19: the commit is recorded, not compared: a README-only commit resumes; an edit
    of a source file (committed or not) is refused, naming the file."""
    src, git = checkout
    out = tmp_path / "o"
    assert _run(tmp_path, SPEC, "--out", str(out)) == 0
    first = json.loads((out / "spec.json").read_text())["provenance"]
    (src / "README.md").write_text("# notes, edited\n")
    git("commit", "-qam", "README only")
    guard.provenance.cache_clear()
    capsys.readouterr()
    assert _run(tmp_path, SPEC, "--out", str(out)) == 0  # no --accept-provenance needed
    assert "error" not in capsys.readouterr().err
    now = json.loads((out / "spec.json").read_text())["provenance"]
    assert now["commit"] != first["commit"] and now["code"] == first["code"]  # recorded
    (src / "pe_mujoco" / "law.py").write_text("K = 2\n")
    guard.provenance.cache_clear()
    assert _run(tmp_path, SPEC, "--out", str(out)) == 2
    _one_line_error(capsys, "sources pe_mujoco/law.py changed", "--accept-provenance")
    (src / "controllers" / "new.py").write_text("")
    guard.provenance.cache_clear()
    assert _run(tmp_path, SPEC, "--out", str(out), "--accept-provenance") == 0
    rec = json.loads((out / "spec.json").read_text())
    assert rec["provenance_history"][-1]["code"] == first["code"]
    assert "code_files" not in rec["provenance_history"][-1]


def test_a_changed_provenance_is_refused_unless_accepted(swept, tmp_path, capsys, monkeypatch):
    real = dict(guard.provenance())
    monkeypatch.setattr(guard, "provenance", lambda: {**real, "mujoco": "9.9.9"})
    more = SPEC.replace("[1.0, 2.0]", "[1.0, 2.0, 3.0]")
    assert _run(tmp_path, more, "--out", str(swept), "--extend") == 2
    _one_line_error(capsys, f"mujoco {real['mujoco']} -> 9.9.9", "--accept-provenance")
    assert len(read_results(swept)["episode_id"]) == 4
    assert _run(tmp_path, more, "--out", str(swept), "--extend", "--accept-provenance") == 0
    rec = json.loads((swept / "spec.json").read_text())
    assert rec["provenance"]["mujoco"] == "9.9.9"
    assert rec["provenance_history"][-1]["mujoco"] == real["mujoco"]
    cols = read_results(swept)
    assert len(set(cols["provenance"])) == 2  # each row says which made it


def test_a_damaged_spec_json_is_repaired_only_for_this_specs_rows(swept, tmp_path, capsys):
    good = (swept / "spec.json").read_text()
    (swept / "spec.json").write_text(good[:40])  # truncated
    changed = SPEC.replace("t_final = 2.0", "t_final = 3.0")
    assert _run(tmp_path, changed, "--out", str(swept)) == 2
    _one_line_error(capsys, "spec.json is damaged", "not all made by this spec")
    assert len(read_results(swept)["episode_id"]) == 4
    (swept / "spec.json").unlink()
    assert _run(tmp_path, changed, "--out", str(swept)) == 2
    _one_line_error(capsys, "spec.json is missing")
    assert _run(tmp_path, SPEC, "--out", str(swept)) == 0  # the rows are this spec's
    assert "4 already done, 0 run" in capsys.readouterr().err
    assert (
        json.loads((swept / "spec.json").read_text())["spec_hash"] == json.loads(good)["spec_hash"]
    )


def test_a_refused_extend_leaves_spec_json_as_it_was(swept, tmp_path, capsys):
    before = (swept / "spec.json").read_bytes()
    other = SPEC.replace('"ic.rho0" = [1.0, 2.0]', '"ic.gamma0" = [1.0, 2.0]')  # other columns
    assert _run(tmp_path, other, "--out", str(swept), "--extend") == 2
    _one_line_error(capsys, "columns differ")
    assert (swept / "spec.json").read_bytes() == before


# --- falsify: the same guard ----------------------------------------------------------------
FALSIFY_BASE = SHORT_PURSUIT_TOML
FALSIFY = """base = "base.toml"
property = "capture-time"
budget = 8
population = 4
seed = 3
baseline = false
[input]
knots = 4
knot_dt = 4.0
[set]
"law.k" = 20.0
"""


def _falsify_spec(tmp_path, body):
    from pe_mujoco.studies.falsify import load_spec as load_falsify

    (tmp_path / "base.toml").write_text(FALSIFY_BASE)
    (tmp_path / "fs.toml").write_text(body)
    return load_falsify(tmp_path / "fs.toml")


def test_an_edited_falsify_spec_is_refused(tmp_path):
    from pe_mujoco.studies.falsify import falsify

    out = tmp_path / "f"
    falsify(_falsify_spec(tmp_path, FALSIFY), out, video=False, quiet=True, stop_after=4)
    n = len(read_results(out / "kinematic" / "cma.csv")["episode_id"])
    assert n == 4
    edited = _falsify_spec(tmp_path, FALSIFY.replace("= 20.0", "= 10.0"))
    with pytest.raises(guard.UserError, match=r"different spec.*law\.k.*20\.0.*10\.0"):
        falsify(edited, out, video=False, quiet=True)
    assert len(read_results(out / "kinematic" / "cma.csv")["episode_id"]) == n  # untouched


def test_two_falsify_runs_into_one_folder_one_refused(tmp_path):
    from pe_mujoco.studies.falsify import falsify
    from pe_mujoco.studies.falsify.run import spec_record

    spec = _falsify_spec(tmp_path, FALSIFY)
    out = tmp_path / "f"
    with guard.ResultsFolder(out, spec_record(spec), tables=lambda d: []):
        with pytest.raises(guard.UserError, match="another falsify run"):
            falsify(spec, out, video=False, quiet=True, stop_after=4)


# --- 3. failures reported as failures ---------------------------------------------------------
def _mark_failed(out: Path, n: int) -> list[str]:
    rows = _rows(out)
    s, m = rows[0].index("status"), rows[0].index("message")
    for r in rows[1 : n + 1]:
        r[s], r[m] = "error", "worker process killed by SIGKILL on each of 3 attempts"
    with open(out / "results.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    return [r[0] for r in rows[1 : n + 1]]


def test_error_rows_exit_3_naming_count_and_cause_then_retry_replaces_them(swept, tmp_path, capsys):
    failed = _mark_failed(swept, 2)
    assert _run(tmp_path, SPEC, "--out", str(swept)) == 3
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "2 episodes failed" in last and "killed by SIGKILL" in last and "--retry-failed" in last
    assert _run(tmp_path, SPEC, "--out", str(swept), "--retry-failed") == 0
    assert "2 failed rows replaced" in capsys.readouterr().err
    cols = read_results(swept)
    assert sorted(cols["episode_id"]) == sorted(set(cols["episode_id"]))  # one row per id
    assert len(cols["episode_id"]) == 4 and set(failed) <= set(cols["episode_id"])
    assert "error" not in set(cols["status"])


def _long_spec(tmp_path) -> Path:
    p = tmp_path / "long.toml"
    p.write_text(
        SPEC.replace('base = "pursuit-case2"', 'base = "evasion-case1"')
        .replace("capture_radius = 0.1\nt_final = 2.0", "t_final = 20000.0\nsample_dt = 1.0")
        .replace('"ic.rho0" = [1.0, 2.0]', '"ic.rho0" = [8.0, 9.0, 10.0]')
    )
    return p


def test_sigterm_ends_a_sweep_as_sigint_does(tmp_path):
    """A real SIGTERM mid-sweep: "interrupted", exit 130, the finished rows kept."""
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "pe_mujoco.cli.main", "sweep", str(_long_spec(tmp_path)),
           "--out", str(out), "--workers", "1", "--no-progress"]  # fmt: skip
    a = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(_rows(out) if (out / "results.csv").exists() else []) < 2:
        time.sleep(0.05)
    a.send_signal(signal.SIGTERM)
    _, err = a.communicate(timeout=60)
    assert a.returncode == 130, err
    assert err.strip().splitlines()[-1] == "pe-mujoco: interrupted"
    kept = len(read_results(out)["episode_id"])
    assert 1 <= kept < 6


# --- 4. bad input: one line, exit 2, before any work --------------------------------------------
UNIFORM_BACKWARDS = (
    'name = "u"\nbase = "pursuit-case1"\n[random]\nn = 2\n"ic.rho0" = { uniform = [5, 1] }\n'
)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", "pursuit-case1", "--set", "evader.theta=inf"], "allowed a finite number"),
        (["run", "pursuit-case1", "--set", "stl=5"], "allowed an STL formula as text"),
        (["run", "pursuit-case1", "--set", "capture_radius=1e-12"], ">= 1e-6"),
        (["run", "pursuit-case1", "--video", "v.mp4", "--size", "100000x100000"], "4096"),
        (["run", "pursuit-case1", "--video", "v.txt"], "ending in .mp4"),
        (["run", "pursuit-case1", "--video", "DIR"], "is a directory"),
        (["run", "pursuit-case1", "--rrd", "DIR"], "is a directory"),
        (["run", "pursuit-case1", "--rrd", "r.txt"], "ending in .rrd"),
        (["run", "pursuit-case1", "--video", "v.mp4", "--fps", "1e9"], "fps <= 240"),
        (["run", "pursuit-case1", "--video", "v.mp4", "--camera", "foo"], "top, chase, overview"),
        (["run", "DIR"], "'DIR' is a directory"),
        (["sweep", "DIR", "--out", "o"], "sweep spec 'DIR' is a directory"),
        (["sweep", "UNIFORM", "--out", "o"], "lo <= hi"),
        (["falsify", "DIR", "--out", "o"], "falsify spec 'DIR' is a directory"),
        (["view", "DIR"], "recording 'DIR' is a directory"),
        (["report", "FILE"], "is a file"),
        (["report", "SMOKED"], "pe-mujoco report SMOKED/smoke"),
    ],
)
def test_bad_input_is_one_line_exit_2_before_any_work(tmp_path, capsys, monkeypatch, argv, needle):
    import pe_mujoco.cli.main as cli
    import pe_mujoco.studies.sweep.runner as runner

    monkeypatch.chdir(tmp_path)
    (tmp_path / "DIR").mkdir()
    (tmp_path / "FILE").write_text("x\n")
    (tmp_path / "UNIFORM").write_text(UNIFORM_BACKWARDS)
    (tmp_path / "SMOKED" / "smoke").mkdir(parents=True)
    (tmp_path / "SMOKED" / "smoke" / "results.csv").write_text("episode_id\n")

    def no_work(*a, **k):
        raise AssertionError("work started before the input was checked")

    monkeypatch.setattr(cli, "run_to_dir", no_work)
    monkeypatch.setattr(runner, "SweepFolder", no_work)  # before the output folder is touched
    assert main(argv) == 2
    _one_line_error(capsys, needle)
    assert not (tmp_path / "o").exists()


def test_a_bad_falsify_out_is_one_line(tmp_path, capsys):
    (tmp_path / "base.toml").write_text(FALSIFY_BASE)
    (tmp_path / "fs.toml").write_text(FALSIFY)
    assert main(["falsify", str(tmp_path / "fs.toml"), "--out", "/proc/x"]) == 2
    _one_line_error(capsys, "'/proc/x'", "cannot create the folder")


def test_a_stiff_kinematic_run_switches_to_an_implicit_method():
    """law.k = 1e6 (1/s): LSODA (BDF where stiff) captures in seconds where DOP853 crawled;
    below STIFF_GAIN nothing changes."""
    from pe_mujoco.engines.kinematic import STIFF_GAIN, simulate
    from pe_mujoco.spec.scenarios import get_scenario

    tr = simulate(get_scenario("pursuit-case1", {"law.k": 1e6}))
    assert tr.captured and tr.meta["integrator"] == "LSODA"
    assert STIFF_GAIN >= 1.0
    assert simulate(get_scenario("pursuit-case1")).meta["integrator"] == "DOP853"


def test_a_kinematic_run_too_stiff_even_for_lsoda_stops_with_one_line_naming_the_gain(
    tmp_path, capsys
):
    """law.k = 1e12: the progress guard stops it in seconds (before: no output for over
    120 s), naming the gain rather than a chattering switch."""
    argv = ["run", "pursuit-case1", "--set", "law.k=1e12", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    _one_line_error(capsys, "gain 1e+12 1/s", "too stiff")


def test_extend_counts_only_its_own_specs_rows(swept):
    """What an --extend has left is its spec's episodes less its own rows (not less every
    row of the table): the task size and the bar's total of a clean run."""
    header = _rows(swept)[0]
    t = ResultsTable(swept / "results.csv", header)
    own = json.loads((swept / "spec.json").read_text())["spec_hash"]
    assert t.count_done(own) == 4 and t.count_done("0" * 16) == 0 and t.count_done(None) == 4


def test_trajectory_npz_is_written_all_or_nothing(tmp_path, monkeypatch):
    """A full disk while trajectory.npz is written leaves the previous file whole and no
    partial file (before: a truncated zip)."""
    import numpy as np

    from pe_mujoco.engines.kinematic import simulate
    from pe_mujoco.spec.scenarios import get_scenario
    from pe_mujoco.spec.trajectory import Trajectory

    tr = simulate(get_scenario("pursuit-case1", {"t_final": 2.0}))
    path = tr.save(tmp_path / "trajectory.npz")
    before = path.read_bytes()
    real = np.savez_compressed

    def full(file, **arrays):
        real(file, **arrays)
        with open(file, "r+b") as f:
            f.truncate(100)  # what the disk took before it filled up
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", full)
    with pytest.raises(OSError):
        tr.save(path)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["trajectory.npz"]
    assert Trajectory.load(path).t.size == tr.t.size


def test_transient_worker_deaths_are_retried_before_they_become_error_rows(tmp_path, monkeypatch):
    """Four SIGKILLs of the workers running one gain's episodes (its batch three times, then
    the first of its episodes run alone once): every episode still completes, no error row
    (before: the episode split out of the batch had one try, and became an error row)."""
    from pe_mujoco.studies.sweep import execute, run_sweep

    counter = tmp_path / "calls"
    counter.write_bytes(b"")

    def transient(real):
        def run(tasks):
            if any(t.scenario.law.k == 0.3 for t in tasks):
                fd = os.open(counter, os.O_WRONLY | os.O_APPEND)
                os.write(fd, b"x")  # one byte a call: atomic across the forked workers
                os.close(fd)
                if counter.stat().st_size <= 4:
                    os.kill(os.getpid(), signal.SIGKILL)
            return real(tasks)

        return run

    for name in ("_run_kinematic", "_run_kinematic_serial"):
        monkeypatch.setattr(execute, name, transient(getattr(execute, name)))
    p = tmp_path / "w.toml"
    p.write_text(
        SPEC.replace('"law.k" = [0.1, 0.2]', '"law.k" = [0.1, 0.3]').replace(
            '"ic.rho0" = [1.0, 2.0]', '"ic.rho0" = [1.0, 2.0, 3.0]'
        )
    )
    rep = run_sweep(load_spec(p), tmp_path / "o", workers=2, progress=False)
    assert counter.stat().st_size > 4  # the kills happened
    assert rep.n_errors == 0 and rep.n_run == 6, rep.first_error


def test_the_report_heads_a_swept_keys_column_with_its_name(swept, capsys):
    assert main(["report", str(swept)]) == 0
    md = (swept / "report" / "report.md").read_text()
    assert "## Against law.k" in md and "| model | law | law.k |" in md
    assert "_x" not in md


@pytest.mark.slow
def test_on_ray_a_task_that_keeps_crashing_becomes_error_rows(tmp_path):
    """A Ray task whose worker dies on every try (WorkerCrashedError after its retries)
    comes back as (episode_id, error) pairs, as a lost task does locally, and the other
    tasks' results still arrive (before: a raw traceback and no new rows)."""
    ray = pytest.importorskip("ray")
    from types import SimpleNamespace

    from pe_mujoco.studies.sweep.backends import _ray_results

    def fn(task):
        _, items, _ = task
        if items[0].episode_id == "bad":
            os._exit(1)  # as a segfault inside the simulator would
        return [(it.episode_id, {"status": "captured"}) for it in items]

    tasks = [("kinematic", [SimpleNamespace(episode_id=e)], None) for e in ("a", "bad", "b")]
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        got = [r for res in _ray_results(tasks, None, 1, fn=fn) for r in res]
    finally:
        ray.shutdown()
    by_id = dict(got)
    assert set(by_id) == {"a", "bad", "b"}
    assert by_id["a"]["status"] == by_id["b"]["status"] == "captured"
    assert by_id["bad"]["status"] == "error" and "after 2 retries" in by_id["bad"]["message"]


@pytest.mark.slow
def test_killing_the_ray_driver_takes_its_local_instance_with_it():
    """SIGKILL of a driver that started a local Ray instance: every process it left (GCS,
    raylet, ray::DashboardAgent, ray::RuntimeEnvAgent, workers) is gone within seconds
    (before: the two agents kept running, ~210 MB)."""
    pytest.importorskip("ray")
    from pe_mujoco.studies.sweep import reaper

    code = (
        "import time, ray\n"
        "from pe_mujoco.studies.sweep.backends import start_ray\n"
        "start_ray(None, 1)\n"
        "ray.get(ray.remote(lambda: 1).remote())\n"
        "time.sleep(6)\n"  # the agents start a little after the instance
        "print('ready', flush=True)\n"
        "time.sleep(600)\n"
    )
    drv = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert drv.stdout.readline().strip() == "ready"
        left = reaper.descendants(drv.pid)
        assert len(left) >= 3  # GCS, raylet, agents, ...
    finally:
        drv.kill()
        drv.wait(timeout=30)

    def running(pid, started):
        st = reaper._stat(pid)
        if st is None or st[1] != started:
            return False
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"

    deadline = time.time() + 20
    while time.time() < deadline and any(running(p, s) for p, s in left.items()):
        time.sleep(0.2)
    assert not [p for p, s in left.items() if running(p, s)]


def test_an_unknown_falsify_search_key_is_refused_before_a_folder_exists(tmp_path, capsys):
    (tmp_path / "base.toml").write_text(FALSIFY_BASE)
    (tmp_path / "fs.toml").write_text(FALSIFY + '\n[search]\n"law.bogus" = [0.0, 1.0]\n')
    assert main(["falsify", str(tmp_path / "fs.toml"), "--out", str(tmp_path / "o")]) == 2
    _one_line_error(capsys, "bogus")
    assert not (tmp_path / "o").exists()
