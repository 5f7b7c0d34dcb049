"""Which control step a process runs: the compiled one (numba) or the Python one.

Both MuJoCo kernels (pe_mujoco.engines.mujoco.serial, pe_mujoco.engines.mujoco.batch) have two
forms of the same control step: :mod:`pe_mujoco.engines.mujoco.episode.compiled` (numba, with
the tyre's slip check and the plausibility monitor's reduction) and the Python one
(:mod:`pe_mujoco.engines.mujoco.episode.controller`, numpy in the monitor). They give the same
IEEE doubles (tests/test_compiled.py, tests/test_plausibility.py, tests/test_tyre.py), so the
choice is about cost only:

* the compiled lane costs a process a fixed ~1.1 s once: importing numba, its typing and
  target registries, the kernels from numba's cache (``make setup`` fills it). A 2 s run
  from the command line took 2.8-2.9 s with it against 1.4-1.5 s without;
* it saves ~12-20 us of Python per control sample, so it pays off after about
  :data:`BREAK_EVEN_SAMPLES` control samples in one process.

This module never imports numba: a process that only runs short episodes (a paper case, a
test's subprocess, a reproduce worker) does not load it. :envvar:`PE_MUJOCO_COMPILED` chooses:

``auto`` (the default)
    the compiled lane once this process has been asked for :data:`BREAK_EVEN_SAMPLES`
    control samples in all (the current run's included: a batch counts all its episodes),
    or as soon as the compiled module is loaded anyway (its fixed cost is then paid);
``1``
    always the compiled lane (the benchmarks' and the equivalence tests' setting);
``0``
    never: the Python lane (the reference the tests compare against).
"""

from __future__ import annotations

import os
import sys

from pe_mujoco.spec.errors import ConfigError

#: The environment variable that chooses the lane (:data:`MODES`).
ENV = "PE_MUJOCO_COMPILED"
#: Its allowed values: ``auto`` by the work a process has, ``1`` always, ``0`` never.
MODES = ("auto", "1", "0")
#: Control samples (all episodes, all runs of one process) after which ``auto`` takes the
#: compiled lane: its ~1.1 s fixed cost over the ~12-20 us it saves per control sample
#: (experiments/bench_lane.py: break-even 67,000 to 88,000 samples, README "Performance").
BREAK_EVEN_SAMPLES = 80_000
_COMPILED = "pe_mujoco.engines.mujoco.episode.compiled"

_asked = 0  # control samples asked of this process by choose() so far


def mode() -> str:
    """The value of :data:`ENV` (``auto`` when unset); a value outside :data:`MODES` raises
    :class:`~pe_mujoco.spec.errors.ConfigError` naming the variable and the allowed ones."""
    value = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if value not in MODES:
        raise ConfigError(
            f"{ENV}={os.environ[ENV]!r}: allowed values are 'auto' (the compiled control step "
            "once a process has enough work), '1' (always) and '0' (never)"
        )
    return value


def loaded() -> bool:
    """Whether this process has imported the compiled module (its fixed cost is paid)."""
    return _COMPILED in sys.modules


def active() -> bool:
    """Whether per-step helpers that have both forms (the plausibility monitor's reduction)
    take the compiled one: forced on, or ``auto`` with the compiled module loaded."""
    m = mode()
    return m == "1" or (m == "auto" and loaded())


def choose(samples: int) -> bool:
    """Whether a run of ``samples`` control samples (every episode of it) takes the compiled
    lane, by :func:`mode`; ``auto`` counts them towards :data:`BREAK_EVEN_SAMPLES`."""
    global _asked
    m = mode()
    if m != "auto":
        return m == "1"
    _asked += max(0, int(samples))
    return loaded() or _asked >= BREAK_EVEN_SAMPLES
