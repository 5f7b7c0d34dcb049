"""A run's sampled trajectory, common to the kinematic reference and the MuJoCo model.

All arrays share the time axis ``t`` (s). Poses are (x m, y m, theta rad) with theta a
continuous (unwrapped) heading; (rho, delta, gamma) are the relative polar errors of eq. (2)
as continuous representatives. ``cmd_*`` are the unicycle commands (v m/s, omega rad/s) each
robot was given. ``extra`` holds model-specific series (for MuJoCo: wheel speeds, torques,
saturation flags, lateral slip), each with leading dimension len(t).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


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

    @property
    def phi(self) -> np.ndarray:
        """Evasion error phi = gamma - pi (rad)."""
        return self.gamma - np.pi

    def save(self, path: str | Path) -> Path:
        """Write an .npz with every array; scalars and meta as JSON in key ``info``."""
        path = Path(path)
        arrays = {
            k: getattr(self, k)
            for k in (
                "t",
                "pursuer_pose",
                "evader_pose",
                "rho",
                "delta",
                "gamma",
                "cmd_pursuer",
                "cmd_evader",
                "reorientation_error",
            )
        }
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
        np.savez_compressed(path, info=np.array(json.dumps(info)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        with np.load(path, allow_pickle=False) as z:
            info = json.loads(str(z["info"]))
            kw = {k: z[k] for k in z.files if k != "info" and not k.startswith("extra__")}
            extra = {k[len("extra__") :]: z[k] for k in z.files if k.startswith("extra__")}
        return cls(**kw, extra=extra, **info)

    def at(self, times: np.ndarray, name: str) -> np.ndarray:
        """Linear interpolation of a series (``pursuer_pose``, ``rho``, ...) at ``times`` (s)."""
        y = getattr(self, name) if hasattr(self, name) else self.extra[name]
        y = np.asarray(y, dtype=float)
        if y.ndim == 1:
            return np.interp(times, self.t, y)
        return np.stack([np.interp(times, self.t, y[:, j]) for j in range(y.shape[1])], axis=1)
