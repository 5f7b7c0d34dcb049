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


def test_one_pose_pair_as_floats_is_the_array_form_to_the_bit():
    """The Python-float path of polar_errors_wrapped and wrap_to_pi (a scenario's start) gives
    exactly the numpy path's numbers, including angles at and next to +-pi (the snap)."""
    from controllers.angles import WRAP_SNAP_RAD, wrap_to_pi

    rng = np.random.default_rng(3)
    P = rng.uniform(-20, 20, (2000, 3))
    E = rng.uniform(-20, 20, (2000, 3))
    P[:, 2] *= 3.0  # headings beyond +-2 pi
    E[:5] = P[:5] + [[3.0, 0.0, 0.0]]  # gamma0 = pi exactly, the paper's pursuit case 2
    rho, d, g = polar_errors_wrapped(P, E)
    for i in range(len(P)):
        got = polar_errors_wrapped(tuple(map(float, P[i])), tuple(map(float, E[i])))
        assert all(type(x) is float for x in got)
        assert got == (rho[i], d[i], g[i]), i
    edges = [math.pi, -math.pi, -math.pi + WRAP_SNAP_RAD, -math.pi + 2 * WRAP_SNAP_RAD,
             3 * math.pi, -3 * math.pi, 0.0, -0.0, 1e-300, 7.0, -7.0, 1e6 + 0.1]  # fmt: skip
    for a in edges + list(rng.uniform(-50, 50, 2000)):
        assert wrap_to_pi(float(a)) == wrap_to_pi(np.array(a)), a
