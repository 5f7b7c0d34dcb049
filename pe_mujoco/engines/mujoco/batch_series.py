"""Each batched episode's series, rebuilt from the batched kernel's samples and handed on.

:class:`EpisodeSeries` is a :class:`pe_mujoco.engines.mujoco.episode.hooks.BatchHook` with
``wants_samples``: at every control sample of :func:`pe_mujoco.engines.mujoco.batch.run_batch`
it keeps, for the episodes it is asked to keep, what the serial kernel logs for them and the
state columns that the robots' series read. When an episode ends it forms the named series
of both robots from them (:data:`pe_mujoco.engines.mujoco.series.SERIES`, the serial
kernel's one definition, on the same floats: elementwise, so bit for bit), builds that
episode's :class:`pe_mujoco.spec.trajectory.Trajectory`, as
:class:`pe_mujoco.engines.mujoco.serial.Episode` would return it but holding only the named
series, hands it to ``judge(scenario, traj) -> dict`` and drops the buffer; the dicts join
the episodes' metrics rows (``finish``). The caller (the studies layer) brings the judge: the
engines never import the theory.

What a Trajectory built here holds: t (s, k * control period), rho (m), delta, gamma (rad,
the true errors, unwrapped), cmd_pursuer and cmd_evader ((N, 2) v m/s, omega rad/s: the laws'
outputs, the last sample's included), reorientation_error (the agent law's, of those), extra
``{role}_{name}`` for each named series, the outcome (status, captured, capture_time,
breach), meta (model, scenario, seed, control rate, mujoco_config). The poses are not kept
(NaN, (N, 3)): no verdict reads them. The samples are the serial kernel's bit for bit
(the series are elementwise arithmetic on the same floats: tests/test_contract.py).

Memory: 37 float64 per sample of each running kept episode (296 B a sample, 296 kB for a
10 s episode at 100 Hz; the serial kernel logs 63 a sample), none once it ended. An episode
that diverges or whose step raises ends without a last sample: it is not judged (its row
keeps the verdicts its scalars give).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pe_mujoco.engines.mujoco.episode import rules
from pe_mujoco.engines.mujoco.episode.hooks import BatchHook
from pe_mujoco.engines.mujoco.series import SERIES, RobotBlock
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.trajectory import Trajectory


class EpisodeSeries(BatchHook):
    """Rebuild each kept episode's series and hand it to ``judge`` (module docstring).

    Args:
        names: the :data:`SERIES` the judge reads (``extra[f"{role}_{name}"]``).
        judge: called once per kept episode that ends with a last sample, with the episode's
            scenario (the plan's: its capture radius in effect) and Trajectory; returns the
            keys to merge into its metrics row.
        keep: per episode, whether to keep and judge it (default: all).
    """

    wants_samples = True

    def __init__(
        self,
        names: Sequence[str],
        judge: Callable[[Any, Trajectory], dict[str, Any]],
        keep: Sequence[bool] | None = None,
    ) -> None:
        unknown = [n for n in names if n not in SERIES]
        if unknown:
            raise ValueError(f"EpisodeSeries: unknown series {unknown}; allowed {list(SERIES)}")
        self.names = tuple(names)
        self.judge = judge
        self.keep_arg = None if keep is None else np.asarray(keep, dtype=bool)

    def start(self, plans, batch, sp) -> None:
        n = len(plans)
        if plans and plans[0].n_pursuers > 1:
            raise ValueError("EpisodeSeries: one-on-one episodes only (a team's verdicts are "
                             "pe_mujoco.theory.team's, from the serial run)")  # fmt: skip
        self.plans = plans
        self.keep = np.ones(n, bool) if self.keep_arg is None else self.keep_arg
        if len(self.keep) != n:
            raise ValueError(f"EpisodeSeries: keep has {len(self.keep)} entries for {n} episodes")
        self.qpos, self.qvel, self.ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        # the state columns a robot's series read, per robot (C.ROLES order): quaternion,
        # linear velocity, yaw rate, wheel speeds, wheel set points
        self.robots = (sp.pursuer, sp.evader)
        self.qcols = np.array([r.qpos + j for r in self.robots for j in range(3, 7)], np.intp)
        self.vcols = np.array(
            [c for r in self.robots for c in (r.qvel, r.qvel + 1, r.qvel + 2, r.qvel + 5,
                                                *r.wheel_qvel)], np.intp)  # fmt: skip
        self.ucols = np.concatenate([r.actuators for r in self.robots]).astype(np.intp)
        self.buf: list[list[np.ndarray]] = [[] for _ in range(n)]
        self.rows: list[dict[str, Any]] = [{} for _ in range(n)]

    def samples(self, k, ids, logged, ends) -> None:
        keep = self.keep[ids]
        if not keep.any():
            return
        sel = ids[keep]
        # a row per episode: rho, delta, gamma, the pursuer's v w, the evader's v w, their
        # saturation, then the state columns (start); the series are formed when it ends
        L = np.array(logged, dtype=float)
        R = np.concatenate(
            (L[keep] if len(sel) < len(ids) else L, self.qpos[sel][:, self.qcols],
             self.qvel[sel][:, self.vcols], self.ctrl[sel][:, self.ucols]), axis=1)  # fmt: skip
        buf = self.buf
        for j, i in enumerate(sel.tolist()):
            buf[i].append(R[j])
        for i, (status, t_event) in ends.items():
            if self.keep[i]:
                self._judge(i, status, t_event)

    def _trajectory(self, i: int, status: str, t_event: float) -> Trajectory:
        """Episode i's Trajectory from its rows (module docstring), the rows dropped."""
        plan = self.plans[i]
        A = np.stack(self.buf[i])
        self.buf[i] = []
        n = len(A)
        t = np.arange(n) * plan.control_dt
        rho, delta, gamma = A[:, 0].copy(), A[:, 1].copy(), A[:, 2].copy()
        reo = np.asarray(plan.agent.reorientation_error(rho, delta, gamma), dtype=float)
        cmd = (A[:, 3:5], A[:, 5:7])  # (pursuer, evader): scene order, as the kernels'
        sat = (A[:, 7], A[:, 8])
        q0, v0 = 9, 9 + len(self.qcols)
        u0 = v0 + len(self.vcols)
        cfg = plan.config
        extra = {}
        for r, role in enumerate(C.ROLES):
            q, v, u = q0 + 4 * r, v0 + 6 * r, u0 + 2 * r
            block = RobotBlock(
                quat=(A[:, q], A[:, q + 1], A[:, q + 2], A[:, q + 3]),
                linvel=(A[:, v], A[:, v + 1], A[:, v + 2]),
                yaw_rate=A[:, v + 3].copy(),
                wheel=A[:, v + 4 : v + 6],
                wheel_cmd=A[:, u : u + 2],
                saturated=sat[r].copy(),
                kv=cfg.motor_kv,
                tau_max=cfg.torque_limit_nm,
            )
            for name in self.names:
                extra[f"{role}_{name}"] = np.array(SERIES[name](block), dtype=float)
        sc = plan.scenario
        captured, breached = rules.outcome(status, sc.role)
        if sc.role == "evasion" and sc.rho_min is not None:
            breached = breached or bool(np.any(rho <= sc.rho_min))
        return Trajectory(
            t=t,
            pursuer_pose=np.full((n, 3), np.nan),
            evader_pose=np.full((n, 3), np.nan),
            rho=rho,
            delta=delta,
            gamma=gamma,
            cmd_pursuer=cmd[0].copy(),
            cmd_evader=cmd[1].copy(),
            reorientation_error=np.broadcast_to(reo, t.shape).copy(),
            role=sc.role,
            captured=bool(captured),
            capture_time=float(t_event) if captured else None,
            safety_violated=bool(breached),
            breach_time=float(t_event) if status == rules.SAFETY_BREACH else None,
            status=status,
            extra=extra,
            meta={
                "model": "mujoco",
                "scenario": sc.name,
                "seed": plan.seed,
                "control_rate_hz": cfg.control_rate_hz,
                "end_time": float(t[-1]),
                "mujoco_config": cfg.as_dict(),
                "series": list(self.names),
            },
        )

    def _judge(self, i: int, status: str, t_event: float) -> None:
        traj = self._trajectory(i, status, t_event)
        self.rows[i] = dict(self.judge(self.plans[i].scenario, traj))

    def finish(self, n_samples) -> list[dict[str, Any]]:
        self.buf = [[] for _ in self.buf]  # episodes that diverged or raised: not judged
        return self.rows
