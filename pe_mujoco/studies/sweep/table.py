"""The results table ``DIR/results.csv``: appended row by row, resumable, read back as
columns, converted to Parquet."""

from __future__ import annotations

import contextlib
import csv
import io
import math
import operator
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.files import atomic_output, atomic_write, is_disk_full
from pe_mujoco.spec.scenarios import ScenarioError
from pe_mujoco.studies.guard import STAMP_COLUMNS
from pe_mujoco.studies.sweep.rows import (
    _BOOL_COLUMNS,
    _INT_COLUMNS,
    _STR_COLUMNS,
    METRIC_COLUMNS,
    PARAM_COLUMNS,
)

#: The known float columns; the others of fixed kind are in rows.py's sets, the guard's stamps
#: are text and ``p:<key>`` columns have none. A table passes ``kinds`` for columns of its own.
_FLOAT_COLUMNS = (
    (set(PARAM_COLUMNS) | set(METRIC_COLUMNS)) - _STR_COLUMNS - _BOOL_COLUMNS - _INT_COLUMNS
)


def column_kind(name: str, kinds: dict[str, str] | None = None) -> str | None:
    """ "str", "bool", "int" or "float" for a column of fixed kind; None for one without (a
    swept ``p:<key>``: read as floats where every cell parses, else as text)."""
    if kinds and name in kinds:
        return kinds[name]
    if name in _STR_COLUMNS or name in STAMP_COLUMNS:
        return "str"
    if name in _BOOL_COLUMNS:
        return "bool"
    if name in _INT_COLUMNS:
        return "int"
    if name in _FLOAT_COLUMNS:
        return "float"
    return None


_BOOL_CELLS = frozenset(("true", "false", "True", "False", ""))


def _row_checker(header: list[str], kinds: dict[str, str] | None):
    """A function: row -> True where every cell of fixed kind parses as that kind."""
    floats = [j for j, c in enumerate(header) if column_kind(c, kinds) == "float"]
    ints = [j for j, c in enumerate(header) if column_kind(c, kinds) == "int"]
    bools = [j for j, c in enumerate(header) if column_kind(c, kinds) == "bool"]
    n = len(header)

    def ok(row: list[str]) -> bool:
        if len(row) != n:
            return False
        try:
            for j in floats:
                if row[j]:
                    float(row[j])
            for j in ints:
                if row[j]:
                    int(row[j])
        except ValueError:
            return False
        return all(row[j] in _BOOL_CELLS for j in bools)

    return ok


class DiskFull(UserError):
    """The disk filled up while a table was written: what was kept is in the message."""


