"""Falsification: search the admissible inputs for those that come closest to breaking a
guarantee of Theorem 2 or 3 (the worst opponent), in the ideal and the physical model.

Modules: :mod:`~pe_mujoco.studies.falsify.properties` (the guarantees and their robustness),
:mod:`~pe_mujoco.studies.falsify.spec` (the TOML specification, the search space and its decoding),
:mod:`~pe_mujoco.studies.falsify.optimizers` (CMA-ES, nevergrad, random sampling),
:mod:`~pe_mujoco.studies.falsify.evaluate` (parallel evaluation through the sweep backends),
:mod:`~pe_mujoco.studies.falsify.search` (the resumable loop), :mod:`~pe_mujoco.studies.falsify.run`
(``pe-mujoco falsify``: the searches, the worst case's scenario file and replay, plots).
"""

from pe_mujoco.studies.falsify.properties import PROPERTIES
from pe_mujoco.studies.falsify.run import falsify
from pe_mujoco.studies.falsify.spec import FalsifySpec, load_spec, parse_spec

__all__ = ["PROPERTIES", "FalsifySpec", "falsify", "load_spec", "parse_spec"]
