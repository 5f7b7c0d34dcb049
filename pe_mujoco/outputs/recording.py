"""Rerun recordings (.rrd) of a run: both robots in 3D, the polar errors, commands, wheels.

:func:`record_run` writes one recording for one scenario and one or several trajectories of
it (``{"kinematic": ..., "mujoco": ...}`` from ``pe-mujoco run --model both``). Everything
lies on the ``sim_time`` timeline (a duration, s). Each trajectory goes under its own key
``M`` (the mapping's key), so the ideal and the physical runs overlay in one recording:

    world                        static ViewCoordinates (z up); floor patches if any
    world/M/pursuer, .../evader  Transform3D per sample (translation m; quaternion xyzw
                                 from yaw, and roll/pitch where ``extra`` has them); static
                                 Boxes3D (chassis, wheels; wireframe for the ideal run) and
                                 an Arrows3D heading arrow in the robot frame
    world/M/<role>_trail         Points3D of the axle midpoint per sample (the 3D view shows
                                 them from t = 0 to the cursor: a trail); static LineStrips3D
                                 of the whole path (faint)
    world/M/events, events/M     Points3D markers and TextLog lines, in time order: the start
                                 (text), the capture / breach / end (INFO), the first violation
                                 of each guarantee outside its bound (WARN, the console line's
                                 text; pe_mujoco.theory.guarantees)
    plots/range/M                rho (m)
    plots/range/bounds/rho_bar   rho_bar(t) majorant (pursuit), ``safety_lower``: rho_lower(t)
                                 (evasion), ``levels``: max-range bound, rho_min, capture
                                 radius (m), from :func:`pe_mujoco.theory.summary.bound_curves`
    plots/angles/M               delta, gamma, gamma_tilde (pursuit) or delta_tilde (evasion),
                                 the law's reorientation error, and in evasion phi = gamma - pi
                                 (rad, continuous representatives)
    plots/speed/M                commanded v of each robot (m/s); MuJoCo: measured forward speed
    plots/turn_rate/M            commanded omega (rad/s); MuJoCo: measured yaw rate
    plots/wheel_speed/M          (left, right) wheel speeds and set points per robot (rad/s)
    plots/wheel_torque/M         (left, right) motor torques (N m)
    plots/saturation/M           1 where a robot's wheel command saturated, else 0
    plots/lateral_slip/M         sideways speed of each axle (m/s)
    plots/tilt/M                 roll and pitch of each chassis (rad)
    plots/other/M                any other per-sample series of ``extra``

Each ``plots/<panel>/M`` entity is one Scalars column per series, named in its SeriesLines
(e.g. "v pursuer (mujoco)"). The wheel, saturation, slip and tilt series come from
``Trajectory.extra`` when present (the MuJoCo model's, :mod:`pe_mujoco.engines.mujoco.serial`). A
default
blueprint opens the 3D view beside the time-series panels.

Cost: nothing is logged per sample. All columns that share a time axis are one Arrow record
batch, the static components one more, made into rerun chunks (one per entity) and sent in
one call; the blueprint is sent first. What does not depend on the run's data is built once
per process: the robots' bodies and heading arrows (per robot, colour and model), the
series' names and colours, the Arrow fields, the blueprint's rows (per scenario and panel
set, the run's range axis put in), and the rerun chunks of the blueprint (but its range
axis) and of the statics that are all an entity's (bodies, series styles, the world's
coordinates), which are sent as they are (``Chunk.from_record_batch`` costs ~25 us a
column). The verdict markers take the run's guarantees block (summary.json's) when the
caller has it. What is left is mostly rerun's own work, on the caller's thread and on
rerun's (batchers, file writer: Arrow IPC encoding, LZ4, the footer's manifest), about as
much CPU on each: for pursuit-case1's 1,767 samples 14-20 ms, 6-8 ms CPU on the caller's
thread and 7-10 ms on rerun's, of which an empty file 1.5-2.8 ms and the blueprint alone
4.4-5.6 ms (its own stream of 32 entities, flushed to memory, then into the file), then one
chunk per entity and kind (35 data chunks, 18 static) (``overhead.py --all-cases --no-video
--repeats 9 --breakdown``, 2-core machine, shared). ``experiments/overhead.py`` measures it
against the simulation. The recording goes to its own :class:`rerun.RecordingStream`, never
the global one.

:func:`read_recording` reads an .rrd back with rerun's own reader (``rerun.chunk.RrdReader``)
into numpy arrays, for tests and post-processing.
"""

from __future__ import annotations

import functools
import math
import uuid
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from pe_mujoco.spec import constants as C
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.registry import Engine
from pe_mujoco.spec.robots import RobotSpec
from pe_mujoco.spec.scenarios import Scenario
from pe_mujoco.spec.trajectory import Trajectory, pursuer_key
from pe_mujoco.theory.summary import bound_curves

APP_ID = "pe_mujoco"
TIMELINE = "sim_time"
#: Height (m) of the trail points above the floor.
TRAIL_HEIGHT_M = 0.01
#: Radius (m) of the trail points in the 3D view.
TRAIL_RADIUS_M = 0.03
#: Length (m) of the heading arrow drawn on each robot.
HEADING_ARROW_M = 0.6
#: A bound beyond this multiple of the data's peak does not set the range plot's y range.
OFF_SCALE_FACTOR = 3.0

#: Colours (RGB 0-255) of the roles; kinematic (ideal) runs are drawn lighter.
ROLE_RGB = {
    role: tuple(int(round(255 * c)) for c in rgba[:3]) for role, rgba in C.ROLE_RGBA.items()
}
#: Colours of the polar-error series; per-robot series take the role's colour
#: (:func:`_role_rgb`). The model's shade is applied by :func:`_shade`.
SERIES_RGB = {
    "rho": (240, 200, 60),
    "delta": (90, 200, 120),
    "gamma": (190, 120, 250),
    "reorientation": (110, 190, 250),
    "phi": (250, 130, 200),
}
BOUND_RGB = {
    "rho_bar": (60, 180, 75),
    "max_range_bound": (255, 150, 30),
    "rho_min": (170, 170, 170),
    "safety_lower": (160, 90, 220),
    "capture_radius": (120, 120, 120),
}
#: Known ``extra`` keys (without the role prefix): (panel, suffix, component names).
EXTRA_PANELS = {
    "wheel_speed_rad_s": ("wheel_speed", "", ("left", "right")),
    "wheel_cmd_rad_s": ("wheel_speed", "_cmd", ("left cmd", "right cmd")),
    "wheel_torque_nm": ("wheel_torque", "", ("left", "right")),
    "saturated": ("saturation", "", ("saturated",)),
    "lateral_slip_m_s": ("lateral_slip", "", ("lateral slip",)),
    "forward_speed_m_s": ("speed", "_measured", ("measured v",)),
    "yaw_rate_rad_s": ("turn_rate", "_measured", ("measured omega",)),
    "roll_pitch_rad": ("tilt", "", ("roll", "pitch")),
}
#: Time-series panels: (entity origin under ``plots/``, title), in blueprint order.
PANELS = (
    ("range", "range ρ (m)"),
    ("angles", "angles δ, γ (rad)"),
    ("speed", "speed v (m/s)"),
    ("turn_rate", "turn rate ω (rad/s)"),
    ("wheel_speed", "wheel speed (rad/s)"),
    ("wheel_torque", "wheel torque (N m)"),
    ("saturation", "wheel saturation (1 = saturated)"),
    ("lateral_slip", "lateral slip (m/s)"),
    ("tilt", "roll, pitch (rad)"),
    ("other", "other"),
)