class ResultsTable:
    """``DIR/results.csv``: appended row by row, resumable.

    Appends are fsynced after each call (one finished task's rows), so a crash loses at most
    the task being written, which shows as a torn last line. Opening an existing table reads
    its finished episodes; a torn line, a row whose cell does not parse as its column's kind
    (a float cell ``1.2.3``) and a repeated episode are not done: the table is rewritten
    without them (write a temporary, fsync, rename: a crash or a full disk during the repair
    leaves the old table whole) and they run again. ``stamp`` holds columns of the same value
    in every row (the guard's spec hash and provenance, :mod:`pe_mujoco.studies.guard`);
    ``kinds`` fixes the kind of columns of the caller's own (see :func:`column_kind`). A full
    disk is one line (:class:`DiskFull`) naming the table and the rows kept, the partial write
    truncated away.
    """

    def __init__(
        self,
        path: Path,
        columns: list[str],
        stamp: dict[str, str] | None = None,
        kinds: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.stamp = dict(stamp or {})
        self.columns = list(columns) + [c for c in self.stamp if c not in columns]
        self.kinds = kinds
        self.done: set[str] = set()
        self.spec_hash_of: dict[str, str] = {}  # episode id -> the spec_hash of its row
        self.n_dropped = 0  # torn, corrupt or repeated rows dropped when the table was opened
        self.write_seconds = 0.0
        self._warm = False

        if self.path.exists() and not os.access(self.path, os.W_OK):
            raise ScenarioError(
                f"{self.path} is not writable: allowed a writable results table "
                "(chmod u+w it), or another --out folder"
            )
        if not (self.path.exists() and self._recover()):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._rewrite(_csv_line(self.columns))

    def _rewrite(self, text: str) -> None:
        try:
            atomic_write(self.path, text)
        except OSError as e:
            if is_disk_full(e):
                raise DiskFull(
                    f"{self.path.parent}: the disk is full while rewriting {self.path.name} "
                    f"(the table is kept as it was, {len(self.done)} finished rows): free some "
                    "space, then run the same command again"
                ) from None
            raise

    def _recover(self) -> bool:
        """Read the finished episodes of an existing table; False if it holds no complete
        header (empty, or torn while the header was written), so it is started afresh.
        A table whose columns are this spec's in another order (grid keys reordered) is
        continued in its own order. Rows that are not done (class docstring) are dropped
        by an atomic rewrite."""
        raw = self.path.read_bytes()
        if b"\n" not in raw:
            return False
        torn = not raw.endswith(b"\n")  # torn last line of a killed run
        if torn:
            raw = raw[: raw.rfind(b"\n") + 1]
        lines = _RawLines(raw.decode(errors="replace"))
        reader = csv.reader(lines)
        header = next(reader, None)
        head = lines.take()
        if header is None or sorted(header) != sorted(self.columns):
            extra = sorted(set(header or []) - set(self.columns))
            missing = sorted(set(self.columns) - set(header or []))
            raise ScenarioError(
                f"{self.path}: its columns differ from this spec's (only in the table: "
                f"{', '.join(extra) or '-'}; only in the spec: {', '.join(missing) or '-'}): "
                "allowed the same swept keys to resume or extend, or another --out folder"
            )
        self.columns = header
        i = self.columns.index("episode_id")
        ok = _row_checker(header, self.kinds)
        h = header.index("spec_hash") if "spec_hash" in header else None
        keep: list[str] = []  # the rows kept, byte for byte
        for row in reader:
            line = lines.take()
            if ok(row) and row[i] not in self.done:
                self.done.add(row[i])
                if h is not None:
                    self.spec_hash_of[row[i]] = row[h]
                keep.append(line)
            else:
                self.n_dropped += 1
        if torn or self.n_dropped:
            self.n_dropped += torn
            self._rewrite(head + "".join(keep))
        return True

    def count_done(self, spec_hash: str | None) -> int:
        """Finished rows written by the spec of ``spec_hash`` (all rows for None): what an
        ``--extend`` has left to run is its own spec's episodes less these."""
        if spec_hash is None or not self.spec_hash_of:
            return len(self.done)
        return sum(1 for e in self.done if self.spec_hash_of.get(e) == spec_hash)

    def remove(self, episode_ids: set[str]) -> int:
        """Drop the rows of ``episode_ids`` (atomic rewrite): ``--retry-failed`` replaces
        failed rows rather than adding to them. Returns how many rows went."""
        if not episode_ids & self.done:
            return 0
        lines = _RawLines(self.path.read_text())
        reader = csv.reader(lines)
        i = next(reader).index("episode_id")
        keep = [lines.take()]
        for row in reader:
            line = lines.take()
            if row[i] not in episode_ids:
                keep.append(line)
        n = len(self.done & episode_ids)
        self._rewrite("".join(keep))
        self.done -= episode_ids
        return n

    def _warm_up(self) -> None:
        """pyarrow formats the rows (see _csv_rows); its one-off import (pandas with it) and
        the first-call set-up of each column kind (~0.3-0.8 s together on this machine) are
        paid once per sweep, at the first append: the parent is idle then, waiting for the
        workers, rather than before they start. Not counted in write_seconds, which measures
        what writing rows costs."""
        kinds = (0.0, True, 0, "")
        _csv_rows([{c: kinds[i % 4] for i, c in enumerate(self.columns)}], self.columns)
        self._warm = True

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        if not self._warm:
            self._warm_up()
        t0 = time.perf_counter()
        rows = [{**r, **self.stamp} for r in rows] if self.stamp else list(rows)
        text = _csv_rows(rows, self.columns)
        with open(self.path, "a", newline="") as f:
            size = f.tell()
            try:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            except OSError as e:
                if not is_disk_full(e):
                    raise
                with contextlib.suppress(OSError):
                    os.truncate(self.path, size)  # no partial line left behind
                raise DiskFull(
                    f"{self.path.parent}: the disk is full while writing {self.path.name}: "
                    f"{len(self.done)} finished rows kept, the last {len(rows)} not written "
                    "(they run again): free some space, then run the same command again"
                ) from None
        self.done.update(r["episode_id"] for r in rows)
        if "spec_hash" in self.stamp:
            self.spec_hash_of.update((r["episode_id"], self.stamp["spec_hash"]) for r in rows)
        self.write_seconds += time.perf_counter() - t0


def _csv_line(row: list[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf).writerow(row)
    return buf.getvalue()


class _RawLines:
    """The lines of ``text`` for csv.reader, keeping the raw text of each row read (a row
    with a quoted newline spans lines): a rewrite keeps the rows byte for byte."""

    def __init__(self, text: str) -> None:
        self._it = iter(io.StringIO(text, newline=""))
        self._buf: list[str] = []

    def __iter__(self):
        return self

    def __next__(self) -> str:
        line = next(self._it)
        self._buf.append(line)
        return line

    def take(self) -> str:
        out = "".join(self._buf)
        self._buf.clear()
        return out


def _csv_rows(rows: list[dict[str, Any]], columns: list[str]) -> str:
    """CSV text (no header) of ``rows``, column by column.

    Typed columns (all floats, all bools, all ints) go through pyarrow's vectorised CSV
    writer, NaN as an empty cell, bools as true/false; anything else is formatted by
    :func:`_cell`. Formatting row by row in Python cost ~3 % of a 10,000-episode kinematic
    sweep; this keeps writing under 1 %.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv

    try:  # column by column through one transpose (each row has every column)
        by_column = list(zip(*map(operator.itemgetter(*columns), rows), strict=True))
    except KeyError:  # a row without some column: "" there
        by_column = [[r.get(c, "") for r in rows] for c in columns]
    if not rows:
        by_column = [[] for _ in columns]
    arrays = []
    for vals in map(list, by_column):
        kinds = set(map(type, vals))
        if kinds == {float}:  # NaN as null: a mask is cheaper than from_pandas's scan
            x = np.array(vals, dtype=float)
            arrays.append(pa.array(x, mask=np.isnan(x)))
        elif kinds == {bool}:
            arrays.append(pa.array(vals, type=pa.bool_()))
        elif kinds == {int}:
            arrays.append(pa.array(vals, type=pa.int64()))
        else:
            arrays.append(pa.array(_column_cells(vals), type=pa.string()))
    buf = io.BytesIO()
    table = pa.Table.from_arrays(arrays, names=columns)
    pacsv.write_csv(table, buf, pacsv.WriteOptions(include_header=False))
    return buf.getvalue().decode()


def _column_cells(vals: list) -> list[str]:
    if all(type(v) is float for v in vals):
        return [repr(v) if v == v else "" for v in vals]
    if all(type(v) is str for v in vals):
        return vals
    return [_cell(v) for v in vals]


def _cell(v) -> str:
    t = type(v)
    if t is float:
        return repr(v) if v == v else ""
    if t is str:
        return v
    if t is bool:
        return "true" if v else "false"
    if isinstance(v, float | np.floating):
        return repr(float(v)) if v == v else ""
    return str(v)


def read_results(path: str | Path) -> dict[str, np.ndarray]:
    """A results table (``DIR`` or its ``results.csv``) as {column: numpy array}: floats
    (NaN for empty), bools, ints, strings."""
    p = Path(path)
    if p.is_dir():
        p = p / "results.csv"
    if not p.is_file():
        raise ScenarioError(f"no results table at {str(p)!r}: run 'pe-mujoco sweep' first")
    try:
        return _read_arrow(p)
    except Exception:  # noqa: BLE001 - anything pyarrow refuses: the reference reader decides
        return _read_python(p)


def _read_python(p: Path) -> dict[str, np.ndarray]:
    """:func:`read_results` row by row with the csv module (the reference semantics): a
    torn row, or one with a cell that does not parse as its column's kind, is left out (it
    is not done: the next run of the sweep reruns it), so each column keeps its kind."""
    with open(p, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None) or []
        ok = _row_checker(header, None)
        rows = [r for r in reader if ok(r)]
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        vals = [r[j] for r in rows]
        kind = column_kind(name)
        if kind == "str":
            cols[name] = np.array(vals, dtype=object)
        elif kind == "bool":
            cols[name] = np.array([v == "true" for v in vals], dtype=bool)
        elif kind == "int":
            cols[name] = np.array([int(v) if v else -1 for v in vals], dtype=int)
        else:
            try:
                cols[name] = np.array([float(v) if v else math.nan for v in vals])
            except ValueError:
                cols[name] = np.array(vals, dtype=object)
    return cols


def _read_arrow(p: Path) -> dict[str, np.ndarray]:
    """:func:`_read_python`'s columns through pyarrow's CSV reader, ~20x faster (a sweep
    converts its whole table to Parquet when it ends): known columns parsed to their type,
    swept-parameter columns (``p:...``) as text then float where every cell parses, as there;
    rows of the wrong length (a torn line) skipped, as there."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    with open(p, newline="") as f:
        header = next(csv.reader(f), None) or []
    types: dict[str, Any] = {}
    for name in header:
        kind = column_kind(name)
        if kind == "str" or kind is None:
            types[name] = pa.string()
        elif kind == "bool":
            types[name] = pa.bool_()
        elif kind == "int":
            types[name] = pa.int64()
        else:
            types[name] = pa.float64()
    table = pacsv.read_csv(
        p,
        parse_options=pacsv.ParseOptions(
            newlines_in_values=True, invalid_row_handler=lambda row: "skip"
        ),
        convert_options=pacsv.ConvertOptions(
            column_types=types,
            strings_can_be_null=False,
            true_values=["true"],
            false_values=["false"],
        ),
    )
    if table.column_names != header:
        raise ValueError("columns differ from the header")
    cols: dict[str, np.ndarray] = {}
    for name in header:
        col = table.column(name)
        kind = column_kind(name)
        if kind == "bool":
            cols[name] = np.array(col.fill_null(False).to_numpy(zero_copy_only=False), dtype=bool)
        elif kind == "int":
            cols[name] = np.array(col.fill_null(-1).to_numpy(zero_copy_only=False), dtype=int)
        elif kind == "str":
            cols[name] = np.array(col.to_pylist(), dtype=object)
        elif kind is None:
            vals = col.to_pylist()
            try:
                cols[name] = np.array([float(v) if v else math.nan for v in vals])
            except ValueError:
                cols[name] = np.array(vals, dtype=object)
        else:
            cols[name] = np.array(col.to_numpy(zero_copy_only=False), dtype=float)
    return cols


def write_parquet(directory: str | Path, cols: dict[str, np.ndarray] | None = None) -> Path | None:
    """``DIR/results.parquet`` from ``DIR/results.csv`` (None without pyarrow), written
    atomically; columns of fixed kind keep it (:func:`column_kind`). ``cols``: the table
    already read (:func:`read_results`)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    cols = read_results(directory) if cols is None else cols
    table = pa.table({k: (v.astype(str) if v.dtype == object else v) for k, v in cols.items()})
    out = Path(directory) / "results.parquet"
    try:
        with atomic_output(out) as tmp:
            pq.write_table(table, tmp)
    except OSError as e:
        if not is_disk_full(e):
            raise
        raise DiskFull(
            f"{Path(directory)}: the disk is full while writing results.parquet (not written; "
            f"results.csv holds all {len(table)} rows): free some space, then run the same "
            "command again"
        ) from None
    return out
