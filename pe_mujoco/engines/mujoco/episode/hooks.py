"""The one extension point of the episode kernels: per-step hooks.

A hook observes a running episode without changing it (a recorder, a streamed log, a
plausibility metric), with one exception that both kernels add first to every run: the
tyre (pe_mujoco.engines.mujoco.tyre), which sets the wheel-ground pairs' friction time
constant from each wheel's slip at every control sample. The serial kernel
(pe_mujoco.engines.mujoco.serial.Episode) calls, for each hook:

    start(plan, sp)        once, after the start state is set (sp: ScenePhysics)
    control_step(k, sp)    at every control sample k = 0, 1, ..., after the end checks and
                           the new wheel set points (the state is the sample's; ctrl holds
                           what is applied over the next hold interval)
    physics_step(sp)       after every physics step, only for hooks with
                           ``per_physics_step = True`` (the kernel then steps one physics
                           step at a time, which costs throughput; others keep one
                           ``mj_step(m, d, nsub)`` call per control step)
    finish(n) -> dict      once, with the number of samples n: arrays whose first axis has
                           length n join ``Trajectory.extra``, anything else
                           ``Trajectory.meta["hooks"]``

Adding a metric or a log is one class derived from :class:`EpisodeHook` plus passing it as
``Episode(..., hooks=[...])`` (or ``simulate_mujoco(..., hooks=[...])``).

The batched kernel (pe_mujoco.engines.mujoco.batch.run_batch(..., hooks=[...])) calls a
:class:`BatchHook` the same way for all its episodes at once: ``start(plans, batch, sp)``,
``control_step(k, batch, ids)`` (ids: the episodes sampled at k), ``physics_step(batch,
ids)`` and ``finish(n_samples) -> [dict per episode]``, merged into each metrics row. A
batch hook with ``wants_samples = True`` is also handed, at every control sample, what the
kernel computed in Python for each sampled episode (``samples(k, ids, logged, ends)``: the
true polar errors, the laws' commands, the saturation flags, and the end of the episodes
whose last sample it is): the samples the serial kernel logs, so that a hook can rebuild an
episode's series (pe_mujoco.engines.mujoco.batch_series) without the kernel keeping any.
"""

from __future__ import annotations

from typing import Any


class EpisodeHook:
    """No-op base: override what you need (see the module docstring)."""

    per_physics_step: bool = False

    def start(self, plan, sp) -> None:
        pass

    def control_step(self, k: int, sp) -> None:
        pass

    def physics_step(self, sp) -> None:
        pass

    def finish(self, n: int) -> dict[str, Any]:
        return {}


class BatchHook:
    """No-op base of a batched-kernel hook (see the module docstring)."""

    per_physics_step: bool = False
    #: True: :meth:`samples` is called at every control sample
    wants_samples: bool = False

    def start(self, plans, batch, sp) -> None:
        pass

    def control_step(self, k: int, batch, ids) -> None:
        pass

    def physics_step(self, batch, ids) -> None:
        pass

    def samples(self, k: int, ids, logged, ends) -> None:
        """Control sample k of the episodes ``ids`` (after control_step): ``logged[j]`` is
        episode ``ids[j]``'s (rho m, delta rad, gamma rad; the first pair's true errors,
        unwrapped), (v m/s, omega rad/s) of the pursuer then the evader (scene order; the
        laws' outputs, before the wheel layers; at the last sample too, as the serial
        kernel's log), and their wheel-layer saturation flags (False at the last sample);
        ``ends``:
        {episode: (status, event time s or NaN)} of the episodes whose last sample this is
        (an episode that diverges or raises ends without one: see finish)."""

    def finish(self, n_samples) -> list[dict[str, Any]]:
        return [{} for _ in n_samples]