# --- helpers --------------------------------------------------------------------------
def _rgba(colors: Iterable[Iterable[int]]) -> np.ndarray:
    """Colours as a (k, 4) uint8 array (alpha 255 unless given): rerun converts this ~10x
    faster than nested lists (0.02 vs 0.2 ms a call)."""
    out = []
    for c in colors:
        c = [int(v) for v in c]
        out.append(c if len(c) == 4 else [*c[:3], 255])
    return np.asarray(out, dtype=np.uint8).reshape(-1, 4)


def _shade(rgb: Iterable[int], index: int) -> list[int]:
    """The first model's colour as is; the others mixed 45 % with grey (lighter, duller)."""
    rgb = [int(c) for c in rgb]
    if index == 0:
        return rgb
    return [int(round(0.55 * c + 0.45 * 200)) for c in rgb]


def _model_order(trajectories: Mapping[str, Trajectory]) -> dict[str, int]:
    """Shade index per model key: the physical run (mujoco) first, the ideal one lighter."""
    keys = sorted(trajectories, key=lambda k: (k != Engine.MUJOCO, list(trajectories).index(k)))
    return {k: i for i, k in enumerate(keys)}


def yaw_to_quaternion_xyzw(yaw: np.ndarray, roll_pitch: np.ndarray | None = None) -> np.ndarray:
    """Unit quaternions (N, 4) in rerun's (x, y, z, w) order from yaw (rad), optionally with
    (roll, pitch) (N, 2) (rad, ZYX Euler as in :mod:`pe_mujoco.engines.mujoco.robot`).

    MuJoCo stores (w, x, y, z); rerun takes (x, y, z, w).
    """
    yaw = np.asarray(yaw, dtype=float)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    if roll_pitch is None:
        z = np.zeros_like(yaw)
        return np.stack([z, z, sy, cy], axis=1)
    rp = np.asarray(roll_pitch, dtype=float)
    cr, sr = np.cos(0.5 * rp[:, 0]), np.sin(0.5 * rp[:, 0])
    cp, sp = np.cos(0.5 * rp[:, 1]), np.sin(0.5 * rp[:, 1])
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    return np.stack([x, y, z, w], axis=1)


def _end_index(traj: Trajectory) -> int:
    """Index of the event sample (capture / breach) or of the last one."""
    t_event = traj.capture_time if traj.captured else traj.breach_time
    if t_event is None:
        return len(traj.t) - 1
    return int(min(np.searchsorted(traj.t, t_event), len(traj.t) - 1))


def _entity(path: str) -> str:
    return path if path.startswith("/") else "/" + path


def _field(entity: str, desc: rr.ComponentDescriptor, dtype: pa.DataType) -> pa.Field:
    """An Arrow field of component ``desc`` of ``entity`` with rerun's column metadata.

    Cached on (entity, descriptor): a run's ~70 fields are those of the run before, and a
    descriptor fixes its component's Arrow type (hashing a DataType costs ~4 us, more than
    the rest); were ``dtype`` ever another, the record batch would refuse its array."""
    field = _FIELDS.get((entity, desc))
    if field is None:
        if len(_FIELDS) >= 4096:  # a long process of many model keys: start over
            _FIELDS.clear()
        field = _FIELDS[(entity, desc)] = _make_field(entity, desc, dtype)
    return field


#: :func:`_field`'s cache.
_FIELDS: dict[tuple[str, rr.ComponentDescriptor], pa.Field] = {}


def _make_field(entity: str, desc: rr.ComponentDescriptor, dtype: pa.DataType) -> pa.Field:
    meta = {b"rerun:kind": b"data", b"rerun:entity_path": entity.encode()}
    meta[b"rerun:component"] = desc.component.encode()
    if desc.archetype:
        meta[b"rerun:archetype"] = desc.archetype.encode()
    if desc.component_type:
        meta[b"rerun:component_type"] = desc.component_type.encode()
    return pa.field(f"{entity}:{desc.component}", dtype, metadata=meta)


def _one_row(array: pa.Array) -> pa.Array:
    """A component batch as a single row (a list array of length 1)."""
    return pa.ListArray.from_arrays(pa.array([0, len(array)], pa.int32()), array)


#: Templates of the archetypes whose Arrow columns :class:`_Batch` builds itself: rerun's
#: own classes give the descriptors and types (so the chunks follow the installed rerun).
_TEMPLATES = {
    "Scalars": lambda: rr.Scalars.columns(scalars=[0.0]),
    "Transform3D": lambda: rr.Transform3D.columns(translation=[[0.0] * 3],
                                                  quaternion=[[0.0, 0.0, 0.0, 1.0]]),
    "Points3D": lambda: rr.Points3D.columns(positions=[[0.0] * 3], radii=[1.0], colors=[0],
                                            labels=["x"]),
    "SeriesLines": lambda: rr.SeriesLines(colors=[0], names=["x"], widths=[1.0]),
    "LineStrips3D": lambda: rr.LineStrips3D([[[0.0] * 3]]),
}  # fmt: skip


@functools.cache
def _descriptors(archetype: str) -> dict[str, tuple[rr.ComponentDescriptor, pa.DataType]]:
    """Rerun's descriptor and Arrow type of each component of ``archetype`` (a key of
    ``_TEMPLATES``), taken from a template instance: for columns (``.columns``) the type of
    the whole column (a list per row), for an archetype that of one component batch."""
    template = _TEMPLATES[archetype]()
    batches = template if isinstance(template, Iterable) else template.as_component_batches()
    return {
        b.component_descriptor().component: (b.component_descriptor(), b.as_arrow_array().type)
        for b in batches
    }


def _rows_of_vectors(values: np.ndarray, list_type: pa.DataType, one_row: bool = False) -> pa.Array:
    """(N, d) values as a column of rerun's ``list_type`` (``list<fixed_size_list<float32,
    d>>``): N rows of one d-vector each (e.g. a Transform3D translation column), or with
    ``one_row`` a single row of all N (e.g. one line strip)."""
    values = np.ascontiguousarray(values, dtype=np.float32)
    n = len(values)
    inner = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), type=list_type.value_type)
    offsets = np.array([0, n], np.int32) if one_row else np.arange(n + 1, dtype=np.int32)
    return pa.ListArray.from_arrays(pa.array(offsets), inner, type=list_type)


