"""Compile (or load from numba's cache) the compiled control step that both MuJoCo kernels
call (pe_mujoco.engines.mujoco.episode.compiled), on one short episode of each kernel.

``make setup`` runs ``python -m pe_mujoco.engines.mujoco.warm`` after the install, so the
first process on the compiled lane (pe_mujoco.engines.mujoco.episode.lane) does not pay the
compilation: the control step, the serial loop (compiled.serial_run) and the batch's tyre and
monitor kernels took 15.4 s from an empty cache on a fresh clone (2026-12-21, quiet machine,
with the monitor's reduction inlined into the serial step; 24.3 s earlier that day, busier;
2.7 s for this script once cached); such a process then loads the cached kernels in ~1.1 s.
"""

from __future__ import annotations

import os

from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch
from pe_mujoco.engines.mujoco.episode.lane import ENV
from pe_mujoco.engines.mujoco.serial import Episode
from pe_mujoco.spec.scenarios import get_scenario


def warm() -> None:
    """One 0.05 s episode of pursuit-case2 in the serial and in the batched kernel, on the
    compiled lane (episode.lane: forced, a short run would take the Python one)."""
    os.environ[ENV] = "1"
    sc = get_scenario("pursuit-case2", {"t_final": 0.05})
    Episode(sc).run()
    run_batch([BatchEpisode(sc)])


if __name__ == "__main__":
    warm()
