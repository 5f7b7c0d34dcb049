"""Each batched episode's series, rebuilt from the batched kernel's samples and handed on.

:class:`EpisodeSeries` is a :class:`pe_mujoco.engines.mujoco.episode.hooks.BatchHook` with
``wants_samples``: at every control sample of :func:`pe_mujoco.engines.mujoco.batch.run_batch`
it keeps, for the episodes it is asked to keep, what the serial kernel logs for them and the
named series of both robots (:data:`pe_mujoco.engines.mujoco.series.SERIES`, the serial
kernel's one definition; the named ones only). When an episode ends it builds that
episode's :class:`pe_mujoco.spec.trajectory.Trajectory`, as
:class:`pe_mujoco.engines.mujoco.serial.Episode` would return it but holding only those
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

Memory: (7 + 2 * the named series' width) float64 per sample of each running kept episode
(5 series, 19 floats: 152 B a sample, 152 kB for a 10 s episode at 100 Hz), none once it
ended. An episode that diverges or whose step raises ends without a last sample: it is not
judged (its row keeps the verdicts its scalars give).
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
        self.plans = plans
        self.keep = np.ones(n, bool) if self.keep_arg is None else self.keep_arg
        if len(self.keep) != n:
            raise ValueError(f"EpisodeSeries: keep has {len(self.keep)} entries for {n} episodes")
        self.qpos, self.qvel, self.ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        self.robots = (sp.pursuer, sp.evader)  # C.ROLES order
        cfgs = [p.config for p in plans]
        self.kv = np.array([c.motor_kv for c in cfgs])
        self.tau = np.array([c.torque_limit_nm for c in cfgs])
        self.pursuit = np.array([p.is_pursuit for p in plans])
        self.buf: list[list[np.ndarray]] = [[] for _ in range(n)]
        self.rows: list[dict[str, Any]] = [{} for _ in range(n)]
        self.cols: dict[str, slice] | None = None

    def samples(self, k, ids, logged, ends) -> None:
        keep = self.keep[ids]
        if not keep.any():
            return
        sel = ids[keep]
        L = np.array(logged, dtype=float)[keep]  # rho, delta, gamma, agent v w, opp v w, sats
        q, v, u = self.qpos[sel], self.qvel[sel], self.ctrl[sel]
        pur = self.pursuit[sel]
        # (pursuer, evader) order, as the serial kernel's _Series reorders its logs
        cmd_p = np.where(pur[:, None], L[:, 3:5], L[:, 5:7])
        cmd_e = np.where(pur[:, None], L[:, 5:7], L[:, 3:5])
        sat = (np.where(pur, L[:, 7], L[:, 8]), np.where(pur, L[:, 8], L[:, 7]))
        parts = [L[:, 0:3], cmd_p, cmd_e]
        kv, tau = self.kv[sel][:, None], self.tau[sel][:, None]
        cols, at = {}, 7
        for i, r in enumerate(self.robots):
            a, w = r.qpos, r.qvel
            block = RobotBlock(
                quat=tuple(q[:, a + j] for j in range(3, 7)),
                linvel=(v[:, w], v[:, w + 1], v[:, w + 2]),
                yaw_rate=v[:, w + 5],
                wheel=v[:, r.wheel_qvel],
                wheel_cmd=u[:, r.actuators],
                saturated=sat[i],
                kv=kv,
                tau_max=tau,
            )
            for name in self.names:
                x = np.asarray(SERIES[name](block), dtype=float)
                width = x.shape[1] if x.ndim > 1 else 0  # 0: a (N,) series
                x = x.reshape(len(sel), -1)
                cols[(C.ROLES[i], name, width)] = slice(at, at + x.shape[1])
                at += x.shape[1]
                parts.append(x)
        if self.cols is None:
            self.cols = cols
        R = np.concatenate(parts, axis=1)
        for j, i in enumerate(sel.tolist()):
            self.buf[i].append(R[j])
        for i, (status, t_event) in ends.items():
            if self.keep[i]:
                self._judge(i, status, t_event)

    def _judge(self, i: int, status: str, t_event: float) -> None:
        plan = self.plans[i]
        A = np.stack(self.buf[i])
        self.buf[i] = []
        n = len(A)
        t = np.arange(n) * plan.control_dt
        rho, delta, gamma = A[:, 0].copy(), A[:, 1].copy(), A[:, 2].copy()
        reo = np.asarray(plan.agent.reorientation_error(rho, delta, gamma), dtype=float)
        extra = {}
        for (role, name, width), s in self.cols.items():
            extra[f"{role}_{name}"] = A[:, s].copy() if width else A[:, s.start].copy()
        sc = plan.scenario
        captured, breached = rules.outcome(status, sc.role)
        if sc.role == "evasion" and sc.rho_min is not None:
            breached = breached or bool(np.any(rho <= sc.rho_min))
        traj = Trajectory(
            t=t,
            pursuer_pose=np.full((n, 3), np.nan),
            evader_pose=np.full((n, 3), np.nan),
            rho=rho,
            delta=delta,
            gamma=gamma,
            cmd_pursuer=A[:, 3:5].copy(),
            cmd_evader=A[:, 5:7].copy(),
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
                "control_rate_hz": plan.config.control_rate_hz,
                "end_time": float(t[-1]),
                "mujoco_config": plan.config.as_dict(),
                "series": list(self.names),
            },
        )
        self.rows[i] = dict(self.judge(sc, traj))

    def finish(self, n_samples) -> list[dict[str, Any]]:
        self.buf = [[] for _ in self.buf]  # episodes that diverged or raised: not judged
        return self.rows
