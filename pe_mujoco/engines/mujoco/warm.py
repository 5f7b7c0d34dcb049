"""Compile (or load from numba's cache) the compiled control step that both MuJoCo kernels
call (pe_mujoco.engines.mujoco.episode.compiled), on one short episode of each kernel.

``make setup`` runs ``python -m pe_mujoco.engines.mujoco.warm`` after the install, so the
first run does not pay the compilation (21 s and 32 s, two runs on the shared 2-core
machine); a fresh process then loads the cached kernels in ~0.3-0.45 s on its first MuJoCo
run.
"""

from __future__ import annotations

from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch
from pe_mujoco.engines.mujoco.serial import Episode
from pe_mujoco.spec.scenarios import get_scenario


def warm() -> None:
    """One 0.05 s episode of pursuit-case2 in the serial and in the batched kernel."""
    sc = get_scenario("pursuit-case2", {"t_final": 0.05})
    Episode(sc).run()
    run_batch([BatchEpisode(sc)])


if __name__ == "__main__":
    warm()
