"""Every CLI mistake a new user met gives one line ``pe-mujoco: error: ...`` and exit 2."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pe_mujoco.cli.main import main


def _err_lines(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "pursuit-case1", "--set", "mujoco.friction=0.3"], ["friction", "floor_friction"]),
        (["run", "pursuit-case1", "--out", "/proc/pe-mujoco-x"], ["--out", "/proc/pe-mujoco-x"]),
        (["run", "pursuit-case1", "--video", "/proc/pe-x/v.mp4"], ["--video", "/proc/pe-x"]),
        (["reproduce", "--out", "/proc/pe-mujoco-x"], ["--out"]),
        (["reproduce", "--workers", "-1"], ["--workers -1", ">= 0"]),
        (["run", "pursuit-case1", "--speed", "0"], ["--speed", "> 0"]),
    ],
)
def test_mistake_is_one_line_exit_2(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing written to the checkout
    assert main(argv) == 2
    lines = _err_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("pe-mujoco: error: ")
    assert all(w in lines[0] for w in words)
    assert not (tmp_path / "out").exists()  # failed before any computing


def test_view_without_display_points_to_the_web_viewer(tmp_path, capsys, monkeypatch):
    rrd = tmp_path / "r.rrd"
    rrd.write_bytes(b"x")
    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(rrd)]) == 2
    (line,) = _err_lines(capsys)
    assert "app.rerun.io" in line and "rerun rrd print" in line


def test_bench_passes_its_options_through(capsys):
    with pytest.raises(SystemExit) as e:  # bench.py's own argparse prints its help and exits
        main(["bench", "--repeats", "2", "--help"])
    assert e.value.code == 0
    assert "--repeats" in capsys.readouterr().out


def test_rho_min_in_a_pursuit_is_a_warning_not_silence(tmp_path, capsys):
    assert main(["run", "pursuit-case1", "--set", "rho_min=3", "--set", "t_final=1",
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "rho_min=3 is ignored" in err


def test_show_prints_mujoco_defaults_and_law_keys(capsys):
    assert main(["show", "pursuit-case1"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out[: out.index("\n}\n") + 3])
    assert data["mujoco"]["min_capture_radius"] == 0.1
    assert data["mujoco"]["control_rate_hz"] == 100.0
    assert data["mujoco"]["saturation_policy"] == "scale"
    for key in ("v_max", "omega_cap", "gain", "speed"):
        assert f"  {key} " in out
    assert "= 0.1 m, control 100 Hz" in out


def test_help_names_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default kinematic)" in text and "floor_friction" in text
    assert "working folder" in text  # where a relative --rrd / --video goes


def test_comparison_does_not_call_a_contact_a_capture():
    from pe_mujoco.spec.trajectory import Trajectory
    from pe_mujoco.theory.compare import compare

    def traj(status: str, t_end: float) -> Trajectory:
        t = np.linspace(0.0, t_end, 50)
        pose = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
        z = np.zeros_like(t)
        return Trajectory(t, pose, pose + (1, 0, 0), 1.0 - t / (2 * t_end), z, z,
                          np.zeros((50, 2)), np.zeros((50, 2)), z, "pursuit", captured=True,
                          capture_time=t_end, status=status)  # fmt: skip

    comp = compare(traj("captured", 7.18), traj("contact", 6.51))
    assert comp["same_event"] is False and comp["capture_time_ratio"] is None
    assert "contact at 6.51 s" in comp["note"] and "captured at 7.18 s" in comp["note"]
    same = compare(traj("captured", 7.18), traj("captured", 7.2))
    assert same["same_event"] and math.isclose(same["capture_time_ratio"], 7.2 / 7.18)
