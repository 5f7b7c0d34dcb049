"""The results table ``DIR/results.csv``: appended row by row, resumable, read back as
columns, converted to Parquet."""

from __future__ import annotations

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

from pe_mujoco.spec.scenarios import ScenarioError
from pe_mujoco.studies.sweep.rows import _BOOL_COLUMNS, _INT_COLUMNS, _STR_COLUMNS


class ResultsTable:
    """``DIR/results.csv``: appended row by row, resumable (see module docstring)."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = Path(path)
        self.columns = columns
        self.done: set[str] = set()
        self.write_seconds = 0.0
        self._warm = False

        if self.path.exists() and not os.access(self.path, os.W_OK):
            raise ScenarioError(
                f"{self.path} is not writable: allowed a writable results table "
                "(chmod u+w it), or another --out folder"
            )
        if not (self.path.exists() and self._recover()):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(columns)

    def _recover(self) -> bool:
        """Read the finished episodes of an existing table; False if it holds no complete
        header (empty, or torn while the header was written), so it is started afresh.
        A table whose columns are this spec's in another order (grid keys reordered) is
        continued in its own order."""
        raw = self.path.read_bytes()
        if b"\n" not in raw:
            return False
        if not raw.endswith(b"\n"):  # torn last line of a killed run
            raw = raw[: raw.rfind(b"\n") + 1]
            with open(self.path, "wb") as f:
                f.write(raw)
        reader = csv.reader(io.StringIO(raw.decode()))
        header = next(reader, None)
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
        for row in reader:
            if len(row) == len(self.columns):
                self.done.add(row[i])
        return True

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
        rows = list(rows)
        text = _csv_rows(rows, self.columns)
        self.done.update(r["episode_id"] for r in rows)
        with open(self.path, "a", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        self.write_seconds += time.perf_counter() - t0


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
    """:func:`read_results` row by row with the csv module (the reference semantics)."""
    with open(p, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None) or []
        rows = [r for r in reader if len(r) == len(header)]
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        vals = [r[j] for r in rows]
        if name in _STR_COLUMNS:
            cols[name] = np.array(vals, dtype=object)
        elif name in _BOOL_COLUMNS:
            cols[name] = np.array([v == "true" for v in vals], dtype=bool)
        elif name in _INT_COLUMNS:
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
        if name in _STR_COLUMNS or name.startswith("p:"):
            types[name] = pa.string()
        elif name in _BOOL_COLUMNS:
            types[name] = pa.bool_()
        elif name in _INT_COLUMNS:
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
        if name in _BOOL_COLUMNS:
            cols[name] = np.array(col.fill_null(False).to_numpy(zero_copy_only=False), dtype=bool)
        elif name in _INT_COLUMNS:
            cols[name] = np.array(col.fill_null(-1).to_numpy(zero_copy_only=False), dtype=int)
        elif name in _STR_COLUMNS:
            cols[name] = np.array(col.to_pylist(), dtype=object)
        elif name.startswith("p:"):
            vals = col.to_pylist()
            try:
                cols[name] = np.array([float(v) if v else math.nan for v in vals])
            except ValueError:
                cols[name] = np.array(vals, dtype=object)
        else:
            cols[name] = np.array(col.to_numpy(zero_copy_only=False), dtype=float)
    return cols


def write_parquet(directory: str | Path) -> Path | None:
    """``DIR/results.parquet`` from ``DIR/results.csv`` (None without pyarrow)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    cols = read_results(directory)
    table = pa.table({k: (v.astype(str) if v.dtype == object else v) for k, v in cols.items()})
    out = Path(directory) / "results.parquet"
    pq.write_table(table, out)
    return out