def _static_components(archetype: Any) -> tuple[tuple[rr.ComponentDescriptor, pa.Array], ...]:
    """A static archetype's components as (descriptor, one-row Arrow array)."""
    return tuple(
        (b.component_descriptor(), _one_row(b.as_arrow_array()))
        for b in archetype.as_component_batches()
    )


def _packed_rgba(colors: np.ndarray) -> np.ndarray:
    """(k, 4) uint8 RGBA as rerun's packed 0xRRGGBBAA uint32."""
    c = colors.astype(np.uint32)
    return (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | c[:, 3]


class _Batch:
    """A recording's data gathered as Arrow columns and sent in a few record batches.

    Columns that share a time axis (the same ``t`` array object) go into one record batch,
    static components into one more; rerun splits them into one chunk per entity
    (``rerun.chunk.Chunk.from_record_batch``) and all chunks go in one ``send_chunks`` call.
    This is ~5x cheaper than one ``log`` / ``send_columns`` call per entity, whose
    Python-side conversions dominate for the ~50 entities of a run. The component types and
    descriptors are rerun's own (from its archetype classes), so the chunks written are
    those of the plain API (tests/test_recording.py checks the schemas and values match).
    """

    def __init__(self, reuse_statics: bool = True) -> None:
        self.reuse_statics = reuse_statics
        self.groups: dict[int, tuple[np.ndarray, list[pa.Field], list[pa.Array]]] = {}
        self.static_fields: list[pa.Field] = []
        self.static_arrays: list[pa.Array] = []
        self.static_chunks: list[Any] = []

    def _group(self, t: np.ndarray) -> tuple[list[pa.Field], list[pa.Array]]:
        if id(t) not in self.groups:
            self.groups[id(t)] = (t, [], [])  # holds t: its id stays unique
        _, fields, arrays = self.groups[id(t)]
        return fields, arrays

    def columns(self, path: str, t: np.ndarray, columns: Iterable[Any]) -> None:
        """Temporal components (rerun ComponentColumns, one row per sample of t)."""
        entity = _entity(path)
        fields, arrays = self._group(t)
        for col in columns:
            arr = col.as_arrow_array()
            fields.append(_field(entity, col.component_descriptor(), arr.type))
            arrays.append(arr)

    def static(self, path: str, archetype: Any) -> None:
        """A static archetype (``rr.Boxes3D(...)``, ``rr.SeriesLines(...)``, ...)."""
        self.static_components(path, _static_components(archetype))

    def static_components(
        self,
        path: str,
        components: Iterable[tuple[rr.ComponentDescriptor, pa.Array]],
        whole: bool = False,
    ) -> None:
        """Static components given as (descriptor, one-row Arrow array), e.g. from
        :func:`_static_components` (which a caller may cache). ``whole``: these are all the
        entity's static components, in a tuple made once per process (an lru_cache's): the
        entity's static chunk is then made once per process too (:func:`_static_chunk`)."""
        entity = _entity(path)
        if whole and self.reuse_statics:
            self.static_chunks.append(_static_chunk(entity, components))
            return
        for desc, arr in components:
            self.static_fields.append(_field(entity, desc, arr.type))
            self.static_arrays.append(arr)

    def vectors(self, path: str, t: np.ndarray, archetype: str, columns: Mapping[str, Any]) -> None:
        """Temporal components of one value per sample of t, built as Arrow directly
        (``{"translation": (N, 3), ...}`` of a key of ``_TEMPLATES``: a d-vector, or a
        number or string, per row): what ``rr.<archetype>.columns(...)`` gives, at a tenth
        of its cost."""
        entity = _entity(path)
        fields, arrays = self._group(t)
        desc = _descriptors(archetype)
        for name, values in columns.items():
            d, list_type = desc[f"{archetype}:{name}"]
            if isinstance(list_type.value_type, pa.FixedSizeListType):
                arr = _rows_of_vectors(values, list_type)
            else:
                inner = pa.array(values, type=list_type.value_type)
                offsets = pa.array(np.arange(len(inner) + 1, dtype=np.int32))
                arr = pa.ListArray.from_arrays(offsets, inner, type=list_type)
            fields.append(_field(entity, d, arr.type))
            arrays.append(arr)

    def scalars(
        self,
        path: str,
        t: np.ndarray,
        values: np.ndarray,
        names: Iterable[str],
        colors: Iterable[Iterable[int]],
        width: float | None = None,
    ) -> None:
        """One Scalars entity (1 or k series) over t (s), with its static SeriesLines style
        (names, colours and, if given, the line width in points; the viewer's default else).

        Samples where any series is not finite are left out.
        """
        values = np.asarray(values, dtype=float)
        if values.ndim == 1:
            values = values[:, None]
        finite = np.isfinite(values)
        if not finite.all():  # one pass over the whole block; rows only when one is not
            ok = finite.all(axis=1)
            if not ok.any():
                return
            t, values = np.asarray(t, dtype=float)[ok], values[ok]
        entity = _entity(path)
        colors = tuple(tuple(int(v) for v in c) for c in colors)
        self.static_components(entity, _series_style(tuple(names), colors, width), whole=True)
        n, k = values.shape
        offsets = pa.array(np.arange(0, n * k + 1, k, dtype=np.int32))
        arr = pa.ListArray.from_arrays(offsets, pa.array(values.ravel()))
        fields, arrays = self._group(t)
        fields.append(_field(entity, _descriptors("Scalars")["Scalars:scalars"][0], arr.type))
        arrays.append(arr)

    def send(self, rec: rr.RecordingStream) -> None:
        """Send everything gathered (:meth:`chunks`) in one call."""
        rec.send_chunks(self.chunks())

    def chunks(self) -> list:
        """Everything gathered as rerun chunks: one record batch per time axis, one static,
        made into chunks (one per entity), with the statics' chunks made once per process
        (:func:`_static_chunk`)."""
        from rerun.chunk import Chunk

        time_meta = {b"rerun:kind": b"index", b"rerun:index_name": TIMELINE.encode()}
        chunks = []
        for t, fields, arrays in self.groups.values():
            if not fields:
                continue
            ns = np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
            time_field = pa.field(TIMELINE, pa.duration("ns"), metadata=time_meta)
            batch = pa.RecordBatch.from_arrays(
                [pa.array(ns, type=pa.duration("ns")), *arrays],
                schema=pa.schema([time_field, *fields]),
            )
            chunks += Chunk.from_record_batch(batch, index=TIMELINE)
        if self.static_fields:
            batch = pa.RecordBatch.from_arrays(
                self.static_arrays, schema=pa.schema(self.static_fields)
            )
            chunks += Chunk.from_record_batch(batch, index=None)
        return chunks + self.static_chunks


def _static_chunk(entity: str, components: tuple[tuple[rr.ComponentDescriptor, pa.Array], ...]):
    """The static rerun chunk of ``entity`` holding ``components`` (a tuple made once per
    process), made once per process: Chunk.from_record_batch costs ~25 us a column, and a
    run's ~50 static columns are mostly those of the run before (the robots' bodies, the
    series' styles). The chunk is sent as it is, so with the same row and chunk ids in
    every file of the process; ids are unique per recording, and each file is its own."""
    key = (entity, id(components))
    hit = _STATIC_CHUNKS.get(key)
    if hit is None:
        from rerun.chunk import Chunk

        if len(_STATIC_CHUNKS) >= 4096:  # a long process of many model keys: start over
            _STATIC_CHUNKS.clear()
        fields = [_field(entity, desc, arr.type) for desc, arr in components]
        batch = pa.RecordBatch.from_arrays([a for _, a in components], schema=pa.schema(fields))
        (chunk,) = Chunk.from_record_batch(batch, index=None)
        hit = _STATIC_CHUNKS[key] = (components, chunk)  # holds components: its id stays unique
    return hit[1]


#: :func:`_static_chunk`'s cache: (entity, id of the components) -> (components, chunk).
_STATIC_CHUNKS: dict[tuple[str, int], tuple[Any, Any]] = {}


@functools.lru_cache(maxsize=1024)
def _series_style(
    names: tuple[str, ...], colors: tuple[tuple[int, ...], ...], width: float | None
) -> tuple[tuple[rr.ComponentDescriptor, pa.Array], ...]:
    """Static SeriesLines names, colours and (if given) line widths (points) of a Scalars
    entity, as (descriptor, one-row Arrow array): the same for every run of a scenario's
    panels, so built once per process."""
    desc = _descriptors("SeriesLines")
    style = {
        "SeriesLines:colors": pa.array(_packed_rgba(_rgba(colors))),
        "SeriesLines:names": pa.array(list(names), type=pa.utf8()),
    }
    if width is not None:
        style["SeriesLines:widths"] = pa.array(np.full(len(names), width, np.float32))
    out = []
    for component, arr in style.items():
        d, dtype = desc[component]
        out.append((d, _one_row(arr.cast(dtype))))
    return tuple(out)


# --- content --------------------------------------------------------------------------
def _log_robots(w: _Batch, key: str, shade: int, traj: Trajectory, robot: RobotSpec) -> None:
    """Poses, bodies, heading arrows, trails and full paths of both robots of one run, drawn
    at the ``robot``'s size."""
    wireframe = key != Engine.MUJOCO
    t = traj.t
    for name, pose, rgb in _robots(traj):
        pose = np.asarray(pose, dtype=float)
        rgb = tuple(_shade(rgb, shade))
        base = f"world/{key}/{name}"
        rp = traj.extra.get(f"{name}_roll_pitch_rad")
        rp = np.asarray(rp, dtype=float) if rp is not None and np.shape(rp) == (len(t), 2) else None
        z = np.full(len(t), robot.settled_axle_height_m)
        translation = np.column_stack([pose[:, 0], pose[:, 1], z])
        quaternion = yaw_to_quaternion_xyzw(pose[:, 2], rp)
        w.vectors(base, t, "Transform3D", {"translation": translation, "quaternion": quaternion})
        # a team's robots are labelled (P1..PN, the evader); a pair's are not
        label = _label(name) if traj.n_pursuers > 1 else None
        w.static_components(base, _robot_body(robot, rgb, wireframe, label), whole=True)
        trail = np.column_stack([pose[:, 0], pose[:, 1], np.full(len(pose), TRAIL_HEIGHT_M)])
        w.static_components(f"world/{key}/{name}_trail", _trail_style(rgb))
        w.vectors(f"world/{key}/{name}_trail", t, "Points3D", {"positions": trail})
        w.static_components(f"world/{key}/{name}_trail", _path_strip(trail, rgb))


@functools.lru_cache(maxsize=64)
def _robot_body(
    robot: RobotSpec, rgb: tuple[int, ...], wireframe: bool, label: str | None
) -> tuple[tuple[rr.ComponentDescriptor, pa.Array], ...]:
    """Static Boxes3D (chassis, two wheels; m, at the ``robot``'s size) and the Arrows3D
    heading arrow of one robot in its frame: the same for every run of a robot, colour and
    model, so built once per process."""
    hx, hy, hz = robot.chassis_half_extents_m
    r = robot.wheel_radius_m
    half_track = 0.5 * robot.track_m
    fill = rr.components.FillMode.MajorWireframe if wireframe else rr.components.FillMode.Solid
    boxes = rr.Boxes3D(
        centers=[(0.0, 0.0, 0.05), (0.0, half_track, 0.0), (0.0, -half_track, 0.0)],
        half_sizes=[(hx, hy, hz), (r, 0.025, r), (r, 0.025, r)],
        colors=_rgba([rgb, (30, 30, 30), (30, 30, 30)]),
        fill_mode=fill,
        labels=[label, "", ""] if label is not None else None,
    )
    arrow = rr.Arrows3D(
        origins=[(0.0, 0.0, 2 * hz + 0.06)],
        vectors=[(HEADING_ARROW_M, 0.0, 0.0)],
        colors=_rgba([rgb]),
        radii=0.02,
    )
    return _static_components(boxes) + _static_components(arrow)


@functools.lru_cache(maxsize=64)
def _trail_style(rgb: tuple[int, ...]) -> tuple[tuple[rr.ComponentDescriptor, pa.Array], ...]:
    """Static Points3D colour and radius (m) of a robot's trail points."""
    return _static_components(rr.Points3D.from_fields(colors=_rgba([rgb]), radii=TRAIL_RADIUS_M))


def _path_strip(
    trail: np.ndarray, rgb: tuple[int, ...]
) -> tuple[tuple[rr.ComponentDescriptor, pa.Array], ...]:
    """Static LineStrips3D of a robot's whole path (N, 3) (m), faint, 0.01 m wide; the
    strip built as Arrow directly (what ``rr.LineStrips3D([trail])`` gives)."""
    desc = _descriptors("LineStrips3D")
    d, strips_type = desc["LineStrips3D:strips"]
    strip = _rows_of_vectors(trail, strips_type, one_row=True)
    return ((d, _one_row(strip)), *_strip_style(rgb))


@functools.lru_cache(maxsize=64)
def _strip_style(rgb: tuple[int, ...]) -> tuple[tuple[rr.ComponentDescriptor, pa.Array], ...]:
    """Static LineStrips3D colour (the role's, alpha 70) and radius (m) of a path."""
    comps = _static_components(rr.LineStrips3D([[[0.0] * 3]], colors=_rgba([[*rgb, 70]]),
                                               radii=0.01))  # fmt: skip
    return tuple(c for c in comps if c[0].component != "LineStrips3D:strips")


#: A team's further pursuers (P2..P8, issue 21): the pursuer's colour turned towards these
TEAM_TINTS = ((0, 114, 178), (0, 158, 115), (204, 121, 167), (230, 159, 0), (86, 180, 233),
              (240, 228, 66), (153, 153, 153))  # fmt: skip


def _robots(traj: Trajectory):
    """(entity name, pose series, RGB) of every robot of a run: the pursuer and the
    evader, then a team's further pursuers ``pursuer2``.. (pe_mujoco.spec.trajectory)."""
    out = [(C.PURSUER, traj.pursuer_pose, ROLE_RGB[C.PURSUER]),
           (C.EVADER, traj.evader_pose, ROLE_RGB[C.EVADER])]  # fmt: skip
    team = traj.extra.get("team_pursuer_pose")
    for i in range(1, traj.n_pursuers if team is not None else 1):
        tint = TEAM_TINTS[(i - 1) % len(TEAM_TINTS)]
        out.append((pursuer_key(C.PURSUER, i), team[:, i], tint))
    return out


def _label(name: str) -> str:
    """P1..PN for a team's pursuers, "evader"."""
    if name == C.EVADER:
        return name
    return "P" + (name[len(C.PURSUER) :] or "1")


def _log_events(w: _Batch, key: str, shade: int, scenario: Scenario, traj: Trajectory,
                block: Mapping[str, Any] | None) -> None:  # fmt: skip
    """The run's events, one Points3D entity ``world/M/events`` and one TextLog entity
    ``events/M``, rows in time order: the start (text), the capture / breach / end (a white
    marker 0.5 m above the pursuer and an INFO line), and each guarantee's first violation
    outside its bound (an orange marker 0.6 m up and a WARN line with the console's text).

    ``block`` is the run's ``guarantees`` block of summary.json (what the console printed);
    None computes it here (pe_mujoco.theory.guarantees.guarantees_block). One entity per
    kind, not one for the end and one for the violations: the 3D view and the event log
    show the same, at half the chunks.
    """
    from pe_mujoco.theory.guarantees import guarantees_block, verdict_line
    from pe_mujoco.theory.summary import theorem_bounds

    t = traj.t
    i = _end_index(traj)
    label = {"captured": "capture", "safety_breach": "safety breach"}.get(traj.status, traj.status)
    t_ev = float(t[i])
    p = np.asarray(traj.pursuer_pose, dtype=float)
    located = traj.capture_time if traj.captured else traj.breach_time
    if located is not None and abs(float(located) - t_ev) > 1e-9:
        # the event time located between samples (what summary.json reports), then the sample
        when = f"t = {float(located):.4f} s (sample at {t_ev:.3f} s: rho = {traj.rho[i]:.4f} m)"
    else:
        when = f"t = {t_ev:.4f} s, rho = {float(traj.rho[i]):.4f} m"
    times = [float(t[0]), t_ev]
    text = [f"{key}: start ({traj.role})", f"{key}: {label} at {when}"]
    level = ["INFO", "INFO"]
    mark_t = [t_ev]
    mark_xyz = [(p[i, 0], p[i, 1], 0.5)]
    mark_r, mark_rgb = [0.08], [_shade((255, 255, 255), shade)]
    mark_label = [f"{label} ({key}) t={t_ev:.2f} s"]

    if block is None:
        block = guarantees_block(scenario, traj, theorem_bounds(scenario))
    names = list(block.get("broken", ())) + list(block.get("exceeded", ()))
    names = [n for n in names if block["verdicts"][n]["first_violation_time"] is not None]
    if names:
        tv = np.array([block["verdicts"][n]["first_violation_time"] for n in names], float)
        times += tv.tolist()
        text += [verdict_line(key, n, block) for n in names]
        level += ["WARN"] * len(names)
        px, py = np.interp(tv, traj.t, p[:, 0]), np.interp(tv, traj.t, p[:, 1])
        mark_t += tv.tolist()
        mark_xyz += [(x, y, 0.6) for x, y in zip(px, py, strict=True)]
        mark_r += [0.1] * len(names)
        mark_rgb += [(255, 140, 0)] * len(names)
        mark_label += [_mark_label(block["verdicts"][n]) for n in names]
    # rows in time order (stable: at one time the end comes before a violation)
    o = np.argsort(mark_t, kind="stable")
    w.vectors(
        f"world/{key}/events",
        np.asarray(mark_t)[o],
        "Points3D",
        {
            "positions": np.asarray(mark_xyz, float)[o],
            "radii": np.asarray(mark_r, np.float32)[o],
            "colors": _packed_rgba(_rgba([mark_rgb[j] for j in o])),
            "labels": [mark_label[j] for j in o],
        },
    )
    o = np.argsort(times, kind="stable")
    w.columns(
        f"events/{key}",
        np.asarray(times)[o],
        rr.TextLog.columns(text=[text[j] for j in o], level=[level[j] for j in o]),
    )


def _mark_label(v: Mapping[str, Any]) -> str:
    if v["kind"] != "guarantee":
        return f"{v['label']} exceeded"
    words = {"assumption_failed": "broken (assumption failed)",
             "counterexample": "broken: COUNTEREXAMPLE"}  # fmt: skip
    return f"{v['label']} {words.get(v.get('outcome'), 'broken')}"


@functools.cache
def _role_rgb(role: str, variant: int = 0) -> tuple[int, ...]:
    """A role's colour; variant 1 lighter (a second component, e.g. the right wheel), 2 and
    3 darker (set points)."""
    rgb = np.asarray(ROLE_RGB[role], dtype=float)
    if variant % 2:
        rgb = rgb + 0.45 * (255.0 - rgb)
    if variant >= 2:
        rgb = 0.55 * rgb
    return tuple(int(round(c)) for c in rgb)


def _log_series(w: _Batch, key: str, shade: int, traj: Trajectory, scenario: Scenario) -> set[str]:
    """Polar errors, commands and the ``extra`` series of one run, one Scalars entity per
    panel (``plots/<panel>/<key>``, one series per component); returns the panels used."""
    t = traj.t
    n = len(t)
    sfx = f" ({key})"
    cols: dict[str, list[tuple[np.ndarray, str, list[int]]]] = {}

    def add(panel: str, values, name: str, rgb) -> None:
        cols.setdefault(panel, []).append(
            (np.asarray(values, float), name + sfx, _shade(rgb, shade))
        )

    add("range", traj.rho, "ρ", SERIES_RGB["rho"])
    if traj.n_pursuers > 1:  # a team: every pair's range, in its pursuer's colour
        for i in range(1, traj.n_pursuers):
            add("range", traj.extra["team_rho"][:, i], f"ρ P{i + 1}",
                TEAM_TINTS[(i - 1) % len(TEAM_TINTS)])  # fmt: skip
    add("angles", traj.delta, "δ", SERIES_RGB["delta"])
    add("angles", traj.gamma, "γ", SERIES_RGB["gamma"])
    reo = "γ̃" if traj.role == "pursuit" else "δ̃"
    add("angles", traj.reorientation_error, reo, SERIES_RGB["reorientation"])
    if traj.role == "evasion":
        add("angles", traj.phi, "φ = γ − π", SERIES_RGB["phi"])
    for role, cmd in ((C.PURSUER, traj.cmd_pursuer), (C.EVADER, traj.cmd_evader)):
        cmd = np.asarray(cmd, dtype=float)
        add("speed", cmd[:, 0], f"v {role}", _role_rgb(role))
        add("turn_rate", cmd[:, 1], f"ω {role}", _role_rgb(role))
    for name, values in traj.extra.items():
        if name.startswith("team_"):  # the team's stacked series: drawn per robot above
            continue
        values = np.asarray(values)
        if values.ndim not in (1, 2) or values.shape[0] != n:
            continue
        if not (np.issubdtype(values.dtype, np.number) or values.dtype == bool):
            continue
        values = values.astype(float).reshape(n, -1)
        k = values.shape[1]
        role = next((r for r in C.ROLES if name.startswith(f"{r}_")), None)
        short = name[len(role) + 1 :] if role else name
        if role is not None and short in EXTRA_PANELS:
            panel, suffix, comps = EXTRA_PANELS[short]
            comps = comps if len(comps) == k else tuple(f"{short}[{j}]" for j in range(k))
            for j in range(k):
                variant = j % 2 + (2 if suffix == "_cmd" else 0)
                add(panel, values[:, j], f"{role} {comps[j]}", _role_rgb(role, variant))
        else:
            for j in range(k):
                add("other", values[:, j], name if k == 1 else f"{name}[{j}]", (200, 200, 200))
    for panel, series in cols.items():
        w.scalars(
            f"plots/{panel}/{key}",
            t,
            np.column_stack([v for v, _, _ in series]),
            [name for _, name, _ in series],
            [rgb for _, _, rgb in series],
        )
    return set(cols)


def _log_bounds(w: _Batch, scenario: Scenario, trajectories: Mapping[str, Trajectory]) -> float:
    """The theorems' curves under plots/range/bounds; returns the range plot's top (m)."""
    longest = max(trajectories.values(), key=lambda tr: float(tr.t[-1]))
    t = np.asarray(longest.t, dtype=float)
    t0, t1 = float(t[0]), float(t[-1])
    peak = max(float(np.nanmax(tr.rho)) for tr in trajectories.values())
    top = peak
    report = scenario.conditions()
    note = "" if report is None or report.all_hold else " (conditions not met: not guaranteed)"
    curves = bound_curves(scenario, t)

    def fits(v: float) -> bool:
        return math.isfinite(v) and v <= OFF_SCALE_FACTOR * peak

    if "rho_bar" in curves:
        tb, yb = (np.asarray(a, dtype=float) for a in curves["rho_bar"])
        w.scalars(
            "plots/range/bounds/rho_bar",
            tb,
            yb,
            [f"ρ̄(t) majorant{note}"],
            [BOUND_RGB["rho_bar"]],
            1.0,
        )
        finite = yb[np.isfinite(yb)]
        if finite.size and fits(float(finite.max())):
            top = max(top, float(finite.max()))
    if "safety_lower" in curves:
        tb, yb = (np.asarray(a, dtype=float) for a in curves["safety_lower"])
        w.scalars(
            "plots/range/bounds/safety_lower",
            tb,
            yb,
            [f"ρ̲(t) safety lower bound{note}"],
            [BOUND_RGB["safety_lower"]],
            1.0,
        )
    levels: list[tuple[float, str, tuple[int, int, int]]] = []
    mrb = curves.get("max_range_bound")
    if mrb is not None and math.isfinite(float(mrb)):
        mrb = float(mrb)
        label = f"max-range bound {mrb:.4g} m{note}"
        levels.append((mrb, label, BOUND_RGB["max_range_bound"]))
        if fits(mrb):
            top = max(top, mrb)
    if "rho_min" in curves:
        rmin = float(curves["rho_min"])
        levels.append((rmin, f"ρ_min = {rmin:g} m", BOUND_RGB["rho_min"]))
    rc = float(scenario.capture_radius)
    levels.append((rc, f"capture radius {rc:g} m", BOUND_RGB["capture_radius"]))
    w.scalars(
        "plots/range/bounds/levels",
        np.array([t0, t1]),
        np.array([[v for v, _, _ in levels]] * 2),
        [name for _, name, _ in levels],
        [rgb for _, _, rgb in levels],
        1.0,
    )
    return top


@functools.cache
def _world_coordinates() -> tuple[tuple[rr.ComponentDescriptor, pa.Array], ...]:
    """Static ViewCoordinates of ``world`` (right-handed, z up), built once per process
    (~0.4 ms a time: rerun's enum conversion)."""
    return _static_components(rr.ViewCoordinates.RIGHT_HAND_Z_UP)


def _log_scene(w: _Batch, scenario: Scenario) -> None:
    """Static world: z-up coordinates and the low-friction floor patches, if any."""
    w.static_components("world", _world_coordinates(), whole=True)
    patches = []
    try:
        patches = list((scenario.mujoco or {}).get("low_friction_patches", ()))
    except AttributeError:  # a MujocoConfig instead of a table
        patches = list(getattr(scenario.mujoco, "low_friction_patches", ()))
    centers, halves = [], []
    for p in patches:
        if isinstance(p, Mapping):
            (cx, cy), (hx, hy) = p["center_xy"], p["half_size_xy"]
        elif hasattr(p, "center_xy"):
            (cx, cy), (hx, hy) = p.center_xy, p.half_size_xy
        else:
            cx, cy, hx, hy = (float(v) for v in list(p)[:4])
        centers.append((cx, cy, 0.001))
        halves.append((hx, hy, 0.001))
    if centers:
        w.static(
            "world/low_friction_patches",
            rr.Boxes3D(centers=centers, half_sizes=halves, colors=[(150, 215, 240, 120)]),
        )


#: The range plot's y axis spans [0, this x the range top] (:func:`build_blueprint`).
RANGE_AXIS_MARGIN = 1.08


def build_blueprint(
    scenario: Scenario,
    panels: Iterable[str] = ("range", "angles", "speed", "turn_rate"),
    range_top: float | None = None,
) -> rrb.Blueprint:
    """Layout: the 3D arena (with trails from t = 0 to the cursor) left, range and angles
    right, the commands and the MuJoCo series (wheels, saturation, slip, tilt) in tabs below
    them, the event log under the 3D view; the time panel on ``sim_time``. The range plot's
    y axis spans [0, 1.08 ``range_top``] (m) so that far-off bounds do not flatten the data.

    View properties are kept to those the defaults do not give (each costs ~0.2 ms to send).
    :func:`record_run` sends the same layout through :func:`_replayed_blueprint`.
    """
    return _layout(scenario.name, panels, range_top)[0]


def _range_axis(range_top: float | None) -> rrb.ScalarAxis | None:
    """The range plot's y axis, [0, RANGE_AXIS_MARGIN ``range_top``] (m), or None."""
    if range_top is None or not range_top > 0:
        return None
    return rrb.ScalarAxis(range=(0.0, RANGE_AXIS_MARGIN * range_top))


def _layout(
    name: str, panels: Iterable[str], range_top: float | None
) -> tuple[rrb.Blueprint, rrb.TimeSeriesView]:
    """:func:`build_blueprint` of scenario ``name``, and its range view."""
    trail_range = rrb.VisibleTimeRange(
        TIMELINE,
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0),
    )
    view3d = rrb.Spatial3DView(origin="world", name=f"{name}: arena", time_ranges=[trail_range])
    panels = set(panels)
    titles = dict(PANELS)

    def series(panel: str) -> rrb.TimeSeriesView:
        kw: dict[str, Any] = {}
        axis = _range_axis(range_top) if panel == "range" else None
        if axis is not None:
            kw["axis_y"] = axis
        return rrb.TimeSeriesView(origin=f"plots/{panel}", name=titles[panel], **kw)

    lower = [series(n) for n, _ in PANELS if n in panels and n not in ("range", "angles")]
    range_view = series("range")
    right: list[Any] = [range_view, series("angles")]
    if lower:
        right.append(rrb.Tabs(*lower, name="commands and wheels"))
    left = rrb.Vertical(
        view3d,
        rrb.TextLogView(origin="events", name="events"),
        row_shares=[5.0, 1.0],
    )
    blueprint = rrb.Blueprint(
        rrb.Horizontal(left, rrb.Vertical(*right), column_shares=[3.0, 2.0]),
        rrb.TimePanel(timeline=TIMELINE),
    )
    return blueprint, range_view


