"""STL robustness in sweep rows (studies/sweep/rows.py stl_columns), kinematic and MuJoCo;
MuJoCo rows of a scenario with STL properties carry the serial run's signal verdicts."""

from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest

from pe_mujoco.studies.runs import run_model
from pe_mujoco.studies.sweep import load_spec, read_results, resolve, run_sweep

SPEC = """
name = "stl"
base = "pursuit-case2"
models = ["kinematic", "mujoco"]
[set]
"gains.preset" = "conservative"
capture_radius = 0.1
t_final = 2.0
stl = ["always (rho <= 4.0)", "eventually (rho <= 0.5)"]
[random]
n = 8
seed = 1
"ic.rho0" = { uniform = [1.5, 2.5] }
"ic.gamma0" = { uniform = ["-pi", "pi"] }
"""


def test_stl_robustness_and_mujoco_signal_verdicts_in_sweep_rows(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(SPEC).replace(
        'models = ["kinematic", "mujoco"]', 'models = ["kinematic"]'))  # fmt: skip
    spec = load_spec(p)
    run_sweep(spec, tmp_path / "k", workers=1, progress=False)
    cols = read_results(tmp_path / "k")
    assert len(cols["episode_id"]) == 8  # one batch of the RK4 integrator
    for j in range(8):
        vals = json.loads(cols["stl_robustness"][j])
        assert len(vals) == 2 and cols["stl_robustness_min"][j] == min(vals)
        # always (rho <= 4): 4 - max rho on the run's samples (the batch's accepted steps)
        assert vals[0] == pytest.approx(4.0 - cols["max_range"][j], abs=1e-9)

    # one MuJoCo episode: through the run service, the same numbers as pe-mujoco run
    p.write_text(textwrap.dedent(SPEC).replace("n = 8", "n = 1").replace(
        'models = ["kinematic", "mujoco"]', 'models = ["mujoco"]'))  # fmt: skip
    spec = load_spec(p)
    run_sweep(spec, tmp_path / "m", workers=1, progress=False)
    cols = read_results(tmp_path / "m")
    ((_, t),) = resolve(spec)
    traj, summary = run_model(t.scenario, "mujoco", seed=t.seed)
    want = [r["robustness"] for r in summary["guarantees"]["stl"]]
    assert json.loads(cols["stl_robustness"][0]) == want
    assert cols["stl_robustness_min"][0] == min(want)
    assert cols["max_range"][0] == float(np.max(traj.rho))
    # the signal verdicts the batched kernel cannot give: the serial run's margins
    got = summary["guarantees"]["verdicts"]
    checked = [n for n, v in got.items() if n != "capture_by_T2" and v.get("margin") is not None]
    assert {"max_range", "range_majorant", "gamma_tilde_majorant"} <= set(checked)
    for name in checked:
        assert cols[f"{name}_margin"][0] == got[name]["margin"], name
    assert math.isfinite(cols["range_majorant_margin"][0])
