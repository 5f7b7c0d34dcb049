"""The command line: outputs, overrides, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from pe_mujoco.cli.main import main
from pe_mujoco.spec.trajectory import Trajectory

SUMMARY_KEYS = {
    "scenario", "model", "captured", "capture_time", "safety_violated", "min_range",
    "max_range", "final", "bounds", "conditions", "max_speed", "max_turn_rate",
}  # fmt: skip


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("pursuit-case1", "pursuit-case2", "evasion-case1", "evasion-case2"):
        assert name in out


def test_run_kinematic_writes_summary_and_trajectory(tmp_path):
    assert main(["run", "pursuit-case1", "--model", "kinematic", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s)
    assert s["captured"] and 17 < s["capture_time"] < 19
    assert set(s["final"]) == {"rho", "delta", "gamma"}
    assert {"T2", "max_range_bound", "safety_lower_bound"} <= set(s["bounds"])
    assert s["bounds"]["T2"] is None  # the paper's k = 0.1 violates Theorem 2's k condition
    assert s["conditions"]["k > c0*omega_M/eta"] is False
    tr = Trajectory.load(tmp_path / "trajectory.npz")
    assert tr.capture_time == pytest.approx(s["capture_time"])
    assert np.min(tr.rho) == pytest.approx(s["min_range"])


def test_set_capture_radius(tmp_path):
    args = ["run", "pursuit-case2", "--out", str(tmp_path), "--set", "capture_radius=0.05"]
    assert main(args) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["final"]["rho"] == pytest.approx(0.05, abs=1e-9)


def test_scenario_file_and_bounds_when_conditions_hold(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(
        """
name = "mine"
role = "pursuit"
omega_max = 1.0
t_final = 60
[pursuer]
x = 5
theta = "-3*pi/4"
[evader]
theta = "pi/3"
[law]
epsilon = 0.5
c = 1.0
k = 20.0
[opponent]
kind = "bang-bang"
amplitude = 1.0
period = 4.0
"""
    )
    assert main(["run", str(f), "--out", str(tmp_path / "o")]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["scenario"] == "mine" and s["conditions_all_hold"] is True
    assert s["captured"] and s["capture_time"] <= s["bounds"]["T2"]
    assert s["max_range"] <= s["bounds"]["max_range_bound"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "no-such-case"], "allowed"),
        (["run", "pursuit-case1", "--set", "law.k=-2"], "k="),
        (["run", "pursuit-case1", "--set", "bogus=1"], "unknown key"),
        (["run", "pursuit-case1", "--set", "law.kind=magic"], "law.kind"),
        (["run", "evasion-case1", "--set", "rho_min=-5"], "rho_min"),
        (["run", "evasion-case1", "--set", "rho_min=10"], "rho0"),
        (["run", "pursuit-case1", "--set", "opponent.speed=0"], "speed"),
        (["run", "pursuit-case1", "--set", "omega_max=0"], "omega_max"),
        (["run", "pursuit-case1", "--set", "capture_radius=-0.1"], "capture_radius"),
        (["run", "pursuit-case1", "--set", "noequals"], "key=value"),
        (["run", "pursuit-case1", "--set", "mujoco.foo=1"], "unknown mujoco keys"),
        (["run", "pursuit-case1", "--set", "mujoco.pass_through=yes"], "true or false"),
        (["run", "pursuit-case1", "--set", "mujoco.saturation_policy=x"], "steer-first"),
        (
            ["run", "pursuit-case1", "--model", "mujoco", "--set", "mujoco.control_rate_hz=300"],
            "whole multiple",
        ),  # fmt: skip
    ],
)
def test_bad_input_one_line_exit_2(args, needle, tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "pe_mujoco.cli.main", *args, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip() and not ln.startswith("note:")]
    assert len(lines) == 1 and lines[0].startswith("pe-mujoco: error:"), p.stderr
    assert needle in lines[0]
    assert "Traceback" not in p.stderr


def test_malformed_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("role = 'pursuit'\n[law\nk=1\n")
    p = subprocess.run([sys.executable, "-m", "pe_mujoco.cli.main", "run", str(f)],
                       capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 2 and "malformed TOML" in p.stderr


@pytest.mark.parametrize("cmd", [[], ["run"], ["list"], ["reproduce"], ["show"]])
def test_help(cmd):
    p = subprocess.run([sys.executable, "-m", "pe_mujoco.cli.main", *cmd, "--help"],
                       capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 0 and "usage" in p.stdout


def test_only_user_errors_exit_2(monkeypatch, capsys):
    """A UserError is bad input (exit 2, one line); any other exception, even a ValueError,
    is a bug and propagates with its traceback."""
    import pe_mujoco.cli.main as cli
    from pe_mujoco.spec.errors import UserError

    def boom(exc):
        def cmd(args):
            raise exc

        return cmd

    monkeypatch.setattr(cli, "cmd_list", boom(UserError("law.k=-1: allowed k > 0")))
    assert cli.main(["list"]) == 2
    assert capsys.readouterr().err.strip() == "pe-mujoco: error: law.k=-1: allowed k > 0"
    monkeypatch.setattr(cli, "cmd_list", boom(ValueError("a bug")))
    with pytest.raises(ValueError, match="a bug"):
        cli.main(["list"])