class _Capture:
    """Stands in for the blueprint stream rerun logs a blueprint's parts to: keeps the
    (entity path, archetype) rows (rerun.blueprint.api, ``_log_to_stream``)."""

    def __init__(self) -> None:
        self.rows: list[tuple[str, Any]] = []

    def set_time(self, *args: Any, **kwargs: Any) -> None:
        pass

    def log(self, path: str, entity: Any, **kwargs: Any) -> None:
        self.rows.append((path, entity))


class _Replayed:
    """A blueprint as rerun chunks (rerun's BlueprintLike protocol: ``to_blueprint`` and
    ``_log_to_stream``, for ``RecordingStream.send_blueprint``): ``chunks``, made once per
    process and sent as they are (so with the same row and chunk ids in every file of the
    process: ids are unique per store, and each file's blueprint is its own store), and
    ``rows`` of (entity path, components as (descriptor, one-row Arrow array)), made into
    chunks per recording. All at ``blueprint`` = 0, the time rerun's own blueprints are
    logged at."""

    def __init__(
        self,
        chunks: Iterable[Any] = (),
        rows: Iterable[tuple[str, Iterable[tuple[Any, pa.Array]]]] = (),
    ) -> None:
        self.chunks = list(chunks)
        self.rows = list(rows)

    def to_blueprint(self) -> _Replayed:
        return self

    def _log_to_stream(self, stream: Any) -> None:
        stream.send_chunks(self.chunks + _blueprint_chunks_of(self.rows))


