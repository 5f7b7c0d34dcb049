"""Output paths checked before anything is computed (one line, exit 2 on a mistake), and
files written all or nothing (write a temporary, fsync, rename)."""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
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


def fsync_dir(folder: str | Path) -> None:
    """Make a rename or a new file in ``folder`` durable (its directory entry on disk)."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Write ``path`` all or nothing: yields a temporary path beside it (same suffix, so
    ``np.savez`` keeps the name); when the block ends without an exception the temporary is
    fsynced and renamed over ``path`` (then the folder is fsynced), else it is removed. A
    crash, a SIGKILL or a full disk at any moment leaves either the old file or the new one,
    never a torn one (at worst a stray ``.*.tmp*`` file of a killed process)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    fsync_dir(path.parent)


def atomic_write(path: str | Path, data: bytes | str) -> Path:
    """``path`` replaced by ``data`` all or nothing (:func:`atomic_output`)."""
    with atomic_output(path) as tmp:
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)
    return Path(path)


def is_disk_full(e: BaseException) -> bool:
    """An ``OSError`` that means no space is left (ENOSPC, or EDQUOT: a quota)."""
    return isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT)


#: A results folder with less free space than this is refused before anything runs: a resume
#: on a disk that is still full would compute episodes only to fail writing them.
MIN_FREE_BYTES = 8 * 2**20


def check_free_space(folder: str | Path, what: str = "--out", need: int = MIN_FREE_BYTES) -> None:
    """A one-line :class:`UserError` if ``folder``'s file system has less than ``need`` bytes
    free (for an unprivileged process)."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return
    free = st.f_bavail * st.f_frsize
    if free < need:
        raise UserError(
            f"{what} {str(folder)!r}: the disk is full ({free / 2**20:.1f} MiB free, at least "
            f"{need / 2**20:.0f} MiB needed): free some space, then run the same command again "
            "(nothing was run)"
        )


def check_input_file(what: str, path: str | Path, must_exist: bool = True) -> None:
    """One line for an input path that is a folder or cannot be read; ``must_exist=False``
    lets a path that does not exist through (it may be a built-in name, checked where it is
    looked up)."""
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{what} {str(p)!r} is a directory: allowed a file")
    if p.exists() and not os.access(p, os.R_OK):
        raise UserError(f"{what} {str(p)!r} is not readable (permission denied)")
    if must_exist and not p.exists():
        raise UserError(f"{what} {str(p)!r} does not exist")
