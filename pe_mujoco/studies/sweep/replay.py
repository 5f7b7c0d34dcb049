"""One row of a sweep's results table, run again: its episode resolved from the sweep's
spec by ``episode_id``, with the scenario, model and seed the row was run with.

``pe-mujoco replay SOURCE EPISODE_ID`` (SOURCE: the spec TOML, or a sweep folder whose
``spec.json`` records it) writes what ``pe-mujoco run`` writes, plus ``scenario.toml``: the
resolved scenario (the row's ``ic.*`` start as poses), a file ``pe-mujoco run`` takes.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from pe_mujoco.spec.scenarios import ScenarioError
from pe_mujoco.studies.sweep.folder import SPEC_NAME
from pe_mujoco.studies.sweep.resolution import EpisodeTask, iter_resolved
from pe_mujoco.studies.sweep.spec import SweepSpec, load_spec

#: the shortest id prefix accepted (16 hex digits in full; 8 are unique in any sweep here)
MIN_PREFIX = 6


def spec_of(source: str | Path) -> SweepSpec:
    """The sweep spec behind ``source``: a spec TOML file, or a sweep folder (its
    ``spec.json``; a folder resumed with --extend holds several specs, the newest first)."""
    p = Path(source)
    if p.is_dir():
        rec_path = p / SPEC_NAME
        if not rec_path.is_file():
            raise ScenarioError(
                f"{str(p)!r} is a folder without {SPEC_NAME}: allowed a sweep's --out folder "
                "or its spec TOML file"
            )
        try:
            rec = json.loads(rec_path.read_text())
        except (OSError, ValueError) as e:
            raise ScenarioError(f"{rec_path}: unreadable ({e}): give the spec TOML") from None
        names = {f.name for f in dataclasses.fields(SweepSpec)}
        return SweepSpec(**{k: v for k, v in rec.items() if k in names})
    if not p.exists():
        raise ScenarioError(f"{str(p)!r} does not exist: allowed a sweep spec TOML or folder")
    return load_spec(p)


def find_episode(source: str | Path, episode_id: str) -> EpisodeTask:
    """The episode of ``source``'s sweep whose id is ``episode_id`` (or starts with it, at
    least :data:`MIN_PREFIX` hex digits). Resolves the spec's episodes one at a time and stops
    at the match."""
    eid = episode_id.strip().lower()
    if len(eid) < MIN_PREFIX or any(c not in "0123456789abcdef" for c in eid):
        raise ScenarioError(
            f"episode id {episode_id!r}: allowed the results table's episode_id (16 hex "
            f"digits) or a prefix of at least {MIN_PREFIX}"
        )
    spec = spec_of(source)
    found: list[EpisodeTask] = []
    n = 0
    for _, task in iter_resolved(spec):
        n += 1
        if task.episode_id.startswith(eid):
            found.append(task)
            if task.episode_id == eid or len(found) > 1:
                break
    if len(found) > 1:
        raise ScenarioError(f"episode id {episode_id!r} is ambiguous: give more digits")
    if not found:
        raise ScenarioError(
            f"episode id {episode_id!r} is not among the {n} episodes of sweep {spec.name!r}: "
            "the row was written by another spec or another version of the code (its id no "
            "longer resolves)"
        )
    return found[0]