def _blueprint_chunks_of(rows: Iterable[tuple[str, Iterable[tuple[Any, pa.Array]]]]) -> list:
    """Blueprint ``rows`` (entity path, components) as rerun chunks (one per entity) at
    ``blueprint`` = 0, from one record batch."""
    from rerun.chunk import Chunk

    fields, arrays = [], []
    for path, components in rows:
        entity = _entity(path)
        for desc, arr in components:
            fields.append(_field(entity, desc, arr.type))
            arrays.append(arr)
    if not fields:
        return []
    meta = {b"rerun:kind": b"index", b"rerun:index_name": BLUEPRINT_TIMELINE.encode()}
    index = pa.field(BLUEPRINT_TIMELINE, pa.int64(), metadata=meta)
    batch = pa.RecordBatch.from_arrays(
        [pa.array([0], pa.int64()), *arrays], schema=pa.schema([index, *fields])
    )
    return Chunk.from_record_batch(batch, index=BLUEPRINT_TIMELINE)


#: The timeline of a blueprint's rows (rerun.blueprint.api.create_in_memory_blueprint).
BLUEPRINT_TIMELINE = "blueprint"


@functools.lru_cache(maxsize=32)
def _blueprint_rows(
    name: str, panels: frozenset[str]
) -> tuple[tuple[tuple[str, tuple[tuple[Any, pa.Array], ...]], ...], str]:
    """The rows of scenario ``name``'s layout with ``panels``, built and converted to Arrow
    by rerun's blueprint classes once per process, with a placeholder range axis, and that
    axis's entity path."""
    blueprint, range_view = _layout(name, panels, 1.0)
    capture = _Capture()
    blueprint._log_to_stream(capture)
    prefix = range_view.blueprint_path() + "/"
    axis_path = next(
        p for p, a in capture.rows if p.startswith(prefix) and isinstance(a, rrb.ScalarAxis)
    )
    return tuple((p, _static_components(a)) for p, a in capture.rows), axis_path


