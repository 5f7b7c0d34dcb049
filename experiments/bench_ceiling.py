"""The ceiling: our MuJoCo kernels against MuJoCo's own loops on the same scene and episodes.

One compiled two-robot scene (pursuit-case2's, capture at 0.1 m, pass-through), N episodes
from seeded random starts (the evader 3-10 m away at a random bearing and heading), each
run to capture or ``--t-final``. Variants, each over the same episodes:

    bare mj_step             a Python loop of ``mj_step`` from each episode's start state,
                             as many physics steps as its serial run took, the start set
                             points held (nothing else)
    bare mj_step, replayed   the same loop with the serial run's own set points written to
                             ``ctrl`` at each control step: the physics the serial run
                             stepped, bit for bit (checked: the same end poses), with no
                             controller. The held loop steps other physics (robots rolling
                             on from their start set points, no turns), which costs less
    rollout open loop, 1/2T  ``mujoco.rollout`` from the same start states, the start
                             set points held (no controller): MuJoCo's C loop, the ceiling
    serial Episode.run       :class:`pe_mujoco.engines.mujoco.serial.Episode`, the compiled
                             model reused (laws, wheel layers, logs, plausibility), with
                             the compiled control step (pe_mujoco.engines.mujoco.episode.
                             compiled: PE_MUJOCO_COMPILED=1; the loop too,
                             compiled.serial_run, MuJoCo's mj_step called from numba), the
                             compiled step with the loop in Python ("per-sample loop":
                             mj_step(m, d, nsub) from Python each sample) and the Python step
                             ("py step": PE_MUJOCO_COMPILED=0)
    run_batch, 1/2T          :func:`pe_mujoco.engines.mujoco.batch.run_batch`, 1 and 2
                             threads (2: a one-thread Batch per thread), compiled and
                             Python control step; "2T, one Batch": one Batch of 2 threads
                             (what run_batch does when a hook listens)

Prints each variant's physics steps per second of wall time and its ratio to the bare loop,
the median [min, max] of the per-round ratios of paired, interleaved rounds
(``experiments/paired.py``), the microseconds per episode per control step, and the two
ratios the targets are about, for the compiled step and the Python one: run_batch /
rollout on 2 threads (target >= 0.9) and serial / bare (target >= 0.9), the serial one
against both bare loops.

    python experiments/bench_ceiling.py [--episodes 32] [--t-final 4] [--repeats 5]
                                        [--seed 0] [--smoke] [--account] [--serial-only]

``--account``: also splits one run of the serial loop (compiled, and with the per-sample
loop) and of run_batch (1 and 2 threads, compiled step) into the time in MuJoCo's step, in
the contact-plausibility monitor, in the control step and the rest, in microseconds per
episode per control step (the timers add a little to each). The serial loop's compiled
step also does the tyre's slip check and reduces the monitor's record of each control step
(its "control step"); its "plausibility" is the hand-over of the monitor's series; the
compiled loop's calls (serial_run: control steps and mj_step together, no timer between
them) are its "compiled loop".

The serial rounds are interleaved episode by episode (``paired_ratios(parts=...)``): each
variant runs episode 0, then each runs episode 1, and so on, so this machine's speed,
which moves by a third within seconds, hits every variant alike; the batch rounds are
whole runs.

``--smoke``: 4 episodes of 0.3 s, 2 rounds (a test runs it in seconds).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

sys.path.insert(0, str(Path(__file__).resolve().parent))  # paired.py, also under runpy
from paired import paired_ratios, print_table, ratio_between  # noqa: E402

from pe_mujoco.engines.mujoco.batch import BatchEpisode, run_batch  # noqa: E402
from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook  # noqa: E402
from pe_mujoco.engines.mujoco.episode.lane import ENV  # noqa: E402
from pe_mujoco.engines.mujoco.serial import Episode, build_physics, mujoco_config  # noqa: E402
from pe_mujoco.spec.scenarios import get_scenario  # noqa: E402

CASE = "pursuit-case2"
STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


def scenarios(n: int, t_final: float, seed: int) -> list:
    """``n`` episodes of CASE from seeded random starts (evader 3-10 m away)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        r = rng.uniform(3.0, 10.0)
        bearing, heading = rng.uniform(-math.pi, math.pi, size=2)
        out.append(get_scenario(CASE, {
            "capture_radius": 0.1, "mujoco.pass_through": True, "t_final": t_final,
            "evader.x": r * math.cos(bearing), "evader.y": r * math.sin(bearing),
            "evader.theta": heading,
        }))  # fmt: skip
    return out


