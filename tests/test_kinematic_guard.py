"""A closed loop that switches on its own state (an evader turning at omega_M away from the
pursuer, omega = omega_M sign(sin delta)) chatters on the switching surface: the exact
integrator stops with one clear error instead of stepping forever, in a run and in a sweep."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import numpy as np
import pytest

from pe_mujoco.cli.main import main
from pe_mujoco.engines.kinematic import IntegrationStalled, simulate
from pe_mujoco.spec import registry
from pe_mujoco.spec.registry import OpponentKind
from pe_mujoco.spec.scenarios import get_scenario
from pe_mujoco.studies.sweep import load_spec, read_results, run_sweep


@dataclass(frozen=True)
class TurnAway:
    """omega = omega_M sign(sin delta): the natural form of 'turn away from the pursuer'."""

    speed: float
    omega_bound: float

    def command(self, t, rho, delta, gamma):
        return self.speed, self.omega_bound * np.sign(np.sin(delta))


@pytest.fixture
def turn_away(monkeypatch):
    """The 'constant' kind built as TurnAway (a state-dependent switch the registry cannot
    declare in time)."""
    entry = OpponentKind(lambda s: TurnAway(s.opponent.speed, s.omega_max), time_only=False)
    monkeypatch.setitem(registry.OPPONENTS, "constant", entry)
    return {"opponent.kind": "constant"}


def test_chattering_run_stops_with_one_clear_error(turn_away):
    sc = get_scenario("pursuit-case2", turn_away)
    with pytest.raises(IntegrationStalled, match="makes no progress near t = .*chattering"):
        simulate(sc)


def test_chattering_run_is_one_line_and_exit_2(turn_away, tmp_path, capsys):
    assert main(["run", "pursuit-case2", "--set", "opponent.kind=constant",
                 "--out", str(tmp_path / "o")]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pe-mujoco: error: ") and "chattering" in err[0]


def test_chattering_sweep_episode_is_an_error_row_not_a_hang(turn_away, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(
        textwrap.dedent("""
        name = "chatter"
        base = "pursuit-case2"
        [set]
        "opponent.kind" = "constant"
        [grid]
        "law.k" = [0.1, 0.2]
    """)
    )
    run_sweep(load_spec(spec), tmp_path / "out", workers=1, progress=False)
    cols = read_results(tmp_path / "out")
    assert list(cols["status"]) == ["error", "error"]
    assert all("makes no progress" in m for m in cols["message"])