@functools.lru_cache(maxsize=32)
def _blueprint_chunks(name: str, panels: frozenset[str]) -> tuple[tuple[Any, ...], str]:
    """:func:`_blueprint_rows` but the range axis's, as rerun chunks made once per process
    (their conversion, ~0.6 ms, is most of what a blueprint costs the caller's thread), and
    the axis's entity path."""
    rows, axis_path = _blueprint_rows(name, panels)
    return tuple(_blueprint_chunks_of(r for r in rows if r[0] != axis_path)), axis_path


def _replayed_blueprint(
    scenario: Scenario, panels: Iterable[str], range_top: float | None
) -> _Replayed:
    """:func:`build_blueprint`'s layout from the cached chunks, the run's range axis put in
    (the one part that depends on the data)."""
    chunks, axis_path = _blueprint_chunks(scenario.name, frozenset(panels))
    axis = _range_axis(range_top)
    rows = [(axis_path, _static_components(axis))] if axis is not None else []
    return _Replayed(chunks, rows)


# --- public API -----------------------------------------------------------------------
def warm() -> None:
    """Pay now what a process's first recording pays besides its own work: pyarrow's first
    conversion, which imports pandas where it is installed (the dev install: nevergrad
    pulls it in; ~0.4 s here), and rerun's archetype templates (:func:`_descriptors`).
    ``pe-mujoco reproduce`` calls it once before its worker processes fork, so they share
    it and each case's recording time is the recording's own."""
    pa.array(np.zeros(1))
    for archetype in _TEMPLATES:
        _descriptors(archetype)
    _world_coordinates()


