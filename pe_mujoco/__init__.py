"""pe-mujoco: simulation glue for the global pursuit/evasion laws (models, tasks, runners, logs).

``pe_mujoco.load(name, **overrides)`` returns a dm_control composer Environment for any
scenario, like ``dm_control.suite.load``; the kinematic reference is
``pe_mujoco.engines.kinematic.simulate(pe_mujoco.spec.scenarios.get_scenario(name))``.
"""

from __future__ import annotations

import os

# Headless by default: offscreen rendering through EGL (Mesa's llvmpipe on a CPU machine).
# Set before any submodule imports mujoco or dm_control, which read it once at import.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"


def load(name: str, **overrides):
    """A dm_control composer Environment for scenario ``name`` (built-in or a .toml path).

    Overrides are the scenario file's dotted keys as keyword arguments, each '.' written
    '__': ``law__k=0.5`` sets ``[law] k``, ``mujoco__floor_friction=0.3`` sets ``[mujoco]
    floor_friction``, ``t_final=5.0`` a top-level key (the same keys as ``pe-mujoco run
    --set KEY=VALUE``; ``overrides={"law.k": 0.5}`` also works). ``seed=`` draws the
    measurement noise (default 0; None: the scenario's seed).

    Action: the agent's unicycle command (v m/s, omega rad/s) at the control rate (the
    pursuer in a pursuit scenario, the evader in an evasion one); the opponent follows the
    scenario's strategy. Observations (``polar_errors`` rho, delta, gamma; both poses and
    body velocities; ``opponent_speed``; ``time``), reward (pursuit: closing speed plus a
    capture bonus; evasion: separation beyond rho_min, a breach penalty) and termination
    (capture, breach, chassis contact, time limit): see :mod:`pe_mujoco.engines.mujoco.tasks`
    (``help(pe_mujoco.engines.mujoco.tasks)``). The paper's law as a policy to compare against:
    :func:`pe_mujoco.engines.mujoco.tasks.law_policy`. Example (the README has a longer one)::

        env = pe_mujoco.load("pursuit-case1", law__k=0.5, t_final=5.0)
        policy = pe_mujoco.engines.mujoco.tasks.law_policy(env)
        ts = env.reset()
        while not ts.last():
            ts = env.step(policy(ts))
    """
    from pe_mujoco.engines.mujoco.tasks import (
        load as _load,  # lazy: keeps dm_control out of kinematic use
    )

    return _load(name, **overrides)
