"""Long runs: logs grow in chunks (not preallocated for t_final) and a progress hook."""

from __future__ import annotations

import io

import numpy as np

from pe_mujoco.engines.mujoco import serial as mujoco_sim
from pe_mujoco.engines.mujoco.progress import ProgressHook
from pe_mujoco.spec.scenarios import get_scenario


def test_logs_grow_in_chunks_and_match_a_single_allocation(monkeypatch):
    sc = get_scenario("pursuit-case2", {"t_final": 3.0, "capture_radius": 0.1})
    ref = mujoco_sim.simulate_mujoco(sc)
    monkeypatch.setattr(mujoco_sim, "LOG_CHUNK", 7)  # many doublings over 300 samples
    buf = io.StringIO()
    tr = mujoco_sim.simulate_mujoco(sc, hooks=[ProgressHook(every=50, file=buf)])
    assert tr.t.size == ref.t.size == 301
    np.testing.assert_array_equal(tr.rho, ref.rho)
    for k in ref.extra:
        np.testing.assert_array_equal(tr.extra[k], ref.extra[k], err_msg=k)
    assert "sim s" in buf.getvalue()