def check_recording_path(path: str | Path) -> None:
    """One-line :class:`UserError` for a recording path rerun would refuse after the run: a
    folder, or a name not ending in ``.rrd``."""
    p = Path(path)
    if p.is_dir():
        raise UserError(f"--rrd {str(p)!r} is a directory: allowed an .rrd file")
    if p.suffix.lower() != ".rrd":
        raise UserError(f"--rrd {str(p)!r}: allowed a file ending in .rrd")


def record_run(
    scenario: Scenario,
    trajectories: Mapping[str, Trajectory] | Trajectory,
    path: str | Path,
    *,
    recording_id: str | None = None,
    blueprint: bool = True,
    guarantees: Mapping[str, Mapping[str, Any] | None] | None = None,
) -> Path:
    """Write a rerun recording of one scenario's run(s) to ``path`` (.rrd); returns the path.

    Args:
        scenario: the scenario that produced the trajectories (bounds, names, patches).
        trajectories: ``{model: Trajectory}`` (e.g. ``{"kinematic": ..., "mujoco": ...}``);
            each model key gets its own entity paths (module docstring). A bare Trajectory
            is taken as ``{traj.meta.get("model", "run"): traj}``.
        path: output file; its folder is created.
        recording_id: rerun recording id (default: a fresh UUID).
        blueprint: send the default layout with the recording.
        guarantees: ``{model: the guarantees block of its summary.json}`` where the caller
            has it (``pe-mujoco run``, reproduce): the verdict markers then say what the
            console said, and the run is not judged a second time.
            A model missing from it, or None, is judged here.

    Open it with ``pe-mujoco view FILE.rrd`` (or ``rerun FILE.rrd``).
    """
    if isinstance(trajectories, Trajectory):
        trajectories = {str(trajectories.meta.get("model", "run")): trajectories}
    if not trajectories:
        raise ValueError("trajectories must hold at least one Trajectory")
    for key in trajectories:
        if not key or "/" in key or key in ("bounds",):
            raise ValueError(f"model key {key!r}: must be a non-empty name without '/'")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the stream and its file sink first: rerun starts its threads while the parts are built
    rec = _open(path, recording_id)
    try:
        parts = recording_parts(scenario, trajectories, guarantees=guarantees, blueprint=blueprint)
        _send(rec, parts)
    finally:
        rec.disconnect()
    return path


