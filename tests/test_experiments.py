"""Every script of experiments/ has a smoke mode that runs: ``python SCRIPT --smoke`` exits 0
within its budget, prints what it measured, and writes nothing inside the repository."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(
    p.relative_to(REPO).as_posix()
    for p in (REPO / "experiments").rglob("*.py")
    if 'if __name__ == "__main__"' in p.read_text()
)
#: wall-clock budget of one smoke run (s), generous for a loaded 2-core machine
BUDGET_S = 240


def _status() -> str:
    out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=REPO,
                         capture_output=True, text=True, check=False)  # fmt: skip
    return out.stdout


def test_every_script_is_found():
    assert "experiments/bench.py" in SCRIPTS and len(SCRIPTS) >= 8


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS)
def test_script_smoke_mode_runs(script, tmp_path):
    before = _status()
    path = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    p = subprocess.run([sys.executable, str(REPO / script), "--smoke"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=BUDGET_S, env=env)  # fmt: skip
    assert p.returncode == 0, f"{script} --smoke: exit {p.returncode}\n{p.stderr[-2000:]}"
    assert (p.stdout + p.stderr).strip(), f"{script} --smoke printed nothing"
    assert _status() == before, f"{script} --smoke wrote inside the repository"


def test_paired_ratios_are_medians_of_per_round_ratios():
    """experiments/paired.py: each round runs every variant (order rotated), a variant's
    ratio is its throughput over the baseline's in the same round, and a slow round (load
    on the whole machine) cancels out of the ratios where best-of-N of each would not."""
    sys.path.insert(0, str(REPO / "experiments"))
    from paired import paired_ratios, ratio_between

    calls = []
    load = iter([1.0, 1.0, 3.0, 3.0, 1.0, 1.0, 1.0, 1.0])  # round 2 is 3x slower for both

    def variant(name, work, s):
        def run():
            calls.append(name)
            return work, s * next(load)

        return run

    stats = paired_ratios({"base": variant("base", 100, 1.0), "fast": variant("fast", 100, 0.5)},
                          baseline="base", repeats=4, warmup=False)  # fmt: skip
    assert calls == ["base", "fast", "fast", "base", "base", "fast", "fast", "base"]
    assert stats["fast"].ratios == (2.0, 2.0, 2.0, 2.0) and stats["base"].median_ratio == 1.0
    assert stats["fast"].min_ratio == stats["fast"].max_ratio == 2.0
    assert ratio_between(stats["base"], stats["fast"]) == (0.5, 0.5, 0.5)
    with pytest.raises(ValueError, match="baseline"):
        paired_ratios({"a": variant("a", 1, 1)}, baseline="b", repeats=1)


def test_paired_ratios_by_part_interleave_the_parts_and_sum_each_round():
    """paired_ratios(parts=N): each round runs part 0 of every variant (order rotated per
    part and round), then part 1, ...; a variant's round is the sum of its parts' work and
    time, so load that changes from part to part hits both variants alike."""
    sys.path.insert(0, str(REPO / "experiments"))
    from paired import paired_ratios

    calls = []
    slow = {1: 4.0}  # part 1 runs while the machine is 4x slower, for both variants

    def variant(name, s):
        def run(p):
            calls.append((name, p))
            return 10.0, s * slow.get(p, 1.0)

        return run

    stats = paired_ratios({"base": variant("base", 1.0), "fast": variant("fast", 0.5)},
                          baseline="base", repeats=2, warmup=False, parts=3)  # fmt: skip
    assert calls == [("base", 0), ("fast", 0), ("fast", 1), ("base", 1), ("base", 2),
                     ("fast", 2), ("fast", 0), ("base", 0), ("base", 1), ("fast", 1),
                     ("fast", 2), ("base", 2)]  # fmt: skip
    assert stats["base"].throughputs == (30.0 / 6.0, 30.0 / 6.0)  # (1 + 4 + 1) s per round
    assert stats["fast"].ratios == (2.0, 2.0) and stats["fast"].work == 30.0
    with pytest.raises(ValueError, match="parts=0"):
        paired_ratios({"base": variant("base", 1.0)}, baseline="base", repeats=1, parts=0)
