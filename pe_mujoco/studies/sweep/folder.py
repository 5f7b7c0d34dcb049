"""An output folder belongs to one sweep: checked writable before anything is computed, locked
while a sweep writes to it, and bound to the spec and the provenance that made it (the shared
guard, :mod:`pe_mujoco.studies.guard`, with the sweep's own rule for what counts as the same
spec).

``DIR/spec.json`` records the spec (and the base scenario it resolved, so an edited base
file counts as a change). A later run into ``DIR`` must have the same spec up to order (keys of
``[set]`` and ``[grid]``, grid values, models, seeds: the same episodes); anything else is
refused with one line naming what differs, unless ``extend`` is given, which adds the new
spec's episodes to the same table and keeps the earlier specs in ``spec.json`` under
``"extends"``. The order of the ``[random]`` keys is part of the spec: it sets which samples the
seeded generator draws. The spec's hash (``spec_hash`` in ``spec.json`` and in every row) is
the hash of that order-free form, so a reordered spec keeps its hash.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from pe_mujoco.spec.scenarios import ScenarioError, load_scenario_dict
from pe_mujoco.studies.guard import LOCK_NAME, SPEC_NAME, ResultsFolder, short_hash
from pe_mujoco.studies.sweep.resolution import ID_SCHEME
from pe_mujoco.studies.sweep.spec import SweepSpec, _json_default

__all__ = ["LOCK_NAME", "SPEC_NAME", "SweepFolder", "spec_difference", "spec_record"]


def spec_record(spec: SweepSpec) -> dict[str, Any]:
    """What ``spec.json`` holds: the parsed spec and the base scenario it resolves to."""
    rec = dataclasses.asdict(spec)
    rec["base_scenario"] = load_scenario_dict(spec.base)
    rec["id_scheme"] = ID_SCHEME
    rec = json.loads(json.dumps(rec, default=_json_default))
    rec["spec_hash"] = short_hash(_canonical(rec))
    return rec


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


def _merge(path: Path, extend: bool):
    """The sweep's rule for a folder that holds rows (module docstring): the same spec, or an
    earlier one of an ``--extend``, continues; another is refused unless ``extend``."""

    def merge(old: dict[str, Any], rec: dict[str, Any]) -> dict[str, Any]:
        rec = dict(rec)
        old = dict(old)
        earlier = [old, *old.pop("extends", [])]
        scheme = old.get("id_scheme", 1)
        if scheme != ID_SCHEME:
            raise ScenarioError(
                f"--out {str(path)!r} holds rows whose episode ids were made by id "
                f"scheme {scheme} (this version makes scheme {ID_SCHEME}: values equal "
                "to their defaults no longer enter an id): its rows cannot be resumed or "
                "extended; use a new --out folder"
            )
        for e in earlier:
            e.pop("provenance_history", None)
        if all(spec_difference(e, rec) for e in earlier):
            if not extend:
                diff = spec_difference(old, rec)
                raise ScenarioError(
                    f"--out {str(path)!r} holds the results of a different spec "
                    f"({'; '.join(diff[:3])}{'; ...' if len(diff) > 3 else ''}): use "
                    "a new --out folder, or --extend to add this spec's episodes to "
                    "the same table"
                )
            rec["extends"] = earlier
        else:
            rec["extends"] = [e for e in earlier if spec_difference(e, rec)]
        if not rec.get("extends"):
            rec.pop("extends", None)
        return rec

    return merge


class SweepFolder(ResultsFolder):
    """The output folder of one running sweep: writable, locked, bound to ``spec`` (and its
    provenance, unless ``accept_provenance``). Use as a context manager; call :meth:`commit`
    once the table is open, so a refused run leaves ``spec.json`` as it was."""

    def __init__(
        self,
        path: str | Path,
        spec: SweepSpec,
        extend: bool = False,
        accept_provenance: bool = False,
    ) -> None:
        super().__init__(
            path,
            spec_record(spec),
            tables=lambda d: [d / "results.csv"],
            merge=_merge(Path(path), extend),
            accept_provenance=accept_provenance,
            what="sweep",
        )