def recording_parts(
    scenario: Scenario,
    trajectories: Mapping[str, Trajectory],
    *,
    guarantees: Mapping[str, Mapping[str, Any] | None] | None = None,
    blueprint: bool = True,
) -> tuple[str, _Batch, _Replayed | None]:
    """What :func:`record_run` writes, built: (the recording's name, a :class:`_Batch` of
    its data, whose ``chunks()`` makes the rerun chunks, its blueprint or None). The
    caller's work (the chunks made when sent, after the blueprint, so that rerun encodes
    the blueprint meanwhile); :func:`write_parts` is rerun's."""
    w = _Batch()
    _log_scene(w, scenario)
    order = _model_order(trajectories)
    panels: set[str] = set()
    for key, traj in trajectories.items():
        _log_robots(w, key, order[key], traj, scenario.mujoco.robot_spec)
        panels |= _log_series(w, key, order[key], traj, scenario)
        _log_events(w, key, order[key], scenario, traj, (guarantees or {}).get(key))
    top = _log_bounds(w, scenario, trajectories)
    bp = _replayed_blueprint(scenario, panels, top) if blueprint else None
    return f"{scenario.name} ({', '.join(trajectories)})", w, bp


def write_parts(path: Path, parts: tuple[str, Any, Any], recording_id: str | None = None) -> None:
    """:func:`recording_parts`' parts to the .rrd file ``path``: rerun's whole part of a
    recording (its stream and file sink, their threads, encoding, compression, footer)."""
    rec = _open(path, recording_id)
    try:
        _send(rec, parts)
    finally:
        rec.disconnect()


def _open(path: Path, recording_id: str | None) -> rr.RecordingStream:
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id or uuid.uuid4().hex)
    rec.save(path)
    return rec


def _send(rec: rr.RecordingStream, parts: tuple[str, Any, Any]) -> None:
    """The name, the blueprint (its own store), then the chunks."""
    name, batch, blueprint = parts
    rec.send_recording_name(name)
    if blueprint is not None:
        rec.send_blueprint(blueprint)
    rec.send_chunks(batch.chunks())


def read_recording(path: str | Path, prefix: str = "") -> dict[str, dict[str, np.ndarray]]:
    """Temporal data of an .rrd, by entity path: ``{entity: {column: array}}``.

    Reads with rerun's own reader (``rerun.chunk.RrdReader``, first recording store). Each
    entity's dict holds ``"sim_time"`` (s, float) and one array per component column
    (``"Scalars:scalars"``, ``"Transform3D:translation"``, ...), rows sorted by time, one
    row per sample (a row's list of values stacked: Scalars give (N, k)). Static data is left
    out. ``prefix`` keeps only entities whose path starts with it (e.g. ``"/plots/range"``).
    """
    from rerun.chunk import RrdReader

    parts: dict[str, dict[str, list[np.ndarray]]] = {}
    for chunk in RrdReader(Path(path)).stream().to_chunks():
        if chunk.is_static or TIMELINE not in chunk.timeline_names:
            continue
        entity = chunk.entity_path
        if not entity.startswith(prefix):
            continue
        batch = chunk.to_record_batch()
        cols = parts.setdefault(entity, {})
        for field in batch.schema:
            name = field.name
            kind = (field.metadata or {}).get(b"rerun:kind", b"")
            if kind == b"control" or (kind == b"index" and name != TIMELINE):
                continue
            col = batch.column(name)
            if name == TIMELINE:
                values = col.cast("int64").to_numpy() * 1e-9
            else:
                values = _column_values(col.to_pylist())
            cols.setdefault(name, []).append(values)
    out: dict[str, dict[str, np.ndarray]] = {}
    for entity, cols in parts.items():
        merged = {k: np.concatenate(v) for k, v in cols.items() if v}
        order = np.argsort(merged[TIMELINE], kind="stable")
        out[entity] = {k: v[order] for k, v in merged.items()}
    return out


def _column_values(rows: list) -> np.ndarray:
    """A component column's rows as an array: numbers as float (N, k) or (N, d) where each
    row holds one d-vector (a pose's translation), anything else as an object array."""
    try:
        values = np.array([np.asarray(v, dtype=float) for v in rows])
    except (TypeError, ValueError):
        return np.array(rows, dtype=object)
    if values.ndim == 3 and values.shape[1] == 1:
        values = values[:, 0, :]
    return values
