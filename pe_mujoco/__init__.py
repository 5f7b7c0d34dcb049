"""pe-mujoco: simulation glue for the global pursuit/evasion laws (models, tasks, runners, logs).

``pe_mujoco.load(name, **overrides)`` returns a dm_control composer Environment for any
scenario, like ``dm_control.suite.load``; the kinematic reference is
``pe_mujoco.kinematic.simulate(pe_mujoco.scenarios.get_scenario(name))``.
"""

from __future__ import annotations

import os

# Headless by default: offscreen rendering through EGL (Mesa's llvmpipe on a CPU machine).
# Set before any submodule imports mujoco or dm_control, which read it once at import.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"


def load(name: str, **overrides):
    """A composer Environment for scenario ``name`` (built-in or .toml), with dotted-key
    overrides given as keyword arguments with '.' replaced by '__' (``law__k=0.5``)."""
    from pe_mujoco.tasks import load as _load  # lazy: keeps dm_control out of kinematic use

    return _load(name, **overrides)
