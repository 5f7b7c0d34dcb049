"""An output folder belongs to one sweep: checked writable before anything is computed, locked
while a sweep writes to it, and bound to the spec that made it.

``DIR/spec.json`` records the spec (and the base scenario it resolved, so an edited base
file counts as a change). A later run into ``DIR`` must have the same spec up to order (keys of
``[set]`` and ``[grid]``, grid values, models, seeds: the same episodes); anything else is
refused with one line naming what differs, unless ``extend`` is given, which adds the new
spec's episodes to the same table and keeps the earlier specs in ``spec.json`` under
``"extends"``. The order of the ``[random]`` keys is part of the spec: it sets which samples the
seeded generator draws. ``DIR/.lock`` holds an exclusive ``flock`` for the sweep's lifetime (the
kernel drops it when the process dies, even by SIGKILL), so two sweeps never write one table.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

from pe_mujoco.spec.files import writable_dir
from pe_mujoco.spec.scenarios import ScenarioError, load_scenario_dict
from pe_mujoco.studies.sweep import backends
from pe_mujoco.studies.sweep.resolution import ID_SCHEME
from pe_mujoco.studies.sweep.spec import SweepSpec, _json_default

LOCK_NAME = ".lock"
SPEC_NAME = "spec.json"


def spec_record(spec: SweepSpec) -> dict[str, Any]:
    """What ``spec.json`` holds: the parsed spec and the base scenario it resolves to."""
    rec = dataclasses.asdict(spec)
    rec["base_scenario"] = load_scenario_dict(spec.base)
    rec["id_scheme"] = ID_SCHEME
    return json.loads(json.dumps(rec, default=_json_default))


def _js(v) -> str:
    return json.dumps(v, sort_keys=True, default=_json_default)


def _canonical(rec: dict[str, Any]) -> dict[str, Any]:
    """The parts of a record that decide its episodes, in a form where order does not count
    (except for the random keys, whose order sets the draws)."""

    def unique(values):
        return [json.loads(x) for x in sorted({_js(v) for v in values})]

    fixed = rec.get("fixed") or {}
    grid = rec.get("grid") or {}
    n = rec.get("random_n") or 0
    return {
        "id_scheme": rec.get("id_scheme", 1),  # folders written before schemes were recorded
        "name": rec.get("name"),
        "base": rec.get("base"),
        "base_scenario": rec.get("base_scenario"),
        "models": unique(rec.get("models") or []),
        "seeds": unique(rec.get("seeds") or []),
        **{f"set.{k}": fixed[k] for k in fixed},
        **{f"grid.{k}": unique(grid[k]) for k in grid},
        "random.n": n,
        "random.seed": rec.get("random_seed", 0) if n else None,
        "random": [[k, d] for k, d in (rec.get("random") or {}).items()] if n else [],
    }


def spec_difference(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """What differs between two spec records, as short ``key: old -> new`` phrases ([] for
    the same episodes)."""
    a, b = _canonical(old), _canonical(new)
    if a["base_scenario"] is None:  # written before the base was recorded
        a["base_scenario"] = b["base_scenario"]
    out = []
    for key in list(a) + [k for k in b if k not in a]:
        va, vb = a.get(key), b.get(key)
        if _js(va) == _js(vb):
            continue
        if key == "base_scenario":
            out.append(f"the base scenario {new.get('base')!r} changed since the first run")
        elif key == "random" and sorted(map(_js, va)) == sorted(map(_js, vb)):
            out.append("random: keys in another order (the order sets which samples are drawn)")
        else:
            out.append(f"{key}: {_show(va)} -> {_show(vb)}")
    return out


def _show(v) -> str:
    text = "(none)" if v is None else json.dumps(v, default=_json_default)
    return text if len(text) <= 60 else text[:57] + "..."


class SweepFolder:
    """The output folder of one running sweep: writable, locked, bound to ``spec``.

    Use as a context manager; :meth:`close` (or leaving the ``with``) releases the lock.
    """

    def __init__(self, path: str | Path, spec: SweepSpec, extend: bool = False) -> None:
        self.path = writable_dir(path)
        self._fd: int | None = None
        self._lock()
        try:
            self._bind(spec, extend)
        except BaseException:
            self.close()
            raise

    def _lock(self) -> None:
        import fcntl

        lock = self.path / LOCK_NAME
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise ScenarioError(
                f"--out {str(self.path)!r}: cannot create {LOCK_NAME} ({e.strerror}): "
                "allowed a writable folder"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise ScenarioError(
                f"--out {str(self.path)!r} is being written by another sweep (pid {holder}): "
                "wait for it to finish, or use another --out folder"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        backends.INHERITED_FDS.add(fd)  # workers close it: only this process holds the lock

    def _bind(self, spec: SweepSpec, extend: bool) -> None:
        rec = spec_record(spec)
        path = self.path / SPEC_NAME
        table = self.path / "results.csv"
        has_rows = table.is_file() and table.read_bytes().count(b"\n") > 1
        if path.is_file() and has_rows:
            try:
                old = json.loads(path.read_text())
            except (OSError, ValueError):
                old = None
            if isinstance(old, dict):
                earlier = [old, *old.pop("extends", [])]
                scheme = old.get("id_scheme", 1)
                if scheme != ID_SCHEME:
                    raise ScenarioError(
                        f"--out {str(self.path)!r} holds rows whose episode ids were made by id "
                        f"scheme {scheme} (this version makes scheme {ID_SCHEME}: values equal "
                        "to their defaults no longer enter an id): its rows cannot be resumed or "
                        "extended; use a new --out folder"
                    )
                if all(spec_difference(e, rec) for e in earlier):
                    if not extend:
                        diff = spec_difference(old, rec)
                        raise ScenarioError(
                            f"--out {str(self.path)!r} holds the results of a different spec "
                            f"({'; '.join(diff[:3])}{'; ...' if len(diff) > 3 else ''}): use "
                            "a new --out folder, or --extend to add this spec's episodes to "
                            "the same table"
                        )
                    rec["extends"] = earlier
                else:
                    rec["extends"] = [e for e in earlier if spec_difference(e, rec)]
                if not rec.get("extends"):
                    rec.pop("extends", None)
        try:
            path.write_text(json.dumps(rec, indent=2) + "\n")
        except OSError as e:
            raise ScenarioError(
                f"{path}: cannot write ({e.strerror}): allowed a writable folder"
            ) from None

    def close(self) -> None:
        if self._fd is not None:
            backends.INHERITED_FDS.discard(self._fd)
            os.close(self._fd)  # releases the flock
            self._fd = None

    def __enter__(self) -> SweepFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
