"""STL properties (pe_mujoco.spec.stl, rtamt dense time): robustness against closed forms on a
synthetic signal, a bad formula as one error line, properties in a scenario's summary."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pe_mujoco.spec.stl import SIGNALS, SpecificationError, check_formulas, robustness

T = np.linspace(0.0, 30.0, 3001)
RHO = 10.0 - 0.5 * T + np.sin(T)  # decreasing with a ripple
SIG = {name: np.zeros_like(T) for name in SIGNALS}
SIG.update(rho=RHO, t=T, omega=3.0 * np.sin(0.5 * T))


@pytest.mark.parametrize(
    "formula, closed_form",
    [
        ("always (rho >= 5.5)", RHO.min() - 5.5),
        ("eventually[0:20] (rho <= 0.1)", (0.1 - RHO[T <= 20.0]).max()),
        ("always[0:5] (rho >= 5.5)", (RHO[T <= 5.0] - 5.5).min()),
        ("eventually (rho <= 2)", (2.0 - RHO).max()),
        ("always (abs(omega) <= 4)", 4.0 - np.abs(3.0 * np.sin(0.5 * T)).max()),
        ("(rho >= 8) and (t <= 1)", min(RHO[0] - 8.0, 1.0)),
    ],
)
def test_robustness_matches_closed_form(formula, closed_form):
    assert robustness(formula, T, SIG) == pytest.approx(closed_form, abs=1e-9)


def test_bad_formula_is_one_clear_error_line():
    with pytest.raises(SpecificationError) as e:
        check_formulas(["always (rho >= 5.5)", "always (rho >=)"])
    msg = str(e.value)
    assert (
        msg.startswith("stl[1] = 'always (rho >=)': not a valid STL property") and "\n" not in msg
    )
    with pytest.raises(SpecificationError, match="stl\\[0\\]"):
        check_formulas(["always (speed >= 1)"])  # not a signal


def test_scenario_properties_in_summary_and_console(tmp_path, capsys):
    from pe_mujoco.cli.main import main

    rc = main(["run", "pursuit-case1", "--model", "kinematic", "--set", "t_final=3.0",
               "--set", 'stl=["always (rho >= 14)", "eventually[0:2] (rho <= 14.5)"]',
               "--out", str(tmp_path)])  # fmt: skip
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    res = s["guarantees"]["stl"]
    assert [r["satisfied"] for r in res] == [True, False]
    assert res[0]["robustness"] == pytest.approx(s["min_range"] - 14.0, abs=1e-9)
    out = capsys.readouterr().out
    assert "kinematic: STL property violated: eventually[0:2] (rho <= 14.5)" in out
    rc = main(["run", "pursuit-case1", "--set", 'stl=["always (rho >"]', "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pe-mujoco: error: stl[0] = ")
    assert not math.isnan(res[1]["robustness"])
