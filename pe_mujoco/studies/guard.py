"""One guard for every results folder (a sweep's ``DIR``, a falsification's ``DIR``): writable,
locked, not full, bound to one spec and one provenance.

* **Lock.** An exclusive ``flock`` on the folder itself (its directory file descriptor) for the
  run's lifetime: the kernel drops it when the process dies, even by SIGKILL, and no file can
  be deleted to defeat it (``DIR/.lock`` only tells the next run which pid holds it).
* **Spec.** ``DIR/spec.json`` records the spec, its canonical hash (``spec_hash``: the first 16
  hex digits of the SHA-256 of the canonical JSON of what decides the results) and the
  provenance; each row of the folder's tables carries the same two hashes (columns
  ``spec_hash`` and ``provenance``). A run whose spec differs is refused with what differs
  (the caller's ``merge`` decides, e.g. a sweep's ``--extend``). A missing or damaged
  ``spec.json`` beside rows is refused unless every row's ``spec_hash`` is this spec's (then
  it is written again).
* **Provenance.** What can change the numbers: pe-mujoco's version, the hash of its sources
  (``code``: every file of ``pe_mujoco/`` and ``controllers/``, ``code_files`` giving each
  file's), MuJoCo's and numpy's versions and the hash of the robot models' files (every file
  of ``models/`` but its READMEs); and, for information only, the git commit (where known): a
  commit that touches none of these (a README edit) changes no number and blocks no resume.
  A change of a compared entry (:data:`COMPARED`) is refused with what differs (for the
  sources, the files) unless ``accept_provenance`` (``--accept-provenance``), which records
  the earlier ones under ``"provenance_history"``; the rows keep telling which produced them
  (their ``provenance`` column: :func:`provenance_stamp`, of the compared entries).
* **Disk.** A folder with less than :data:`~pe_mujoco.spec.files.MIN_FREE_BYTES` free is refused
  before anything runs.

``spec.json`` is written (atomically) only by :meth:`ResultsFolder.commit`, which a runner
calls once every check has passed, so a refused run never rewrites it.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import subprocess
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from pe_mujoco.spec.constants import MODELS_DIR
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.files import atomic_write, check_free_space, writable_dir

LOCK_NAME = ".lock"
SPEC_NAME = "spec.json"
#: The columns every row of a guarded table carries (see module docstring).
STAMP_COLUMNS = ("spec_hash", "provenance")

#: Every open lock's file descriptor: a forked worker closes them (only the run holds a lock).
INHERITED_FDS: set[int] = set()


def _js(v: Any) -> str:
    return json.dumps(v, sort_keys=True, default=str, separators=(",", ":"))


def short_hash(value: Any) -> str:
    """First 16 hex digits of the SHA-256 of ``value``'s canonical JSON (sorted keys)."""
    return hashlib.sha256(_js(value).encode()).hexdigest()[:16]


#: The provenance entries a resume compares (module docstring); ``commit`` and
#: ``code_files`` are recorded for information (the files name what differs in ``code``).
COMPARED = ("pe_mujoco", "code", "mujoco", "numpy", "robot_model")
#: The checkout whose commit is recorded and whose sources are hashed (the package's parent).
REPO_ROOT = Path(__file__).resolve().parents[2]
#: Source folders hashed into ``code``, relative to :data:`REPO_ROOT`.
SOURCE_DIRS = ("pe_mujoco", "controllers")


def _file_hashes(root: Path, folders, skip=lambda p: False) -> dict[str, str]:
    """{path relative to root: first 16 hex digits of its SHA-256} of every file under the
    folders (caches and compiled files left out; an unreadable file hashes as such)."""
    out = {}
    for folder in folders:
        for p in sorted((root / folder).rglob("*")):
            if not p.is_file() or "__pycache__" in p.parts or p.suffix == ".pyc" or skip(p):
                continue
            try:
                digest = hashlib.sha256(p.read_bytes()).hexdigest()[:16]
            except OSError:
                digest = "(unreadable)"
            out[p.relative_to(root).as_posix()] = digest
    return out


def provenance_stamp(prov: dict[str, Any]) -> str:
    """The ``provenance`` column of a row: :func:`short_hash` of the compared entries."""
    return short_hash({k: prov.get(k) for k in COMPARED})


