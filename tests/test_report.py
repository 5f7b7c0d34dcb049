"""pe-mujoco report: tables and figures from a results table."""

from __future__ import annotations

import textwrap

from pe_mujoco.studies.sweep import load_spec, run_sweep
from pe_mujoco.studies.sweep.report import write_report

SPEC = """
name = "r"
base = "evasion-case1"
models = ["mujoco"]
[set]
t_final = 1.0
[grid]
"mujoco.saturation_policy" = ["clip", "scale"]
"mujoco.wheel_speed_limit_rad_s" = [10.0, 25.0]
"""


def test_report_writes_tables_and_figures(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text(textwrap.dedent(SPEC))
    run_sweep(load_spec(p), tmp_path / "o", workers=1, progress=False)
    out = write_report(tmp_path / "o")
    md = (out / "report.md").read_text()
    assert "| role | model | law | n |" in md
    assert (out / "evasion_limits.png").stat().st_size > 10_000
    assert "![evasion_limits](evasion_limits.png)" in md


def test_report_globality_and_friction(tmp_path):
    p = tmp_path / "g.toml"
    p.write_text(textwrap.dedent('''
        base = "pursuit-case2"
        models = ["kinematic"]
        [set]
        capture_radius = 0.1
        t_final = 5.0
        "ic.rho0" = 2.0
        [grid]
        "mujoco.floor_friction" = [0.5, 1.0]
        "ic.delta0" = [-2.5, -1.5, -0.5, 0.5, 1.5, 2.5]
        "ic.gamma0" = [-2.5, -1.5, -0.5, 0.5, 1.5, 2.5]
    '''))  # fmt: skip
    run_sweep(load_spec(p), tmp_path / "o", workers=1, progress=False)
    out = write_report(tmp_path / "o", tmp_path / "rep")
    assert (out / "globality.png").exists() and (out / "friction.png").exists()
