"""Progress of a long single MuJoCo run: a hook on the serial kernel
(:class:`pe_mujoco.engines.mujoco.episode.EpisodeHook`) showing simulated time, rate and ETA.

``pe-mujoco run`` adds it when stderr is a terminal; the kernel calls it once per control
step and it redraws at most every ``every`` steps, so the cost is a counter increment.
"""

from __future__ import annotations

import sys

from pe_mujoco.engines.mujoco.episode import EpisodeHook


class ProgressHook(EpisodeHook):
    """A tqdm bar over the episode's simulated seconds (ends early at capture or breach)."""

    def __init__(self, label: str = "mujoco", every: int = 200, file=None) -> None:
        self.label, self.every, self.file = label, int(every), file or sys.stderr
        self._bar = None
        self._dt = 0.0
        self._shown = 0

    def start(self, plan, sp) -> None:
        from tqdm import tqdm

        self._dt = plan.control_dt
        self._shown = 0
        self._bar = tqdm(
            total=round(plan.last_step * self._dt, 2),
            unit="sim s",
            desc=self.label,
            file=self.file,
            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]",
        )

    def control_step(self, k: int, sp) -> None:
        if k - self._shown >= self.every and self._bar is not None:
            self._bar.update(round((k - self._shown) * self._dt, 6))
            self._shown = k

    def finish(self, n: int) -> dict:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        return {}