@functools.cache
def provenance() -> dict[str, Any]:
    """What produced the results, besides the spec (see module docstring)."""
    from importlib import metadata

    def version(dist: str) -> str | None:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return None

    root = REPO_ROOT
    commit = None
    if (root / ".git").exists():
        try:
            commit = subprocess.run(
                ["git", "-C", str(root), "rev-parse", "HEAD"],
                capture_output=True, text=True, timeout=10, check=True,
            ).stdout.strip() or None  # fmt: skip
        except (OSError, subprocess.SubprocessError):
            commit = None
    code_files = _file_hashes(root, SOURCE_DIRS)
    # every robot folder's MJCF, calibration and any mesh, and the arena; not the READMEs
    models = _file_hashes(MODELS_DIR, ["."], skip=lambda p: p.suffix.lower() == ".md")
    return {
        "pe_mujoco": version("pe-mujoco"),
        "code": short_hash(code_files),
        "mujoco": version("mujoco"),
        "numpy": version("numpy"),
        "robot_model": short_hash(models),
        "commit": commit,
        "code_files": code_files,
    }


def provenance_difference(old: dict | None, new: dict) -> list[str]:
    """What differs between two provenances, in the compared entries (:data:`COMPARED`):
    ``key old -> new``, and for the sources the files that changed, appeared or went (where
    both record ``code_files``); [] for the same."""
    old = old or {}
    out = []
    for k in COMPARED:
        if old.get(k) == new.get(k):
            continue
        a, b = old.get("code_files"), new.get("code_files")
        if k == "code" and isinstance(a, dict) and isinstance(b, dict):
            files = [f"{f} changed" for f in sorted(set(a) & set(b)) if a[f] != b[f]]
            files += [f"{f} added" for f in sorted(set(b) - set(a))]
            files += [f"{f} removed" for f in sorted(set(a) - set(b))]
            out.append(f"sources {', '.join(files[:4])}{', ...' if len(files) > 4 else ''}")
        else:
            out.append(f"{k} {old.get(k) or '(unknown)'} -> {new.get(k) or '(unknown)'}")
    return out


def _short_list(items: list[str], n: int = 3) -> str:
    return "; ".join(items[:n]) + ("; ..." if len(items) > n else "")


