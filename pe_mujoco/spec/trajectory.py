"""A run's sampled trajectory, common to the kinematic reference and the MuJoCo model.

All arrays share the time axis ``t`` (s). Poses are (x m, y m, theta rad) with theta a
continuous (unwrapped) heading; (rho, delta, gamma) are the relative polar errors of eq. (2)
as continuous representatives. ``cmd_*`` are the unicycle commands (v m/s, omega rad/s) each
robot was given. ``extra`` holds model-specific series (for MuJoCo: wheel speeds, torques,
saturation flags, lateral slip), each with leading dimension len(t).

A team run (N > 1 pursuers, issue 21) keeps the same fields: the series are pursuer 1's pair
(index 0), ``captured``/``capture_time``/``status`` are the team's (capture by any pursuer),
and ``extra`` adds the team's series, stacked over the pursuers on axis 1 (:data:`TEAM_SERIES`):
``team_pursuer_pose`` (T, N, 3), ``team_rho``/``team_delta``/``team_gamma``/
``team_reorientation_error`` (T, N), ``team_cmd_pursuer`` (T, N, 2) and ``team_target`` (T,)
(the pursuer the evader reacts to, -1 under the weighted rule); model-specific series of
pursuer i >= 1 are the one-on-one keys with ``pursuer`` spelt ``pursuer{i+1}``
(``pursuer2_forward_speed_m_s``). ``meta`` holds ``n_pursuers``, ``captured_by`` (0-based
index or None) and ``teammate_contacts`` (MuJoCo: a list of {t, pair, impulse_n_s}).
:meth:`Trajectory.pair` gives pursuer i's one-on-one view, which every verdict reads.
"""

from __future__ import annotations

import dataclasses
import json
import mmap
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pe_mujoco.spec.files import atomic_output

#: The per-sample series of a Trajectory (besides ``extra``), as saved in the .npz.
_SERIES = ("t", "pursuer_pose", "evader_pose", "rho", "delta", "gamma", "cmd_pursuer",
           "cmd_evader", "reorientation_error")  # fmt: skip


#: The team series in ``extra`` of an N-pursuer run, keyed by the one-on-one series they stack.
TEAM_SERIES = {"team_pursuer_pose": "pursuer_pose", "team_rho": "rho", "team_delta": "delta",
               "team_gamma": "gamma", "team_cmd_pursuer": "cmd_pursuer",
               "team_reorientation_error": "reorientation_error"}  # fmt: skip


def pursuer_key(name: str, i: int) -> str:
    """The ``extra`` key of pursuer i's (0-based) copy of a one-on-one series ``name``
    (``pursuer_forward_speed_m_s`` -> ``pursuer3_forward_speed_m_s`` for i = 2; i = 0 keeps it)."""
    return name if i == 0 else name.replace("pursuer", f"pursuer{i + 1}", 1)


