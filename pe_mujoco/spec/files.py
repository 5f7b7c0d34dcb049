"""Output paths checked before anything is computed (one line, exit 2 on a mistake)."""

from __future__ import annotations

import os
from pathlib import Path

from pe_mujoco.spec.errors import UserError


def writable_dir(path: str | Path, what: str = "--out") -> Path:
    """``path`` as a folder this process can write into (created with its parents), or a
    one-line :class:`UserError` naming the path and the reason."""
    p = Path(path)
    try:
        if p.exists() and not p.is_dir():
            raise UserError(f"{what} {str(p)!r} is a file: allowed a folder")
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        reason = e.strerror or type(e).__name__
        raise UserError(
            f"{what} {str(p)!r}: cannot create the folder ({reason}): allowed a writable folder"
        ) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise UserError(f"{what} {str(p)!r} is not writable: allowed a writable folder")
    return p
