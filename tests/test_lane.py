"""Which control step a process runs (pe_mujoco.engines.mujoco.episode.lane): a short run in a
fresh process never loads numba; enough work, or the variable, takes the compiled lane; a bad
value of the variable is one clear error."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from pe_mujoco.engines.mujoco.episode import lane
from pe_mujoco.spec.errors import ConfigError

_PROBE = (
    "import sys\n"
    "from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch\n"
    "from pe_mujoco.engines.mujoco.serial import Episode\n"
    "from pe_mujoco.spec.scenarios import get_scenario\n"
    "sc = get_scenario('pursuit-case1', {'t_final': 0.2, 'mujoco.tyre_saturation_slip_m_s': 0.1})\n"
    "tr = Episode(sc).run()\n"
    "run_batch([BatchEpisode(sc), BatchEpisode(sc, seed=1)])\n"
    "print('numba' in sys.modules, len(tr.t))\n"
)


def _probe(value: str | None) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k != lane.ENV}
    if value is not None:
        env[lane.ENV] = value
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                         text=True, check=True)  # fmt: skip
    return out.stdout.split()


@pytest.mark.parametrize("value, loads", [(None, "False"), ("1", "True")])
def test_a_short_run_in_a_fresh_process_loads_numba_only_when_forced(value, loads):
    """A 0.2 s serial run and a 2-episode batch (tyre on) in a fresh process: numba is not
    imported on the default (``auto``); ``1`` takes the compiled lane. (``0`` never does:
    :func:`lane.choose` returns False before any count, test below.)"""
    got = _probe(value)
    assert got == [loads, "21"]


def test_choose_counts_the_work_of_the_process(monkeypatch):
    """``auto``: the Python lane until the process has been asked for BREAK_EVEN_SAMPLES
    control samples in all, then the compiled one; ``1`` and ``0`` ignore the count."""
    monkeypatch.delenv(lane.ENV, raising=False)
    monkeypatch.setattr(lane, "_asked", 0)
    monkeypatch.setattr(lane, "loaded", lambda: False)
    half = lane.BREAK_EVEN_SAMPLES // 2
    assert lane.choose(half) is False
    assert lane.choose(half - 1) is False
    assert lane.choose(1) is True  # the total reaches it
    monkeypatch.setattr(lane, "_asked", 0)
    assert lane.choose(lane.BREAK_EVEN_SAMPLES) is True  # one big batch
    monkeypatch.setattr(lane, "_asked", 0)
    monkeypatch.setattr(lane, "loaded", lambda: True)
    assert lane.choose(10) is True  # the fixed cost is paid already
    assert lane.active() is True
    monkeypatch.setenv(lane.ENV, "0")
    assert lane.choose(10**9) is False and lane.active() is False
    monkeypatch.setenv(lane.ENV, "1")
    monkeypatch.setattr(lane, "loaded", lambda: False)
    assert lane.choose(0) is True and lane.active() is True


def test_a_bad_value_names_the_variable_and_the_allowed_ones(monkeypatch):
    monkeypatch.setenv(lane.ENV, "yes")
    with pytest.raises(ConfigError, match=r"PE_MUJOCO_COMPILED='yes': allowed values are 'auto'"):
        lane.choose(1)


def test_the_command_line_rejects_a_bad_value_before_any_work(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "pe_mujoco.cli.main", "run", "pursuit-case1", "--model", "mujoco",
         "--set", "t_final=0.1", "--out", str(tmp_path / "run")],
        env={**os.environ, lane.ENV: "on"}, capture_output=True, text=True,
    )  # fmt: skip
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "pe-mujoco: error: PE_MUJOCO_COMPILED='on': allowed values are 'auto' (the compiled "
        "control step once a process has enough work), '1' (always) and '0' (never)"
    ]
    assert not (tmp_path / "run").exists()