@dataclass
class Trajectory:
    t: np.ndarray
    pursuer_pose: np.ndarray  # (N, 3)
    evader_pose: np.ndarray  # (N, 3)
    rho: np.ndarray
    delta: np.ndarray
    gamma: np.ndarray
    cmd_pursuer: np.ndarray  # (N, 2) v m/s, omega rad/s
    cmd_evader: np.ndarray  # (N, 2)
    #: Reorientation error of the agent's law: gamma_tilde (pursuit) or delta_tilde (evasion).
    reorientation_error: np.ndarray
    role: str  # "pursuit" or "evasion"
    captured: bool = False
    capture_time: float | None = None  # s
    safety_violated: bool = False
    breach_time: float | None = None  # s, first time rho <= rho_min
    status: str = "time_limit"  # "captured", "safety_breach", "time_limit", "contact", ...
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    #: The kinematic reference's dense output: ``dense(times)`` gives the series above (and
    #: its extra series) at any times in [0, end] (s), between the samples too; None where
    #: the model has only its samples (MuJoCo, a loaded file). Not saved.
    dense: Callable[[np.ndarray], dict[str, np.ndarray]] | None = field(
        default=None, repr=False, compare=False
    )

    @property
    def n_pursuers(self) -> int:
        """Number of pursuers N of the run (1: one-on-one)."""
        return int(self.meta.get("n_pursuers", 1))

    def pair(self, i: int) -> Trajectory:
        """Pursuer i's (0-based) one-on-one view of a team run: its pose, errors and command
        against the evader's, its own model-specific series, ``captured`` only if it made the
        capture (status "teammate_capture" when another pursuer did). Itself for N = 1."""
        n = self.n_pursuers
        if n == 1:
            return self
        if not 0 <= i < n:
            raise IndexError(f"pursuer {i}: this run has {n}")
        x = self.extra
        series = {one: np.asarray(x[team][:, i]) for team, one in TEAM_SERIES.items()}
        own = f"pursuer{i + 1}_"
        extra = {}
        for k, v in x.items():
            if k.startswith("team_"):
                continue
            if i > 0 and k.startswith(own):
                extra["pursuer_" + k[len(own) :]] = v
            elif not (k.startswith("pursuer") and k[len("pursuer")].isdigit()) and not (
                i > 0 and k.startswith("pursuer_")
            ):
                extra[k] = v
        by = self.meta.get("captured_by")
        mine = self.captured and by == i
        status = self.status if (mine or not self.captured) else "teammate_capture"
        if self.safety_violated and self.meta.get("breached_by") != i:
            status = "teammate_breach"
        meta = {k: v for k, v in self.meta.items() if k not in ("n_pursuers",)}
        meta["pair"], meta["team_size"] = i, n
        dense = None
        if self.dense is not None:
            team_dense = self.dense

            def dense(times):
                d = team_dense(times)
                out = {k: v for k, v in d.items() if not k.startswith(("team_", "pursuer"))}
                out.update({one: d[team][:, i] for team, one in TEAM_SERIES.items() if team in d})
                for k, v in d.items():
                    if k.startswith(own if i > 0 else "pursuer_"):
                        out["pursuer_" + k[len(own if i > 0 else "pursuer_") :]] = v
                return out

        breached = self.safety_violated and self.meta.get("breached_by") == i
        return dataclasses.replace(
            self, **series, captured=mine, capture_time=self.capture_time if mine else None,
            safety_violated=breached, breach_time=self.breach_time if breached else None,
            status=status, extra=extra, meta=meta, dense=dense,
        )  # fmt: skip

    @property
    def phi(self) -> np.ndarray:
        """Evasion error phi = gamma - pi (rad)."""
        return self.gamma - np.pi

    def save(self, path: str | Path) -> Path:
        """Write an .npz with every array; scalars and meta as JSON in key ``info``; written
        atomically (:func:`pe_mujoco.spec.files.atomic_output`)."""
        path = Path(path)
        arrays = {k: getattr(self, k) for k in _SERIES}
        arrays.update({f"extra__{k}": v for k, v in self.extra.items()})
        info = {
            "role": self.role,
            "captured": self.captured,
            "capture_time": self.capture_time,
            "safety_violated": self.safety_violated,
            "breach_time": self.breach_time,
            "status": self.status,
            "meta": self.meta,
        }
        arrays = {"info": np.array(json.dumps(info)), **arrays}
        # all or nothing (a temporary beside it, fsynced, renamed): a full disk or a kill
        # while writing leaves no truncated zip
        with atomic_output(path) as tmp:
            if not any(isinstance(a, np.memmap) for a in arrays.values()):
                np.savez_compressed(tmp, **arrays)
            else:
                # a long run's series memory-mapped from its streamed logs
                # (pe_mujoco.engines.mujoco.serial.LogSpill): the same .npz (deflated .npy
                # members), read from the files in blocks
                with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
                    for name, a in arrays.items():
                        with zf.open(f"{name}.npy", "w", force_zip64=True) as f:
                            _write_npy(f, a)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        with np.load(path, allow_pickle=False) as z:
            info = json.loads(str(z["info"]))
            kw = {k: z[k] for k in z.files if k != "info" and not k.startswith("extra__")}
            extra = {k[len("extra__") :]: z[k] for k in z.files if k.startswith("extra__")}
        return cls(**kw, extra=extra, **info)

    def decimated(self, max_samples: int) -> Trajectory:
        """This trajectory with at most ``max_samples`` samples (every s-th one and the last;
        itself when it is that short), for figures and recordings of long runs."""
        n = len(self.t)
        if n <= max_samples:
            return self
        stride = -(-n // max(1, max_samples - 1))
        ix = np.unique(np.append(np.arange(0, n, stride), n - 1))
        pick = {k: np.asarray(getattr(self, k)[ix]) for k in _SERIES}
        extra = {k: np.asarray(v[ix]) for k, v in self.extra.items()}
        meta = {**self.meta, "decimated_stride": int(stride)}
        return dataclasses.replace(self, **pick, extra=extra, meta=meta)

    def at(self, times: np.ndarray, name: str) -> np.ndarray:
        """Linear interpolation of a series (``pursuer_pose``, ``rho``, ...) at ``times`` (s)."""
        y = getattr(self, name) if hasattr(self, name) else self.extra[name]
        y = np.asarray(y, dtype=float)
        if y.ndim == 1:
            return np.interp(times, self.t, y)
        return np.stack([np.interp(times, self.t, y[:, j]) for j in range(y.shape[1])], axis=1)


#: Bytes of a memory-mapped series read at a time when saving (pe_mujoco.spec.trajectory.save).
_SAVE_BLOCK = 2**20


def _write_npy(f, a: np.ndarray) -> None:
    """``a`` as an .npy stream into the open file ``f``; a memory map (C order, from its
    file) is read a block at a time with ``np.fromfile``, so neither the process's memory
    nor its mapped pages grow with the series."""
    direct = isinstance(a, np.memmap) and isinstance(a.base, mmap.mmap)  # not a view of one
    if not (direct and a.filename and a.flags.c_contiguous):
        np.lib.format.write_array(f, np.asanyarray(a), allow_pickle=False)
        return
    np.lib.format.write_array_header_1_0(f, np.lib.format.header_data_from_array_1_0(a))
    row = a.dtype.itemsize * (int(np.prod(a.shape[1:])) if a.ndim > 1 else 1)
    rows = max(1, _SAVE_BLOCK // max(1, row))
    for i in range(0, len(a), rows):
        m = min(rows, len(a) - i)
        block = np.fromfile(a.filename, dtype=a.dtype, count=m * row // a.dtype.itemsize,
                            offset=a.offset + i * row)  # fmt: skip
        f.write(memoryview(block))