class Ceiling:
    """The episodes, their compiled scene and each variant as a ``() -> (steps, s)``."""

    def __init__(self, scs: list) -> None:
        self.scs = scs
        self.cfg = mujoco_config(scs[0])
        self.physics = build_physics(self.cfg)
        self.m = self.physics[1].model
        rows = _FrictionRows()  # the tyre's friction rows at each sample, for the replay
        self.episodes = [Episode(sc, self.cfg, physics=self.physics) for sc in scs]
        self.nsub = self.episodes[0].nsub
        trajs = []
        for sc in scs:
            rows.start_episode()
            trajs.append(Episode(sc, self.cfg, physics=self.physics, hooks=[rows]).run())
        self.friction = rows.changes
        self.steps = [(len(tr.t) - 1) * self.nsub for tr in trajs]
        self.status = [tr.status for tr in trajs]
        # each episode's set points at each control sample (scene order: the pursuer's
        # wheels, the evader's), for the replayed bare loop
        self.set_points = [
            np.concatenate([tr.extra["pursuer_wheel_cmd_rad_s"],
                            tr.extra["evader_wheel_cmd_rad_s"]], axis=1)[: s // self.nsub]
            for tr, s in zip(trajs, self.steps, strict=True)
        ]  # fmt: skip
        self.end_poses = [(tr.pursuer_pose[-1, :2], tr.evader_pose[-1, :2]) for tr in trajs]
        # start states and set points of each episode, for the bare loop and rollout
        nstate = mujoco.mj_stateSize(self.m, STATE)
        self.x0 = np.zeros((len(scs), nstate))
        self.u0 = np.zeros((len(scs), self.m.nu))
        d = self.physics[1].data
        for i, e in enumerate(self.episodes):
            e.reset()
            mujoco.mj_getState(self.m, d, self.x0[i], STATE)
            self.u0[i] = d.ctrl
        self.nstep = max(self.steps)
        self.controls = np.repeat(self.u0[:, None, :], self.nstep, axis=1)
        self.datas = [mujoco.MjData(self.m) for _ in range(2)]
        self.pool = rollout.Rollout(nthread=2)

    @property
    def total_steps(self) -> int:
        return sum(self.steps)

    def _ids(self, p: int | None) -> list[int]:
        """The episodes of part ``p`` (paired.paired_ratios' ``parts``): episode p, or all."""
        return list(range(len(self.scs))) if p is None else [p]

    def bare(self, p: int | None = None) -> tuple[int, float]:
        d, step, wall = self.physics[1].data, mujoco.mj_step, 0.0
        m = self.m
        ids = self._ids(p)
        for i in ids:
            mujoco.mj_resetData(m, d)
            mujoco.mj_setState(m, d, self.x0[i], STATE)
            d.ctrl[:] = self.u0[i]
            mujoco.mj_forward(m, d)
            t0 = time.perf_counter()
            for _ in range(self.steps[i]):
                step(m, d)
            wall += time.perf_counter() - t0
        return sum(self.steps[i] for i in ids), wall

    def replay(self, p: int | None = None) -> tuple[int, float]:
        """The bare loop with each serial run's own set points written at each control
        sample: the same physics as the serial run, no controller."""
        d, step, wall = self.physics[1].data, mujoco.mj_step, 0.0
        m, nsub = self.m, self.nsub
        sp = self.physics[1]
        pa, ea = sp.robots["pursuer"].qpos, sp.robots["evader"].qpos
        rows = m.pair_solreffriction
        ids = self._ids(p)
        for i in ids:
            u = self.set_points[i]
            mujoco.mj_resetData(m, d)  # the solver's warm start too, as Episode.reset does
            mujoco.mj_setState(m, d, self.x0[i], STATE)
            d.ctrl[:] = self.u0[i]
            mujoco.mj_forward(m, d)
            ctrl, changes = d.ctrl, self.friction[i]
            t0 = time.perf_counter()
            for k, row in enumerate(u):
                ctrl[:] = row
                if k in changes:  # the tyre's write of the friction rows (pe_mujoco...tyre)
                    rows[:] = changes[k]
                for _ in range(nsub):
                    step(m, d)
            wall += time.perf_counter() - t0
            p, e = self.end_poses[i]
            if not (np.array_equal(d.qpos[pa : pa + 2], p)
                    and np.array_equal(d.qpos[ea : ea + 2], e)):  # fmt: skip
                raise RuntimeError(f"episode {i}: the replayed set points did not reproduce "
                                   "the serial run's end poses")  # fmt: skip
        return sum(self.steps[i] for i in ids), wall

    def rollout(self, nthread: int) -> tuple[int, float]:
        t0 = time.perf_counter()
        if nthread == 1:
            rollout.rollout(self.m, self.datas[0], self.x0, self.controls, nstep=self.nstep)
        else:
            self.pool.rollout(self.m, self.datas[:nthread], self.x0, self.controls,
                              nstep=self.nstep)  # fmt: skip
        return len(self.scs) * self.nstep, time.perf_counter() - t0

    def serial(
        self, compiled: bool = True, loop: bool = True, p: int | None = None
    ) -> tuple[int, float]:
        """The serial kernel (each episode built and run: Episode(...).run()); ``loop``
        False: the compiled step's per-sample loop (MuJoCo's mj_step called from Python), as
        when compiled.serial_run cannot be used."""
        from pe_mujoco.engines.mujoco.episode import compiled as cm

        found = cm.mj_step_address
        if not loop:
            cm.mj_step_address = lambda: (None, "bench: per-sample loop")
            cm._NOTED.add("bench: per-sample loop")  # (no note)
        try:
            with _step(compiled):
                return self._serial(self._ids(p))
        finally:
            cm.mj_step_address = found

    def _serial(self, ids: list[int]) -> tuple[int, float]:
        t0 = time.perf_counter()
        n = 0
        for i in ids:
            e = Episode(self.scs[i], self.cfg, physics=self.physics)
            n += (len(e.run().t) - 1) * e.nsub
        return n, time.perf_counter() - t0

    def batch(self, nthread: int, compiled: bool = True, one: bool = False) -> tuple[int, float]:
        """run_batch; ``one``: as one Batch of ``nthread`` threads (a no-op hook makes
        run_batch keep one Batch), not its per-thread groups."""
        from pe_mujoco.engines.mujoco.episode.hooks import BatchHook

        hooks = [BatchHook()] if one else ()
        t0 = time.perf_counter()
        with _step(compiled):
            eps = [BatchEpisode(sc, self.cfg) for sc in self.scs]
            rows = run_batch(eps, nthread=nthread, hooks=hooks)
        wall = time.perf_counter() - t0
        got = [r["status"] for r in rows]
        if got != self.status:  # the batch is the serial kernel's twin: same outcomes
            raise RuntimeError(f"run_batch statuses {got} differ from serial {self.status}")
        return self.total_steps, wall

    def close(self) -> None:
        self.pool.close()


class _FrictionRows(EpisodeHook):
    """A hook that keeps, per episode, the model's ``pair_solreffriction`` at each control
    sample where it changed (the tyre writes them: pe_mujoco.engines.mujoco.tyre), so the
    replayed bare loop steps the same physics. As a caller's hook it runs after the tyre's."""

    def __init__(self) -> None:
        self.changes: list[dict[int, np.ndarray]] = []

    def start_episode(self) -> None:
        self.changes.append({})
        self.last = None

    def start(self, plan, sp) -> None:
        self.rows = sp.model.pair_solreffriction

    def control_step(self, k: int, sp) -> None:
        if self.last is None or not np.array_equal(self.rows, self.last):
            self.last = self.rows.copy()
            self.changes[-1][k] = self.last


def account(c: Ceiling, serial_only: bool = False) -> dict[str, dict[str, float]]:
    """One run of the serial loop (compiled, per-sample) and of run_batch (1 and 2 threads;
    not with ``serial_only``), each split into MuJoCo's step, the plausibility monitor, the
    control step, the compiled loop and the rest (us per episode per control step), by
    timers around those calls; on 2 threads the timers add up both threads' time, and the
    rest is what is left of twice the wall time."""
    import mujoco.batch as mb

    from pe_mujoco.engines.mujoco import plausibility
    from pe_mujoco.engines.mujoco.episode import compiled

    acc: dict[str, float] = {}
    saved = []

    def timed(obj, name, key):
        f = getattr(obj, name)
        saved.append((obj, name, f))

        def g(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                acc[key] = acc.get(key, 0.0) + time.perf_counter() - t0

        setattr(obj, name, g)

    timed(mujoco, "mj_step", "physics")
    timed(mb.Batch, "step", "physics")
    timed(plausibility.PlausibilityMonitor, "record", "plausibility")  # the batch's
    timed(plausibility.PlausibilityMonitor, "reduced", "plausibility")  # the serial's hand-over
    timed(compiled, "serial_step", "control step")
    timed(compiled, "serial_run", "compiled loop")
    timed(compiled, "step", "control step")
    out = {}
    samples = c.total_steps / c.nsub
    try:
        for name, run in (("serial Episode.run", c.serial),
                          ("serial per-sample loop", lambda: c.serial(loop=False)),
                          ("run_batch 1T", lambda: c.batch(1)),
                          ("run_batch 2T", lambda: c.batch(2))):  # fmt: skip
            if serial_only and not name.startswith("serial"):
                continue
            acc.clear()
            t0 = time.perf_counter()
            run()
            # 2 threads: the timers add up both threads' time, so the rest is of 2 x wall
            total = (2 if name.endswith("2T") else 1) * (time.perf_counter() - t0)
            parts = {k: 1e6 * v / samples for k, v in acc.items()}
            parts["rest"] = 1e6 * (total - sum(acc.values())) / samples
            out[name] = parts
    finally:
        for obj, name, f in reversed(saved):
            setattr(obj, name, f)
    return out


class _step:
    """The compiled control step on or off (its environment variable) inside the block."""

    def __init__(self, on: bool) -> None:
        self.on = on

    def __enter__(self):
        self.old = os.environ.get(ENV)
        os.environ[ENV] = "1" if self.on else "0"

    def __exit__(self, *exc):
        if self.old is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = self.old


def add_episode_args(
    ap: argparse.ArgumentParser, rounds: str = "--repeats", default: int = 5
) -> None:
    """The episodes' options (--episodes, --t-final s, --seed) and the rounds' (``rounds``)
    of this bench and of the scripts that run its episodes (ab_serial.py)."""
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--t-final", type=float, default=4.0, help="s, each episode at most")
    ap.add_argument(rounds, type=int, default=default, help="paired rounds (>= 1)")
    ap.add_argument("--seed", type=int, default=0, help="of the random starts")


def check_episode_args(ap: argparse.ArgumentParser, args, rounds: str = "--repeats") -> None:
    """One message naming the option and its allowed range for a bad value."""
    n = getattr(args, rounds.lstrip("-").replace("-", "_"))
    for name, v, ok in (("--episodes", args.episodes, args.episodes >= 1),
                        (rounds, n, n >= 1),
                        ("--t-final", args.t_final, 0 < args.t_final <= 1000)):  # fmt: skip
        if not ok:
            ap.error(f"{name} {v}: allowed {'0 < s <= 1000' if name == '--t-final' else '>= 1'}")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_episode_args(ap)
    ap.add_argument("--smoke", action="store_true", help="4 episodes of 0.3 s, 2 rounds")
    ap.add_argument("--account", action="store_true", help="where the time of one run goes")
    ap.add_argument(
        "--serial-only",
        action="store_true",
        help="the bare loop and the serial variants only (the serial target)",
    )
    args = ap.parse_args(argv)
    if args.smoke:
        args.episodes, args.t_final, args.repeats = 4, 0.3, 2
    check_episode_args(ap, args)
    c = Ceiling(scenarios(args.episodes, args.t_final, args.seed))
    try:
        # the serial kernel against the bare loops, interleaved episode by episode (each
        # variant's round: every episode once; its parts: one episode each)
        serial = {
            "bare mj_step": c.bare,
            "bare mj_step, replayed": c.replay,
            "serial Episode.run": lambda p: c.serial(p=p),
            "serial Episode.run, per-sample loop": lambda p: c.serial(loop=False, p=p),
            "serial Episode.run, py step": lambda p: c.serial(False, p=p),
        }
        sstats = paired_ratios(serial, baseline="bare mj_step", repeats=args.repeats,
                               parts=len(c.scs))  # fmt: skip
        # the batched kernel against rollout: whole runs (a batch is all its episodes)
        batch = {
            "bare mj_step": c.bare,
            "rollout open loop 1T": lambda: c.rollout(1),
            "rollout open loop 2T": lambda: c.rollout(2),
            "run_batch 1T": lambda: c.batch(1),
            "run_batch 2T": lambda: c.batch(2),
            "run_batch 2T, one Batch": lambda: c.batch(2, one=True),
            "run_batch 1T, py step": lambda: c.batch(1, False),
            "run_batch 2T, py step": lambda: c.batch(2, False),
        }
        bstats = None
        if not args.serial_only:
            bstats = paired_ratios(batch, baseline="bare mj_step", repeats=args.repeats)
        accounts = account(c, args.serial_only) if args.account else None
    finally:
        c.close()
    print(f"{CASE}, {args.episodes} episodes from random starts (seed {args.seed}), t_final "
          f"{args.t_final:g} s, {c.total_steps:,} physics steps, {c.nsub} per control step; "
          f"{sum(s == 'captured' for s in c.status)} captured")  # fmt: skip

    def notes(stats):
        return {
            n: f"{1e6 * c.nsub / s.median_throughput:6.1f} us per episode per control step"
            for n, s in stats.items()
        }

    print("serial kernel, rounds interleaved episode by episode:")
    print_table(sstats, notes=notes(sstats))
    if bstats is not None:
        print("batched kernel and rollout, rounds of whole runs:")
        print_table(bstats, notes=notes(bstats))
    if accounts:
        print(
            "where the time goes (one run each), us per episode per control step "
            "(2T: of both threads' time, 2 x wall; its rest includes a thread's idle):"
        )
        for name, parts in accounts.items():
            print(f"  {name:22s} " + ", ".join(f"{k} {v:6.1f}" for k, v in parts.items()))
    out = {}
    for tag, sfx in (("compiled step", ""), ("Python step", ", py step")):
        s = sstats["serial Episode.run" + sfx]
        rp, rlo, rhi = ratio_between(s, sstats["bare mj_step, replayed"])
        line = (f"serial / bare mj_step: {s.median_ratio:.3f} [{s.min_ratio:.3f}, "
                f"{s.max_ratio:.3f}], / bare replayed: {rp:.3f} [{rlo:.3f}, {rhi:.3f}] "
                "(target >= 0.9)")  # fmt: skip
        b_over_r = math.nan
        if bstats is not None:
            b_over_r, lo, hi = ratio_between(bstats["run_batch 2T" + sfx],
                                             bstats["rollout open loop 2T"])  # fmt: skip
            line = (f"run_batch / rollout, 2 threads: {b_over_r:.3f} [{lo:.3f}, {hi:.3f}] "
                    f"(target >= 0.9); " + line)  # fmt: skip
        print(f"{tag:13s}: {line}")
        out[sfx] = (b_over_r, s.median_ratio, rp)
    loop, lo, hi = ratio_between(sstats["serial Episode.run"],
                                 sstats["serial Episode.run, per-sample loop"])  # fmt: skip
    print(f"serial Episode.run, compiled loop / per-sample loop: {loop:.3f} [{lo:.3f}, {hi:.3f}]")
    if bstats is not None:
        g, lo, hi = ratio_between(bstats["run_batch 2T"], bstats["run_batch 2T, one Batch"])
        print(f"run_batch 2T, a Batch per thread / one Batch of 2 threads: {g:.3f} "
              f"[{lo:.3f}, {hi:.3f}]")  # fmt: skip
    return {
        "stats": sstats,
        "batch_stats": bstats,
        "batch_over_rollout_2t": out[""][0],
        "serial_over_bare": out[""][1],
        "batch_over_rollout_2t_python": out[", py step"][0],
        "serial_over_bare_python": out[", py step"][1],
        "serial_over_replayed": out[""][2],
        "serial_over_replayed_python": out[", py step"][2],
        "replayed_over_bare": sstats["bare mj_step, replayed"].median_ratio,
        "serial_loop_over_per_sample": loop,
        "physics_steps": c.total_steps,
    }


if __name__ == "__main__":
    main()
