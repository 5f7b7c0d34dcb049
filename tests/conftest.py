"""Shared short scenarios: the built-in cases cut to 1 s, capture at 0.1 m, pass-through."""

from __future__ import annotations

import pytest

from pe_mujoco.spec.scenarios import get_scenario

#: Overrides that make a built-in case a 1 s test episode (100 control steps).
SHORT = {"t_final": 1.0, "capture_radius": 0.1, "mujoco.pass_through": True}


@pytest.fixture
def short():
    """``short(name, **overrides)``: the built-in scenario ``name`` with SHORT applied."""

    def make(name: str, overrides: dict | None = None):
        return get_scenario(name, {**SHORT, **(overrides or {})})

    return make


#: A short pursuit whose gains meet Theorem 2 (eta_max(0.5) = 0.155, c0 omega_M/eta = 3.2 < k),
#: as a scenario file: the base of the falsify tests (test_falsify, test_nothing_lost).
SHORT_PURSUIT_TOML = """
name = "short-pursuit"
role = "pursuit"
omega_max = 0.5
capture_radius = 0.05
t_final = 16.0
[pursuer]
theta = "pi/2"
[evader]
x = 3.0
[law]
epsilon = 0.5
c0 = 1.0
c = 1.0
k = 5.0
[opponent]
kind = "constant"
speed = 1.0
[mujoco]
pass_through = true
"""
