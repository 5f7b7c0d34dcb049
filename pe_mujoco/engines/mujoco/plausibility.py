"""Contact plausibility of a MuJoCo run, measured every physics step.

A MuJoCo run is evidence only where its contact is plausible: a driven wheel that leaves the
floor, a normal force many times the static load, a caster carrying the robot or a contact
that pumps energy in are artefacts of the contact model, and no MuJoCo warning fires for any
of them. :class:`PlausibilityMonitor` measures them from the plausibility sensors of
the robot's robot.xml, one sample per physics step, without stepping one physics step at a time:

* per robot, per physics step: the normal load of each driven wheel and of each caster
  (``touch`` sensors, N), and the world-frame linear and angular velocity of each wheel
  (``framelinvel`` / ``frameangvel``), from which the contact-point slip velocity
  v + omega x (0, 0, -r) (m/s; r = the robot's calibrated rolling radius: the contact
  point lies that far under the axle of a sphere wheel on a flat floor, not the geometric
  radius 0.28 mm further down, which reads 5-8 mm/s of slip in pure rolling) and the normal
  contact power F_n v_z (W) follow;
* the sensors keep ``nsample`` = physics steps per control step values in MuJoCo's sensor
  history buffer (``MjData.history``; set by :func:`pe_mujoco.engines.mujoco.arena.build_scene`),
  so the
  episode loop, which advances a whole control step in one ``mj_step(m, d, nsub)`` call,
  copies that buffer once per control step (:meth:`PlausibilityMonitor.record`, about a
  microsecond) and the monitor reduces the copies in vectorised chunks.

Figures (per robot with a ``pursuer_`` / ``evader_`` prefix, ``pursuer2_`` .. for a team's
further pursuers, and the worst robot's without):

* ``unloaded_fraction``: share of physics steps in which a driven wheel carries less than
  :data:`UNLOADED_LOAD_FRACTION` of its static load (the wheel is off the floor);
* ``peak_wheel_load_ratio``: largest wheel normal force over its static load, (m g less
  what the casters carry at rest, :func:`caster_static_load`) / 2;
* ``peak_caster_load_n`` and ``peak_caster_load_fraction`` (of the robot's weight m g),
  ``caster_contact_fraction`` (share of steps with a caster carrying more than its
  static load plus :data:`CASTER_LOADED_FRACTION` of the weight);
* ``peak_contact_slip_m_s``: largest contact-point slip speed of a loaded driven wheel
  (the axle's sideways speed, ``peak_lateral_slip_m_s``, misses the wheel's spin);
* ``contact_energy_injected_j``: the largest net work the wheels' normal contact forces do
  on the robot over any time interval, max over t1 < t2 of the integral of sum F_n v_z dt
  (J). A passive contact gives back at most the energy it stored (F_n^2 / 2k, millijoules);
  a wheel knocked off the floor by its contact shows up here.

:class:`Envelope` holds the thresholds, derived from the robot (load transfer m a h / L at
the accelerations friction allows: :meth:`Envelope.derive`, :func:`envelope_of`;
models/README.md, "Plausibility envelope"); :func:`verdict` names the figures outside it.
The monitor copies only the sensor columns it reads, into a buffer of at most
:data:`BUFFER_BYTES` whatever the batch size.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from pe_mujoco.engines.mujoco.episode import lane
from pe_mujoco.engines.mujoco.episode.hooks import EpisodeHook
from pe_mujoco.engines.mujoco.physics import (  # noqa: F401 - re-exported
    caster_static_load,
    robot_geometry,
    scene_robot_names,
)
from pe_mujoco.engines.mujoco.tyre import TyreHook
from pe_mujoco.spec import constants as C
from pe_mujoco.spec.errors import DiskFull
from pe_mujoco.spec.robots import RobotSpec
from pe_mujoco.spec.robots import robot as default_robot

#: A driven wheel whose normal load is below this share of its static load is "unloaded".
UNLOADED_LOAD_FRACTION = 0.01
#: A caster whose load exceeds its static load (its mount's preload) by this share of the
#: robot's weight counts as loaded (taking a pitch moment; mere contact means nothing).
CASTER_LOADED_FRACTION = 0.01
#: Control steps buffered before a vectorised reduction.
CHUNK = 256

#: Figure names of one robot (prefixed by role) and of the run (worse of the two robots).
FIGURES = (
    "unloaded_fraction",
    "peak_wheel_load_ratio",
    "peak_caster_load_n",
    "peak_caster_load_fraction",
    "caster_contact_fraction",
    "peak_contact_slip_m_s",
    "contact_energy_injected_j",
)


#: The per control interval series of a robot, in the reduction's order (its ``series``
#: rows): the smallest driven-wheel load (N), the largest caster load (N), the largest
#: contact-point slip speed of a loaded wheel (m/s).
_SERIES_KEYS = ("wheel_load_min_n", "caster_load_max_n", "contact_slip_max_m_s")


def series_names(robots=C.ROLES) -> tuple[str, ...]:
    """The per control interval series of the serial loop (N, m/s) of the robots named
    ``robots`` (attachment names): :data:`_SERIES_KEYS` of each."""
    return tuple(f"{role}_{name}" for role in robots for name in _SERIES_KEYS)


def keys_of(robots=C.ROLES) -> tuple[str, ...]:
    """Keys of :meth:`PlausibilityMonitor.results` of a scene with the robots ``robots``: the
    run's figures (the worst robot's), per robot, the verdict."""
    return (
        FIGURES
        + tuple(f"{role}_{f}" for role in robots for f in FIGURES)
        + ("plausible", "implausible")
    )


#: The series of a one-on-one scene (a team's: :func:`series_names` of its robots).
SERIES = series_names()
#: Keys of :meth:`PlausibilityMonitor.results` of a one-on-one scene (a team adds each
#: further pursuer's figures: :func:`keys_of`).
KEYS = keys_of()


@dataclass(frozen=True)
class Envelope:
    """Thresholds of a plausible wheel-ground contact, derived from the robot
    (models/README.md, "Plausibility envelope"; :meth:`derive`).

    Attributes:
        max_unloaded_fraction: share of physics steps with a driven wheel unloaded. A wheel
            lifts only when the lateral load transfer m a_y h / b exceeds its static load,
            i.e. at a_y > g b / (2 h) = 2.4 g, beyond any mu <= 1: 0.
        max_wheel_load_ratio: peak wheel normal force over the static load m g / 2: the
            lateral load transfer at the largest acceleration friction allows,
            1 + 2 mu h / b (b track, h centre-of-mass height); a run whose chassis a
            teammate pushed adds 2 M / (W b) for the push's moment M
            (:meth:`with_collision`).
        max_caster_load_fraction: peak caster load over the robot's weight W = m g. The
            robot's pitch balance about its centre of mass, N L = F h + d(spin)/dt, with
            the wheels' spin-up fed by the motors (sum I alpha = 2 tau - F r), gives
            N L = 2 tau + F (h - r): with traction F <= mu W and motor torque |tau| <=
            tau_max, N <= max(mu W h, 2 tau_max + mu W |r - h|) / L (L: the caster's
            distance from the axle, r the rolling radius), plus what the caster carries at
            rest. With wheels that grip (no spin-up) it is the load transfer mu h / L; with
            wheels spinning under a saturated motor the motors' reaction 2 tau_max / L.
        max_energy_injected_j: largest net normal-contact work over any interval (J); not
            derived (a passive contact returns millijoules; a wheel thrown off the floor
            tenths of joules).
    """

    max_unloaded_fraction: float = 0.0
    max_wheel_load_ratio: float = 1.41
    max_caster_load_fraction: float = 0.724
    max_energy_injected_j: float = 0.5

    @classmethod
    def derive(
        cls, mu: float, torque_limit_nm: float, com_height_m: float, caster_arm_m: float,
        track_m: float, wheel_radius_m: float, weight_n: float,
        caster_static_fraction: float = 0.0,
    ):  # fmt: skip
        """The envelope of a robot of weight ``weight_n`` (N) with its centre of mass
        ``com_height_m`` above the floor on the axle's vertical, casters ``caster_arm_m``
        ahead of and behind the axle, wheels of rolling radius ``wheel_radius_m`` ``track_m``
        apart, motors of up to ``torque_limit_nm`` (N m per wheel), each caster carrying
        ``caster_static_fraction`` of the weight at rest, on ground of friction up to
        ``mu`` (see the attributes for the formulas)."""
        h, L, r = com_height_m, caster_arm_m, wheel_radius_m
        pitch = max(mu * h, 2.0 * torque_limit_nm / weight_n + mu * abs(r - h)) / L
        return cls(
            max_unloaded_fraction=0.0,
            max_wheel_load_ratio=1.0 + 2.0 * mu * h / track_m,
            max_caster_load_fraction=caster_static_fraction + pitch,
        )

    def with_collision(self, moment_n_m: float, weight_n: float, track_m: float) -> Envelope:
        """The envelope of a run whose chassis were pushed by a teammate: a horizontal
        contact force F at height z puts the moment F |z - h| on the robot about its centre
        of mass (``moment_n_m``, the largest of the run: the teammate events'
        ``peak_moment_n_m``, pe_mujoco.engines.mujoco.episode.teammates). Taken by the
        wheels (a push from the side; one from the front goes to a caster and unloads the
        wheels), it adds M / b to one wheel's load on top of the lateral transfer the
        tyres' friction already allows: the wheel bound becomes
        1 + 2 (mu W h + M) / (W b), i.e. ``max_wheel_load_ratio`` + 2 M / (W b). Quasi-
        static (the chassis' roll inertia spreads a short push: the bound is an upper one);
        the other bounds are unchanged (a wheel still cannot lift below 2.4 g)."""
        extra = 2.0 * max(0.0, float(moment_n_m)) / (float(weight_n) * float(track_m))
        return dataclasses.replace(self, max_wheel_load_ratio=self.max_wheel_load_ratio + extra)


def collision_moment(events) -> float:
    """The largest ``peak_moment_n_m`` (N m) of a run's teammate contact events (0: none)."""
    return max((float(e.get("peak_moment_n_m", 0.0)) for e in events), default=0.0)


def verdict(figures: dict, envelope: Envelope) -> list[str]:
    """Names (with values and thresholds) of the run's figures outside ``envelope``."""
    checks = (
        ("unloaded_fraction", envelope.max_unloaded_fraction),
        ("peak_wheel_load_ratio", envelope.max_wheel_load_ratio),
        ("peak_caster_load_fraction", envelope.max_caster_load_fraction),
        ("contact_energy_injected_j", envelope.max_energy_injected_j),
    )
    out = []
    for key, limit in checks:
        value = figures.get(key, math.nan)
        if not (value <= limit):  # NaN is outside too
            out.append(f"{key}={value:.4g} > {limit:.4g}")
    return out


def console_line(figures: dict) -> str | None:
    """One console line for a run outside the envelope, else None."""
    bad = figures.get("implausible") or ""
    if not bad:
        return None
    return f"physics implausible (contact outside the envelope): {bad}"


def figures_of(traj) -> dict:
    """The plausibility figures of a MuJoCo Trajectory ({} for a kinematic one)."""
    return dict(traj.meta.get("hooks", {}).get("plausibility", {}))


class PlausibilityHook(EpisodeHook):
    """The serial kernel's plausibility hook (pe_mujoco.engines.mujoco.episode.hooks): at every
    control
    sample k >= 1 it buffers the sensor histories of the nsub physics steps since sample
    k - 1; ``finish`` gives ``{"plausibility": figures}`` (Trajectory.meta["hooks"]) and,
    per robot, the series :data:`SERIES` on the control grid (Trajectory.extra, so rerun
    recordings show them; sample k holds the interval (k-1, k], sample 0 is NaN)."""

    def __init__(self, log=None) -> None:
        #: where the series go in a run whose logs stream to disk (the serial kernel's
        #: spill: ``append(name, values)`` and ``series(name, n)``), else kept in memory
        self.log = log

    def start(self, plan, sp) -> None:
        self.monitor = PlausibilityMonitor(sp.model, series=True, robot=sp.robot_spec,
                                           parts=scene_parts(sp))  # fmt: skip
        self._record = self.monitor.record
        self._history = sp.data.history
        self.series = series_names(self.monitor.layout.names)
        self._lost = False  # the streamed series could not be written (a full disk)
        if self.log is not None:
            for name in self.series:  # sample 0 holds no interval
                self.log.append(name, np.full(1, np.nan))
            self.monitor.series_sink = self._sink

    def _sink(self, name: str, values) -> None:
        """The monitor's series to the spill; a full disk stops them (not the figures,
        which the monitor keeps accumulating; the kernel's own next write ends the run)."""
        if not self._lost:
            try:
                self.log.append(name, values)
            except DiskFull:
                self._lost = True

    def control_step(self, k: int, sp) -> None:
        if k:
            self._record(self._history)

    def finish(self, n: int) -> dict:
        out: dict = {"plausibility": self.monitor.results()[0]}
        if self.log is not None:
            try:
                if not self._lost:
                    out.update(
                        {name: self.log.series(name, n, fill=np.nan) for name in self.series}
                    )
            except DiskFull:
                self._lost = True
            if self._lost:  # the figures are kept; the streamed series are not
                out["plausibility_series"] = "not kept: the disk filled"
            return out
        for name in self.series:
            values = self.monitor.series_values(name)
            x = np.full(n, np.nan)
            m = min(len(values), n - 1)
            x[1 : 1 + m] = values[:m]
            out[name] = x
        return out


#: Largest buffer of sensor samples a monitor holds between reductions (bytes), whatever
#: the batch size: the chunk of control steps shrinks as the batch grows.
BUFFER_BYTES = 1_000_000


def ground_friction(model: mujoco.MjModel) -> float:
    """The largest sliding friction a driven wheel meets in ``model``: over the wheel-ground
    contact pairs (pe_mujoco.engines.mujoco.arena.add_wheel_ground_pairs)."""
    return float(model.pair_friction[:, 0].max()) if model.npair else C.FLOOR_FRICTION


#: The envelope's friction is never below the tyre on dry ground (mu 1, the nominal floor):
#: on a slippery floor the quasi-static transfer mu h / L is tighter than the few per cent
#: the unmodelled vertical dynamics (suspension settling, the chassis' pitch pendulum) add
#: (pursuit-case1 at speed on mu 0.05: peak wheel load 1.025 static against 1 + 2 mu h / b
#: = 1.021), so the bound is taken at the largest friction a wheel can meet.
ENVELOPE_MIN_FRICTION = C.FLOOR_FRICTION


def envelope_friction(mu: float) -> float:
    """The friction (dimensionless) the envelope of a run whose largest ground friction is
    ``mu`` is derived at: max(mu, :data:`ENVELOPE_MIN_FRICTION`)."""
    return max(float(mu), ENVELOPE_MIN_FRICTION)


def torque_limit(model: mujoco.MjModel) -> float:
    """The largest motor torque (N m) of the compiled scene's wheel actuators."""
    return float(np.abs(model.actuator_forcerange).max())


def envelope_of(
    model: mujoco.MjModel, mu: float | None = None, robot: RobotSpec | None = None,
    torque_limit_nm: float | None = None,
) -> Envelope:  # fmt: skip
    """The derived envelope (:meth:`Envelope.derive`) of the robot in ``model`` for a run
    whose largest ground friction is ``mu`` (default :func:`ground_friction`) and motor
    torque limit ``torque_limit_nm`` (default :func:`torque_limit`)."""
    mu = ground_friction(model) if mu is None else float(mu)
    tau = torque_limit(model) if torque_limit_nm is None else float(torque_limit_nm)
    return Envelope.derive(envelope_friction(mu), tau, **robot_geometry(model, robot))


class _Layout:
    """Where the plausibility sensors' samples lie: in ``MjData.history`` (``cols``) and in
    the monitor's compact copy of those columns (every other index)."""

    def __init__(self, model: mujoco.MjModel, robot: RobotSpec | None = None) -> None:
        def sensor(role, name):
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, C.scoped(role, name))
            if i < 0:
                raise KeyError(f"no sensor {C.scoped(role, name)!r} (the robot's robot.xml)")
            return i

        #: the robots' attachment names (scene order)
        self.names = scene_robot_names(model)
        first = sensor(C.PURSUER, C.WHEEL_LOAD_SENSORS[0])
        self.n = int(model.sensor_history[first, 0])
        if self.n < 1:
            raise ValueError(
                "plausibility sensors have no history buffer: build the scene with "
                "pe_mujoco.engines.mujoco.arena.build_scene(history_samples=physics steps per "
                "control step)"
            )
        adr0 = int(model.sensor_historyadr[first])
        time_idx = adr0 + 2 + np.arange(self.n)

        def values(role, name, dim, used=None):
            i = sensor(role, name)
            if int(model.sensor_history[i, 0]) != self.n or int(model.sensor_dim[i]) != dim:
                raise ValueError(f"sensor {C.scoped(role, name)!r}: nsample/dim mismatch")
            adr = int(model.sensor_historyadr[i]) + 2 + self.n
            idx = adr + np.arange(self.n * dim).reshape(self.n, dim)
            return idx if used is None else idx[:, used]

        wheel_load, caster_load, linvel, angvel = {}, {}, {}, {}
        self.static_load, self.weight, self.caster_static = {}, {}, {}
        g = float(np.linalg.norm(model.opt.gravity))
        for role in self.names:
            wheel_load[role] = np.stack(
                [values(role, s, 1)[:, 0] for s in C.WHEEL_LOAD_SENSORS], axis=-1
            )  # (n, 2)
            caster_load[role] = np.stack(
                [values(role, s, 1)[:, 0] for s in C.CASTER_LOAD_SENSORS], axis=-1
            )
            linvel[role] = np.stack(
                [values(role, s, 3) for s in C.WHEEL_LINVEL_SENSORS], axis=-2
            )  # (n, 2, 3)
            angvel[role] = np.stack(  # only x and y enter the contact-point slip
                [values(role, s, 3, [0, 1]) for s in C.WHEEL_ANGVEL_SENSORS], axis=-2
            )  # (n, 2, 2)
            chassis = mujoco.mj_name2id(
                model, mujoco.mjtObj.mjOBJ_BODY, C.scoped(role, C.CHASSIS_BODY)
            )
            frame = int(model.body_parentid[chassis])  # attachment frame (freejoint)
            mass = float(model.body_subtreemass[frame])
            self.weight[role] = mass * g
            self.caster_static[role] = caster_static_load(model, role)
            self.static_load[role] = 0.5 * (mass * g - 2.0 * self.caster_static[role])
        # the columns read: only these are copied out of the history each control step
        parts = [time_idx] + [
            a[role].ravel()
            for a in (wheel_load, caster_load, linvel, angvel)
            for role in self.names
        ]
        self.cols = np.unique(np.concatenate(parts))

        def local(idx):
            return np.searchsorted(self.cols, idx)

        self.time_idx = local(time_idx)
        self.wheel_load = {r: local(v) for r, v in wheel_load.items()}
        self.caster_load = {r: local(v) for r, v in caster_load.items()}
        self.linvel = {r: local(v) for r, v in linvel.items()}
        self.angvel = {r: local(v) for r, v in angvel.items()}
        #: slip is measured at the contact point, the rolling radius below the axle
        #: (models/README.md, "Rolling radius"), not at the geometric radius
        self.radius = (robot or default_robot()).rolling_radius_m