class ResultsFolder:
    """The output folder of one running sweep or falsification (see module docstring).

    ``record`` is what ``spec.json`` holds for this run (with ``spec_hash``);
    ``merge(old, record)`` is called with the stored record when the folder already holds rows
    and returns the record to store, or raises a :class:`UserError` naming what differs;
    ``tables`` yields the folder's table files (to tell whether it holds rows, and whose).
    Use as a context manager: :meth:`close` (or leaving the ``with``) releases the lock.
    """

    def __init__(
        self,
        path: str | Path,
        record: dict[str, Any],
        tables: Callable[[Path], Iterable[Path]],
        merge: Callable[[dict[str, Any], dict[str, Any]], dict[str, Any]] | None = None,
        accept_provenance: bool = False,
        what: str = "run",
    ) -> None:
        self.path = writable_dir(path)
        self.what = what
        self._fd: int | None = None
        self._lock()
        try:
            check_free_space(self.path)
            self.provenance = dict(provenance())
            self.stamp = {
                "spec_hash": record["spec_hash"],
                "provenance": provenance_stamp(self.provenance),
            }
            self.record = self._bind(
                {**record, "provenance": self.provenance}, tables, merge, accept_provenance
            )
        except BaseException:
            self.close()
            raise

    # --- the lock ------------------------------------------------------------------------
    def _lock(self) -> None:
        import fcntl

        fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            try:
                holder = (self.path / LOCK_NAME).read_text().strip() or "?"
            except OSError:
                holder = "?"
            raise UserError(
                f"--out {str(self.path)!r} is being written by another {self.what} (pid "
                f"{holder}): wait for it to finish, or use another --out folder"
            ) from None
        self._fd = fd
        INHERITED_FDS.add(fd)
        try:  # informational only: the flock above is the lock
            (self.path / LOCK_NAME).write_text(f"{os.getpid()}\n")
        except OSError:
            pass

    # --- the spec and the provenance -----------------------------------------------------
    def _bind(self, rec, tables, merge, accept_provenance) -> dict[str, Any]:
        spec_path = self.path / SPEC_NAME
        stamps = _row_stamps(list(tables(self.path)))
        if stamps is None:  # no rows: a fresh start
            return rec
        stored_hashes = stamps["spec_hash"]
        old = None
        reason = "missing"
        if spec_path.exists():
            try:
                old = json.loads(spec_path.read_text())
                reason = "damaged (no spec_hash)"
            except (OSError, ValueError) as e:
                reason = f"damaged ({type(e).__name__})"
            if not isinstance(old, dict) or "spec_hash" not in old:
                old = None
        if not stored_hashes:
            raise UserError(
                f"{str(self.path)!r} holds a table written before results recorded their spec "
                "hash and provenance: use a new --out folder (or move the old table away)"
            )
        if old is None:
            if stored_hashes != {rec["spec_hash"]}:
                raise UserError(
                    f"{spec_path} is {reason} and the rows in {str(self.path)!r} were not all "
                    f"made by this spec (spec hashes {', '.join(sorted(stored_hashes)) or '-'}; "
                    f"this spec {rec['spec_hash']}): restore spec.json, or use a new --out folder"
                )
            if stamps["provenance"] != {self.stamp["provenance"]}:
                raise UserError(
                    f"{spec_path} is {reason} and the rows in {str(self.path)!r} were made "
                    "with another provenance (pe-mujoco's sources or version, MuJoCo, numpy "
                    "or the robot model differ): restore spec.json, or use a new --out folder"
                )
            old = rec  # every row is this spec's and this provenance's: spec.json rewritten
        diff = provenance_difference(old.get("provenance"), rec["provenance"])
        if diff and not accept_provenance:
            raise UserError(
                f"--out {str(self.path)!r} holds results of another provenance "
                f"({_short_list(diff)}): use a new --out folder, or --accept-provenance to add "
                "rows of this one to the same table (each row records its provenance)"
            )
        new = merge(old, rec) if merge is not None else _same_spec(self.path, old, rec)
        if diff:  # the earlier provenance, without its per-file hashes (its code hash stays)
            earlier = {k: v for k, v in (old.get("provenance") or {}).items() if k != "code_files"}
            new["provenance_history"] = [*old.get("provenance_history", []), earlier]
        elif "provenance_history" in old:
            new["provenance_history"] = old["provenance_history"]
        return new

    def commit(self) -> None:
        """Write ``spec.json`` (atomically): call once every check has passed."""
        try:
            atomic_write(self.path / SPEC_NAME, json.dumps(self.record, indent=2) + "\n")
        except OSError as e:
            raise UserError(
                f"{self.path / SPEC_NAME}: cannot write ({e.strerror}): allowed a writable "
                "folder with free space"
            ) from None

    def close(self) -> None:
        if self._fd is not None:
            INHERITED_FDS.discard(self._fd)
            os.close(self._fd)  # releases the flock
            self._fd = None

    def __enter__(self) -> ResultsFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _same_spec(path: Path, old: dict, new: dict) -> dict:
    """The default merge: the stored spec must be this one (same ``spec_hash``)."""
    if old.get("spec_hash") != new["spec_hash"]:
        keys = sorted(
            k
            for k in set(old) | set(new)
            if k not in ("provenance", "provenance_history", "spec_hash")
            and _js(old.get(k)) != _js(new.get(k))
        )
        shown = [f"{k}: {_show(old.get(k))} -> {_show(new.get(k))}" for k in keys]
        raise UserError(
            f"--out {str(path)!r} holds the results of a different spec "
            f"({_short_list(shown) or 'spec hash ' + str(old.get('spec_hash'))}): use a new "
            "--out folder, or run the spec that made it"
        )
    return new


def _show(v) -> str:
    text = "(none)" if v is None else json.dumps(v, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def _row_stamps(paths: list[Path]) -> dict[str, set[str]] | None:
    """{stamp column: its values} over the rows of the tables ``paths`` (None where no table
    holds a row; empty sets for rows of a table without the columns, from before them)."""
    import csv

    seen: dict[str, set[str]] | None = None
    for p in paths:
        try:
            with open(p, newline="") as f:
                reader = csv.reader(f)
                header = next(reader, None)
                if not header:
                    continue
                cols = {c: header.index(c) for c in STAMP_COLUMNS if c in header}
                for row in reader:
                    if len(row) != len(header):
                        continue
                    if seen is None:
                        seen = {c: set() for c in STAMP_COLUMNS}
                    for c, j in cols.items():
                        seen[c].add(row[j])
        except OSError:
            continue
    return seen
