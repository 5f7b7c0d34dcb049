"""One definition of a MuJoCo episode: the plan (what runs) and the rules (how it ends).

:mod:`pe_mujoco.engines.mujoco.episode.plan` builds an :class:`EpisodePlan` from a scenario and a
seed; :mod:`pe_mujoco.engines.mujoco.episode.rules` holds the status vocabulary and the end
checks; :mod:`pe_mujoco.engines.mujoco.episode.scene` compiles the scene;
:mod:`pe_mujoco.engines.mujoco.episode.hooks` is the per-step extension point;
:mod:`pe_mujoco.engines.mujoco.episode.controller` is the control step on Python floats and
:mod:`pe_mujoco.engines.mujoco.episode.compiled` its compiled form (numba), which both kernels
run by default. The serial kernel (pe_mujoco.engines.mujoco.serial), the batched kernel
(pe_mujoco.engines.mujoco.batch) and the composer task (pe_mujoco.engines.mujoco.tasks) are
thin users.
"""

from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook
from pe_mujoco.engines.mujoco.episode.plan import EpisodePlan, build_plan, write_start
from pe_mujoco.engines.mujoco.episode.scene import build_physics, scene_for

__all__ = ["EpisodeHook", "EpisodePlan", "build_physics", "build_plan", "scene_for", "write_start"]
