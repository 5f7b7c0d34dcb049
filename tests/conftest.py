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