#: Rows of a robot's accumulators (one column per simulation).
_ACC = ("unloaded", "caster_steps", "peak_wheel", "peak_caster", "peak_slip", "work",
        "work_min", "peak_inject")  # fmt: skip


def _reduce(H, M, time_idx, wl, cl, lv, av, loaded_min, over, r, dt, acc, series):
    """One robot's figures over the buffered records H (k, S, ncols) with mask M (k, S), in
    numpy's vectorised form (the Python lane; the compiled lane runs
    :func:`pe_mujoco.engines.mujoco.episode.compiled.monitor_reduce`, the same bits: tested).
    ``wl``/``cl`` (n, 2), ``lv`` (n, 2, 3), ``av`` (n, 2, 2): the robot's columns in H, n
    samples per record (the history is a ring buffer: their order is by ``time_idx``);
    ``loaded_min``: the unloaded threshold (N); ``over``: the loaded-caster threshold (N);
    ``r``: the rolling radius (m); ``dt``: the physics step (s); ``acc``: the accumulators
    (rows _ACC, one column per simulation), updated; ``series`` (3, k) or (3, 0):
    simulation 0's per record smallest wheel load, largest caster load, largest slip."""
    unl, cst, pw, pc, ps, work, work_min, inj = acc
    Mf = M[..., None]  # (k, S, 1)
    Fw = H[..., wl]  # (k, S, n, 2)
    Fc = H[..., cl]
    v = H[..., lv]  # (k, S, n, 2, 3)
    w = H[..., av]
    loaded = Fw >= loaded_min  # (k, S, n, 2)
    unl += ((~loaded.all(axis=-1)) & Mf).sum(axis=(0, 2))
    cst += ((Fc > over).any(axis=-1) & Mf).sum(axis=(0, 2))
    pw[:] = np.maximum(pw, np.where(Mf, Fw.max(-1), 0).max((0, 2)))
    pc[:] = np.maximum(pc, np.where(Mf, Fc.max(-1), 0).max((0, 2)))
    # the contact point: the rolling radius below the axle
    sx, sy = v[..., 0] - r * w[..., 1], v[..., 1] + r * w[..., 0]
    slip = np.where(loaded & Mf[..., None], np.hypot(sx, sy), 0.0)
    if series.shape[1]:
        series[0] = Fw[:, 0].min(axis=(1, 2))
        series[1] = Fc[:, 0].max(axis=(1, 2))
        series[2] = slip[:, 0].max(axis=(1, 2))
    ps[:] = np.maximum(ps, slip.max(axis=(0, 2, 3)))
    # normal contact power, in time order, then the largest rise of its integral: one
    # left-to-right running sum from the work so far (the same bits however the control
    # steps are chunked: the buffer's length depends on the batch size)
    order = np.argsort(H[..., time_idx], axis=-1, kind="stable")  # (k, S, n)
    P = np.take_along_axis(np.where(Mf, (Fw * v[..., 2]).sum(-1), 0.0), order, axis=-1)
    steps = P.transpose(1, 0, 2).reshape(M.shape[1], -1) * dt
    Wk = np.cumsum(np.concatenate([work[:, None], steps], axis=1), axis=1)[:, 1:]
    wmin = np.minimum(np.minimum.accumulate(Wk, axis=1), work_min[:, None])
    inj[:] = np.maximum(inj, (Wk - wmin).max(axis=1))
    work[:] = Wk[:, -1]
    work_min[:] = wmin[:, -1]


