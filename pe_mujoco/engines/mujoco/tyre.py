"""A tyre whose friction demand saturates with slip speed (models/README.md, "Tyre").

MuJoCo's soft friction rows ask, for a wheel-ground contact sliding at contact-point slip
speed s, for a reference acceleration of -B_f s, with B_f = 2 / (dmax tc) the rows' damping
(tc the pair's ``solreffriction`` time constant). Through the elliptic cone a saturated
contact turns that demand into a separating acceleration of about mu B_f s: a wheel that
slid at 4.5 m/s on a mu 0.02 patch and meets the mu 1 floor is thrown up its suspension
(peak load 21x static). A tyre's friction force saturates with slip speed instead; here the
demand does: at every control sample each wheel's pairs get

    tc(s) = tc0 max(1, s / s_sat),  so  B_f(s) s = B_f0 min(s, s_sat)

(:func:`friction_timeconst`), tc0 the pair's own time constant (4 ms), s_sat the run's
``MujocoConfig.tyre_saturation_slip_m_s`` (default 0.1 m/s,
:data:`pe_mujoco.spec.constants.TYRE_SATURATION_SLIP_M_S`; 0: off). Below s_sat (every
nominal run: the soft friction's creep is 4-7 mm/s) the contact is the model's, unchanged.
Above it the demand stays at B_f0 s_sat = 53 m/s^2, still above what the cone transmits
to a sliding wheel (mu N / m_eff, models/README.md "Tyre"), so a sliding wheel keeps the
full Coulomb force mu N, without the separating kick.

The slip is the contact-point slip v + omega x (0, 0, -r) (r the rolling radius) of the
wheel bodies' world-frame velocity sensors, as the plausibility monitor reads it, from the
last physics step of the hold. The time constant is set per control sample (10 ms): at the
patch edge the slip decays over tenths of a second, so the hold's lag is small.

Both kernels run it as a hook (pe_mujoco.engines.mujoco.episode.hooks), the one hook that
acts on the model: :class:`TyreHook` (serial: ``MjModel.pair_solreffriction``) and
:class:`BatchTyreHook` (batched: the per-simulation copy, ``Batch.expand``). Units SI.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from pe_mujoco.engines.mujoco.episode.hooks import BatchHook, EpisodeHook
from pe_mujoco.engines.mujoco.physics import scene_robot_names
from pe_mujoco.spec import constants as C


def friction_timeconst(tc0, slip, s_sat):
    """Friction rows' time constant (s) of a wheel sliding at contact-point slip ``slip``
    (m/s): ``tc0 max(1, slip / s_sat)``, so the rows' damping demand B_f(s) s is
    B_f0 min(s, s_sat); ``s_sat`` > 0 (m/s; ``math.inf``: off, tc0). Broadcasts."""
    return tc0 * np.maximum(1.0, slip / s_sat)


def saturation_slip(value: float) -> float:
    """``MujocoConfig.tyre_saturation_slip_m_s`` as :func:`friction_timeconst` takes it
    (0, off: infinity)."""
    return float(value) if value > 0 else math.inf


class _Layout:
    """Sensor addresses of every wheel's world-frame velocities, and the wheel-ground pairs
    of each wheel (pe_mujoco.engines.mujoco.arena.add_wheel_ground_pairs)."""

    def __init__(self, model: mujoco.MjModel, rolling_radius: float) -> None:
        lin, ang, geoms = [], [], []
        for role in scene_robot_names(model):
            for s_lin, s_ang, g in zip(
                C.WHEEL_LINVEL_SENSORS, C.WHEEL_ANGVEL_SENSORS, C.WHEEL_GEOMS, strict=True
            ):
                for name, out in ((s_lin, lin), (s_ang, ang)):
                    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, C.scoped(role, name))
                    if i < 0:
                        raise KeyError(f"no sensor {C.scoped(role, name)!r} (robot.xml)")
                    out.append(int(model.sensor_adr[i]))
                geoms.append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, C.scoped(role, g)))
        lin, ang = np.array(lin), np.array(ang)
        #: per wheel, the sensordata columns of (v_x, v_y, omega_x, omega_y), world frame
        self.cols = np.stack([lin, lin + 1, ang, ang + 1], axis=-1)
        wheel_of = {g: k for k, g in enumerate(geoms)}
        pairs = [p for p in range(model.npair) if int(model.pair_geom2[p]) in wheel_of]
        #: the wheel-ground pairs and, for each, its wheel (index into the wheels above)
        self.pairs = np.array(pairs, dtype=np.intp)
        self.wheel = np.array([wheel_of[int(model.pair_geom2[p])] for p in pairs], dtype=np.intp)
        self.radius = float(rolling_radius)

    def slip(self, sensordata: np.ndarray) -> np.ndarray:
        """Contact-point slip speed (m/s) of every wheel: ``sensordata`` (..., nsensordata)
        gives (..., nwheels)."""
        x = sensordata[..., self.cols]  # (..., nwheels, 4)
        r = self.radius
        sx, sy = x[..., 0] - r * x[..., 3], x[..., 1] + r * x[..., 2]
        return np.sqrt(sx * sx + sy * sy)


def sample_step(sd, idx, r, s_sat, hot_before, rows, flat, tc0, wheel, slips):
    """One control sample of :class:`TyreHook` (plain Python on the Python lane; the compiled lane
    runs numba's compilation of this same function, ``episode.compiled.tyre_step``): every wheel's
    contact-point slip from the sensordata ``sd`` (columns ``idx``, 4 per wheel: v_x, v_y, omega_x,
    omega_y), as _Layout.slip, operation for operation; while a wheel slides faster than ``s_sat``
    (m/s), or on the sample after, the pairs' time constants ``rows[flat]`` =
    :func:`friction_timeconst` of ``tc0`` and their wheel's slip (``wheel``). Returns whether a
    wheel slid faster than ``s_sat`` (the largest slip as Python's ``max`` finds it: a NaN is kept
    only when first). ``slips``: (number of wheels,) scratch the slips are written into (the
    caller's, allocated once: an allocation per sample cost the compiled step ~0.3 us)."""
    nw = idx.size // 4
    for q in range(nw):
        i = 4 * q
        sx = sd[idx[i]] - r * sd[idx[i + 3]]
        sy = sd[idx[i + 1]] + r * sd[idx[i + 2]]
        slips[q] = math.sqrt(sx * sx + sy * sy)
    top = slips[0]
    for q in range(1, nw):
        if slips[q] > top:
            top = slips[q]
    hot = top > s_sat
    if hot or hot_before:  # (all below s_sat since the last sample: the rows are tc0)
        for p in range(flat.size):
            x = slips[wheel[p]] / s_sat
            rows[flat[p]] = tc0[p] * (x if (x > 1.0 or x != x) else 1.0)  # np.maximum
    return hot


class TyreHook(EpisodeHook):
    """The serial kernel's tyre: at the start and every control sample, each wheel's pairs'
    friction time constant from its slip (:func:`friction_timeconst`); the model's own time
    constants are restored at the end (a Physics may be reused by the next episode)."""

    def start(self, plan, sp) -> None:
        self.attach(sp, plan.config.tyre_saturation_slip_m_s)

    def attach(self, sp, s_sat: float) -> None:
        """On a ScenePhysics ``sp`` with saturation slip ``s_sat`` (m/s; 0: off); then
        :meth:`control_step` before each hold (what :meth:`start` does for an episode)."""
        self.m, self.d = sp.model, sp.data
        L = getattr(sp, "_tyre_layout", None)  # the model's: built once per ScenePhysics
        if L is None:
            L = sp._tyre_layout = _Layout(self.m, sp.robot_spec.rolling_radius_m)
        self.L = L
        # the model's own time constants, taken at the first attach to this ScenePhysics (a
        # run that raised before finish would leave a later run raised ones)
        own = getattr(sp, "_tyre_tc0", None)
        if own is None:
            own = sp._tyre_tc0 = self.m.pair_solreffriction[L.pairs, 0].copy()
        self.tc0 = own
        self.s_sat = saturation_slip(s_sat)
        # the per-sample path on scalars (sample_step: a control sample costs ~90-150 us of
        # CPU, numpy's per-call overhead on 4 wheels would add several per cent)
        self.sd = self.d.sensordata
        self.idx = np.ascontiguousarray(L.cols.reshape(-1), dtype=np.intp)
        self.rows = self.m.pair_solreffriction.reshape(-1)  # flat view: (p, 0) is 2 p
        self.flat = np.ascontiguousarray(2 * L.pairs, dtype=np.intp)
        self.wheel = np.ascontiguousarray(L.wheel, dtype=np.intp)
        self.tc0 = np.ascontiguousarray(self.tc0, dtype=float)
        self.slips = np.empty(self.idx.size // 4)  # sample_step's scratch
        self.hot = True  # the first sample writes the rows
        self.control_step(0, sp)

    def control_step(self, k: int, sp) -> None:
        s_sat = self.s_sat
        if s_sat == math.inf:  # off: the model's own rows
            return
        self.hot = sample_step(self.sd, self.idx, self.L.radius, s_sat, self.hot, self.rows,
                           self.flat, self.tc0, self.wheel, self.slips)  # fmt: skip

    def kernel_state(self) -> tuple:
        """What the serial kernel's compiled step needs to run :meth:`control_step` itself
        (pe_mujoco.engines.mujoco.episode.compiled.serial_step, after :meth:`start`):
        (sensordata, floats [rolling radius, s_sat, hot], ints [wheels, pairs, idx, flat,
        wheel], the flat friction rows, tc0, the slips' scratch); the kernel keeps ``hot`` in
        the floats."""
        tyf = np.array([self.L.radius, self.s_sat, 1.0 if self.hot else 0.0])
        tyi = np.concatenate(([self.idx.size // 4, self.flat.size], self.idx, self.flat,
                              self.wheel)).astype(np.intp)  # fmt: skip
        return self.sd, tyf, tyi, self.rows, self.tc0, self.slips

    def finish(self, n: int) -> dict:
        self.m.pair_solreffriction[self.L.pairs, 0] = self.tc0
        return {}


class BatchTyreHook(BatchHook):
    """The batched kernel's tyre: :class:`TyreHook` on each simulation's own copy of the
    pairs' time constants (``Batch.expand("pair_solreffriction")``). ``kernel``: its
    compiled form, pe_mujoco.engines.mujoco.episode.compiled.batch_tyre_step (the batched
    kernel passes it on the compiled lane; the same bits), or None: numpy."""

    def __init__(self, kernel=None) -> None:
        self.kernel = kernel

    def start(self, plans, batch, sp) -> None:
        self.L = _Layout(sp.model, sp.robot_spec.rolling_radius_m)
        n = len(plans)
        self.s_sat = np.array([saturation_slip(p.config.tyre_saturation_slip_m_s) for p in plans])
        self.on = bool(np.isfinite(self.s_sat).any())
        self.n = n
        if not self.on:  # off everywhere: the model's own rows, nothing bound
            return
        self.tc = batch.expand("pair_solreffriction")
        self.tc0 = self.tc[:, self.L.pairs, 0].copy()  # (nsim, npairs)
        self.sensordata = batch.bind("sensordata")
        self.hot = np.ones(n, dtype=bool)  # the first sample writes the rows
        if self.kernel is not None:
            L = self.L
            self.args = (np.ascontiguousarray(L.cols.reshape(-1), dtype=np.intp), L.radius,
                         self.s_sat, self.hot, self.tc, L.pairs, self.tc0, L.wheel)  # fmt: skip
        self.control_step(0, batch, np.arange(n))

    def control_step(self, k: int, batch, ids) -> None:
        if not self.on:
            return
        if self.kernel is not None:
            self.kernel(self.sensordata, np.asarray(ids, dtype=np.int64), *self.args)
            return
        L = self.L
        s = L.slip(self.sensordata[ids])  # (len(ids), nwheels)
        hot = s.max(axis=1) > self.s_sat[ids]
        write = hot | self.hot[ids]
        self.hot[ids] = hot
        if write.any():  # (all below s_sat since the last sample: the rows are tc0)
            i = ids[write]
            tc = friction_timeconst(self.tc0[i], s[write][:, L.wheel], self.s_sat[i, None])
            self.tc[i[:, None], L.pairs[None, :], 0] = tc

    def finish(self, n_samples) -> list[dict]:
        return [{} for _ in range(self.n)]
