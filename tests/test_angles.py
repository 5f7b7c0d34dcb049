"""Polar errors of eq. (2) and their unwrapping (controllers.angles.PolarTracker)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.angles import PolarTracker, polar_errors_wrapped


def test_polar_tracker_update_matches_wrap_and_unwrap():
    """The hot-loop form (plain floats) equals eq. (2) wrapped, then numpy-unwrapped."""
    rng = np.random.default_rng(1)
    tracker = PolarTracker()
    p = np.array([0.0, 0.0, math.pi / 2])
    e = np.array([15.0, 0.0, 0.0])
    got, P, E = [], [], []
    for _ in range(500):
        p += rng.normal(0, 0.05, 3)
        e += rng.normal(0, 0.05, 3)
        P.append(p.copy())
        E.append(e.copy())
        got.append(tracker.update(*p, *e))
    rho, d, g = polar_errors_wrapped(np.array(P), np.array(E))
    got = np.array(got)
    assert got[:, 0] == pytest.approx(rho, abs=1e-12)
    assert got[:, 1] == pytest.approx(np.unwrap(d), abs=1e-9)
    assert got[:, 2] == pytest.approx(np.unwrap(g), abs=1e-9)


def test_polar_tracker_array_form_equals_scalar_form():
    """update_array (the batched kernel) is update (the serial kernel) elementwise."""
    rng = np.random.default_rng(2)
    scalar = [PolarTracker() for _ in range(6)]
    vec = PolarTracker()
    p, e = rng.normal(0, 3, (6, 3)), rng.normal(0, 3, (6, 3))
    for _ in range(200):
        p += rng.normal(0, 0.05, (6, 3))
        e += rng.normal(0, 0.05, (6, 3))
        got = np.array(vec.update_array(*p.T, *e.T)).T
        want = np.array([s.update(*p[i], *e[i]) for i, s in enumerate(scalar)])
        assert got == pytest.approx(want, abs=1e-12)