def _reducer():
    """The monitor's reduction of the lane this process runs (episode.lane.active): the
    compiled one where the lane is forced on or the compiled module is loaded (its fixed cost
    paid), else numpy's (the same bits)."""
    if lane.active():
        from pe_mujoco.engines.mujoco.episode import compiled

        return compiled.monitor_reduce
    return _reduce


@functools.lru_cache(maxsize=256)
def _derived(mu: float, torque_limit_nm: float, geometry: tuple) -> Envelope:
    """:meth:`Envelope.derive` at friction ``mu`` and motor torque ``torque_limit_nm`` (N m)
    for the robot geometry ``geometry`` (sorted items of :func:`robot_geometry`'s dict), once
    per process for each (the serial kernel derives a monitor per episode; an Envelope is
    frozen, so monitors share it)."""
    return Envelope.derive(mu, torque_limit_nm, **dict(geometry))


def _direct_columns(L: _Layout) -> tuple:
    """:meth:`PlausibilityMonitor.direct_reduction`'s read-only arrays of a layout, built
    once and kept on it: the sample times', wheel loads', caster loads', wheel linear and
    angular velocities' columns in ``MjData.history``, every robot's stacked, and each
    robot's [unloaded threshold N, loaded-caster threshold N]. Shared by every monitor of
    the layout (the compiled step only reads them; writable, so that numba compiles one
    signature)."""
    got = getattr(L, "_direct", None)
    if got is None:
        cols = np.asarray(L.cols, dtype=np.intp)

        def stack(a):
            return np.ascontiguousarray([cols[a[role]] for role in L.names], dtype=np.intp)

        thresholds = [
            (UNLOADED_LOAD_FRACTION * L.static_load[r],
             L.caster_static[r] + CASTER_LOADED_FRACTION * L.weight[r])
            for r in L.names
        ]  # fmt: skip
        got = L._direct = (
            np.ascontiguousarray(cols[L.time_idx], dtype=np.intp),
            stack(L.wheel_load), stack(L.caster_load), stack(L.linvel), stack(L.angvel),
            np.array(thresholds, dtype=float),
        )  # fmt: skip
    return got


def no_reduction() -> tuple:
    """:meth:`PlausibilityMonitor.direct_reduction`'s arrays for no robot (the same types
    and dimensions, empty): what the serial kernel's compiled step gets where no monitor
    listens (a bench that replaces the hook), so that it reduces nothing."""
    return (
        np.zeros(1, np.intp),
        *(np.zeros((0, 1, 2, *e), np.intp) for e in ((), (), (3,), (2,))),
        np.zeros(2), np.zeros((0, 2)), np.zeros((0, len(_ACC), 1)), np.zeros((0, 3, 1)),
        np.zeros(1, np.int64), np.zeros((2, 1)),
    )  # fmt: skip


def scene_parts(sp) -> tuple:
    """What a :class:`PlausibilityMonitor` derives from the compiled scene alone (the sensor
    layout and the robot's geometry), computed once per
    :class:`pe_mujoco.engines.mujoco.physics.ScenePhysics` and kept on it: the serial kernel
    builds a monitor per episode on a reused scene."""
    parts = getattr(sp, "_plausibility_parts", None)
    if parts is None:
        parts = sp._plausibility_parts = (
            _Layout(sp.model, sp.robot_spec),
            robot_geometry(sp.model, sp.robot_spec),
        )
    return parts


class PlausibilityMonitor:
    """Accumulates the contact figures of ``nsim`` simulations of one compiled scene.

    Args:
        model: the compiled scene (its plausibility sensors must have a history of
            ``nsample`` = physics steps per control step).
        nsim: simulations recorded together (1 for the serial loop, the batch size for
            :mod:`pe_mujoco.engines.mujoco.batch`).
        chunk: at most this many control steps buffered between reductions; fewer when
            ``nsim`` is large, so that the buffer stays within :data:`BUFFER_BYTES`.
        mu: (nsim,) largest ground friction of each simulation (the batch gives each its
            own); default :func:`ground_friction` of ``model``. Sets each simulation's
            derived envelope (:func:`envelope_of`, at :func:`envelope_friction`).
        robot: the scene's robot (pe_mujoco.spec.robots; its rolling radius), default the
            default robot.
        torque_limit_nm: (nsim,) motor torque limit of each simulation (N m); default
            :func:`torque_limit` of ``model``.
        parts: :func:`scene_parts` of the ScenePhysics of ``model`` and ``robot`` (else
            derived here).

    One simulation's buffer holds whole history rows (a contiguous copy per record; the
    columns read are taken at the reduction), a batch's only the columns read; a caller that
    reduces each record itself (:meth:`direct_reduction`, the serial kernel's compiled step)
    uses no buffer.

    Call :meth:`record` after every ``mj_step(m, d, nsub)`` with ``MjData.history`` (shape
    (nhistory,)) or the batch's bound history ((nsim, nhistory)), then :meth:`results`.
    """

    def __init__(
        self, model: mujoco.MjModel, nsim: int = 1, chunk: int = CHUNK, series: bool = False,
        mu=None, robot: RobotSpec | None = None, torque_limit_nm=None, parts=None,
    ) -> None:  # fmt: skip
        if parts is None:
            parts = (_Layout(model, robot), robot_geometry(model, robot))
        self.layout, geometry = parts
        self.geometry = geometry
        # per record (control interval) series of simulation 0, for recordings: {name: list
        # of float arrays, one per flush}, or handed to series_sink(name, values) when set
        self.series = {name: [] for name in series_names(self.layout.names)} if series else None
        self.series_sink = None
        self.dt = float(model.opt.timestep)
        self.nsim = int(nsim)
        mus = np.broadcast_to(ground_friction(model) if mu is None else mu, (self.nsim,))
        taus = np.broadcast_to(
            torque_limit(model) if torque_limit_nm is None else torque_limit_nm, (self.nsim,)
        )
        geo = tuple(sorted(geometry.items()))
        self.envelopes = [
            _derived(envelope_friction(u), float(t), geo) for u, t in zip(mus, taus, strict=True)
        ]
        # one simulation: whole history rows (a memcpy each record; columns at the reduction)
        self._raw = self.nsim == 1
        ncols = int(model.nhistory) if self._raw else len(self.layout.cols)
        chunk = max(1, min(int(chunk), BUFFER_BYTES // (8 * self.nsim * ncols)))
        # the buffer of records, allocated at the first record (a direct reduction, the
        # serial kernel's compiled step, never uses it: ~0.6 MB an episode not zeroed)
        self._chunk, self._ncols = chunk, ncols
        self._buf = self._mask = None
        self._j = 0
        self._gather = None  # the compiled lane's record of a batch (episode.lane)
        self._cols = np.ascontiguousarray(self.layout.cols, dtype=np.intp)
        if not self._raw and lane.active():
            from pe_mujoco.engines.mujoco.episode import compiled

            self._gather = compiled.monitor_gather
        self._steps = np.zeros(self.nsim)
        # per robot, the accumulators (rows _ACC) of every simulation, updated by _reduce
        # (views of one array: the serial kernel's compiled step updates them all in place)
        self._acc_all = np.zeros((len(self.layout.names), len(_ACC), self.nsim))
        self._acc_rows = dict(zip(self.layout.names, self._acc_all, strict=True))
        self._acc = {role: dict(zip(_ACC, rows, strict=True))  # views of the rows
                     for role, rows in self._acc_rows.items()}  # fmt: skip

    @property
    def buffer_shape(self) -> tuple[int, int, int]:
        """(control steps, simulations, columns) of the buffer of records (8-byte floats;
        allocated at the first :meth:`record`)."""
        return (self._chunk, self.nsim, self._ncols)

    def _put_series(self, name: str, values: np.ndarray) -> None:
        self.series[name].append(values)

    def series_values(self, name: str) -> np.ndarray:
        """The series ``name`` recorded so far (not those handed to ``series_sink``)."""
        self._flush()
        parts = self.series[name]
        return np.concatenate(parts) if parts else np.zeros(0)

    def record(self, history, active=None) -> None:
        """Buffer one control step's sensor history (``active``: (nsim,) bool mask of the
        simulations that were stepped; default all)."""
        j = self._j
        if self._buf is None:
            self._buf = np.zeros((self._chunk, self.nsim, self._ncols))
            self._mask = np.zeros((self._chunk, self.nsim), dtype=bool)
        if self._gather is not None and active is not None:  # the compiled lane's copy
            self._gather(self._buf, self._mask, j, history, self._cols, active)
        else:
            if self._raw:
                self._buf[j] = history
            else:
                self._buf[j] = history[..., self.layout.cols]  # the used columns only
            self._mask[j] = True if active is None else active
        self._j = j + 1
        if self._j == self._buf.shape[0]:
            self._flush()

    def direct_reduction(self, capacity: int | None = None) -> tuple:
        """The arrays with which a caller reduces each control step's record itself, at
        once, where it is (the serial kernel's compiled step: one simulation, always
        stepped; pe_mujoco.engines.mujoco.episode.compiled.serial_step calls the compiled
        reduction, :func:`pe_mujoco.engines.mujoco.episode.compiled.reduce_into`, for every
        robot on ``MjData.history`` with k = 1), then :meth:`reduced`. Returns (MT, MWL, MCL, MLV,
        MAV, floats, MTH, MACC, MSER, order, scratch): the sample times', wheel loads',
        caster loads', wheel linear and angular velocities' columns in ``MjData.history``
        (every robot's stacked: (n,), (R, n, 2), (R, n, 2), (R, n, 2, 3), (R, n, 2, 2)),
        [rolling radius m, physics step s], each robot's [unloaded threshold N, loaded-caster
        threshold N] (R, 2), the accumulators (R, rows, 1: this monitor's own, updated in
        place), the per-record series (R, 3, ``capacity`` records, default the buffer's
        control steps: smallest wheel load, largest caster load,
        largest slip) and the reduction's scratch ((n,) int64, (2, n)). No buffer of records:
        the history is read where MuJoCo wrote it."""
        if self.nsim != 1:
            raise ValueError("a direct reduction is a one-simulation monitor's")
        L = self.layout
        self._ser = np.zeros((len(L.names), 3, self._chunk if capacity is None else capacity))
        n = L.n
        MT, MWL, MCL, MLV, MAV, MTH = _direct_columns(L)
        return (
            MT, MWL, MCL, MLV, MAV, np.array([L.radius, self.dt]), MTH, self._acc_all,
            self._ser, np.zeros(n, np.int64), np.zeros((2, n)),
        )  # fmt: skip

    def reduced(self, n: int) -> None:
        """``n`` records were reduced through :meth:`direct_reduction`'s arrays since the
        last call (its series full, or the run's end): count them, hand over their series."""
        if n == 0:
            return
        self._steps += float(n * self.layout.n)
        if self.series is not None:
            put = self.series_sink or self._put_series
            for q, role in enumerate(self.layout.names):
                for c, key in enumerate(_SERIES_KEYS):
                    put(f"{role}_{key}", self._ser[q, c, :n].copy())

    def _flush(self) -> None:
        k = self._j
        if k == 0:
            return
        H, M = self._buf[:k], self._mask[:k]  # (k, S, nh), (k, S)
        if self._raw:
            H = H[..., self.layout.cols]
        L = self.layout
        n = L.n
        self._steps += (M.sum(axis=0) * n).astype(float)
        out = np.empty((3, k if self.series is not None else 0))
        reduce = _reducer()
        for role in L.names:
            static = L.static_load[role]
            over = L.caster_static[role] + CASTER_LOADED_FRACTION * L.weight[role]
            reduce(H, M, L.time_idx, L.wheel_load[role], L.caster_load[role], L.linvel[role],
                    L.angvel[role], UNLOADED_LOAD_FRACTION * static, over, L.radius, self.dt,
                    self._acc_rows[role], out)  # fmt: skip
            if self.series is not None:
                put = self.series_sink or self._put_series
                for c, key in enumerate(_SERIES_KEYS):
                    put(f"{role}_{key}", out[c].copy())
        self._j = 0

    def allow_collision(self, i: int, moment_n_m: float) -> None:
        """Simulation ``i``'s chassis took a teammate's push of moment ``moment_n_m`` (N m,
        :func:`collision_moment`): its envelope gets the collision allowance
        (:meth:`Envelope.with_collision`). Call before :meth:`results`."""
        if moment_n_m > 0:
            g = self.geometry
            self.envelopes[i] = self.envelopes[i].with_collision(
                moment_n_m, g["weight_n"], g["track_m"]
            )

    def results(self) -> list[dict]:
        """One dict of figures per simulation (keys :data:`KEYS`); ``implausible`` lists the
        figures outside the simulation's derived envelope ("" when plausible)."""
        self._flush()
        L = self.layout
        out = []
        for i in range(self.nsim):
            steps = max(1.0, self._steps[i])
            res = {}
            for role in L.names:
                a = self._acc[role]
                res[f"{role}_unloaded_fraction"] = float(a["unloaded"][i] / steps)
                res[f"{role}_peak_wheel_load_ratio"] = float(
                    a["peak_wheel"][i] / L.static_load[role]
                )
                res[f"{role}_peak_caster_load_n"] = float(a["peak_caster"][i])
                res[f"{role}_peak_caster_load_fraction"] = float(
                    a["peak_caster"][i] / L.weight[role]
                )
                res[f"{role}_caster_contact_fraction"] = float(a["caster_steps"][i] / steps)
                res[f"{role}_peak_contact_slip_m_s"] = float(a["peak_slip"][i])
                res[f"{role}_contact_energy_injected_j"] = float(a["peak_inject"][i])
            for f in FIGURES:
                res[f] = max(res[f"{role}_{f}"] for role in L.names)
            bad = verdict(res, self.envelopes[i]) if self._steps[i] > 0 else []
            res["plausible"] = not bad
            res["implausible"] = "; ".join(bad)
            out.append({k: res[k] for k in keys_of(L.names)})
        return out


def replay_contacts(episode, traj) -> dict:
    """Figures of ``traj`` from data.contact / mj_contactForce, one physics step at a time.

    The independent check of :class:`PlausibilityMonitor`: ``episode`` is the
    :class:`pe_mujoco.engines.mujoco.serial.Episode` that produced ``traj``. Replays the run from
    ``episode.reset()`` with the logged wheel set points held over each
    control step (the same physics, deterministic), reading every contact after each step.
    """
    sp = episode.sp
    m, d = sp.model, sp.data
    names = tuple(sp.robots)
    episode.reset()
    nsub = episode.nsub
    g = float(np.linalg.norm(m.opt.gravity))
    f6 = np.zeros(6)
    vel = np.zeros(6)
    wheel_geoms = {}
    caster_geoms = {}
    for role in names:
        r = sp.robots[role]
        for j, gid in enumerate(r.wheel_geoms):
            wheel_geoms[int(gid)] = (role, j)
        for j, gid in enumerate(r.caster_geoms):
            caster_geoms[int(gid)] = (role, j)
    radius = sp.robot_spec.rolling_radius_m  # the contact point, as the monitor's
    mass = {role: float(m.body_subtreemass[sp.robots[role].frame_body]) for role in names}
    caster_static = {role: caster_static_load(m, role) for role in names}
    static_load = {r: 0.5 * (mass[r] * g - 2.0 * caster_static[r]) for r in names}
    acc = {
        role: {"unl": 0, "cst": 0, "pw": 0.0, "pc": 0.0, "slip": 0.0, "W": 0.0, "Wmin": 0.0,
               "inj": 0.0}
        for role in names
    }  # fmt: skip
    steps = 0
    ctrl_log = {role: traj.extra[f"{role}_wheel_cmd_rad_s"] for role in names}
    tyre = TyreHook()  # the friction rows as the kernel set them (pe_mujoco.engines.mujoco.tyre)
    tyre.attach(sp, episode.config.tyre_saturation_slip_m_s)
    for k in range(len(traj.t) - 1):
        for role in names:
            d.ctrl[sp.robots[role].ctrl_slice] = ctrl_log[role][k]
        tyre.control_step(k, sp)
        for _ in range(nsub):
            mujoco.mj_step(m, d)
            mujoco.mj_rnePostConstraint(m, d)
            steps += 1
            fn = {role: np.zeros(2) for role in names}
            fc = {role: np.zeros(2) for role in names}
            power = {role: 0.0 for role in names}
            slip = {role: 0.0 for role in names}
            for i in range(d.ncon):
                con = d.contact[i]
                for gid in (int(con.geom1), int(con.geom2)):
                    if gid in wheel_geoms or gid in caster_geoms:
                        mujoco.mj_contactForce(m, d, i, f6)
                        normal = abs(f6[0])
                        if gid in wheel_geoms:
                            role, j = wheel_geoms[gid]
                            fn[role][j] += normal
                            body = int(m.geom_bodyid[gid])
                            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
                            w, v = vel[:3], vel[3:]
                            s = v + np.cross(w, [0.0, 0.0, -radius])
                            power[role] += normal * v[2]
                            slip[role] = max(slip[role], math.hypot(s[0], s[1]))
                        else:
                            role, j = caster_geoms[gid]
                            fc[role][j] += normal
            for role in names:
                a = acc[role]
                static = static_load[role]
                loaded = fn[role] >= UNLOADED_LOAD_FRACTION * static
                a["unl"] += int(not loaded.all())
                over = caster_static[role] + CASTER_LOADED_FRACTION * mass[role] * g
                a["cst"] += int((fc[role] > over).any())
                a["pw"] = max(a["pw"], float(fn[role].max()))
                a["pc"] = max(a["pc"], float(fc[role].max()))
                if loaded.any():
                    a["slip"] = max(a["slip"], slip[role])
                a["W"] += power[role] * m.opt.timestep
                a["Wmin"] = min(a["Wmin"], a["W"])
                a["inj"] = max(a["inj"], a["W"] - a["Wmin"])
    out = {}
    for role in names:
        a = acc[role]
        static = static_load[role]
        out[f"{role}_unloaded_fraction"] = a["unl"] / max(1, steps)
        out[f"{role}_peak_wheel_load_ratio"] = a["pw"] / static
        out[f"{role}_peak_caster_load_n"] = a["pc"]
        out[f"{role}_peak_caster_load_fraction"] = a["pc"] / (mass[role] * g)
        out[f"{role}_caster_contact_fraction"] = a["cst"] / max(1, steps)
        out[f"{role}_peak_contact_slip_m_s"] = a["slip"]
        out[f"{role}_contact_energy_injected_j"] = a["inj"]
    for f in FIGURES:
        out[f] = max(out[f"{r}_{f}"] for r in names)
    tyre.finish(0)  # the model's own rows again
    return out


def drive_straight(sp, v: float, seconds: float, role: str = C.PURSUER):
    """Hold both wheels of ``role`` at the rolling speed of ``v`` (m/s) for ``seconds`` (s)
    on a prepared :class:`~pe_mujoco.engines.mujoco.physics.ScenePhysics`; per physics step, the
    driven
    wheels' normal loads (N, one column per wheel) and the largest |wheel torque| (N m).
    The probe of the patch and start-state checks (tests, ``experiments/plausibility_table``)."""
    w = v / sp.robot_spec.rolling_radius_m
    loads, tau = [], []
    for _ in range(int(seconds / sp.timestep)):
        sp.set_wheel_command(role, w, w)
        sp.step()
        loads.append([sp.data.sensor(C.scoped(role, n)).data[0] for n in C.WHEEL_LOAD_SENSORS])
        tau.append(np.abs(sp.wheel_torque_nm(role)).max())
    return np.array(loads), np.array(tau)
