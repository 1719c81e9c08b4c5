"""Read demonstrations from CSV (or TSV) text.

Format: one header row naming the columns; a time column; numeric dimension columns; ``#``
comment lines and blank lines anywhere; comma or tab separated (sniffed from the header).
An optional ``demo`` column splits one file into several demonstrations (rows grouped by its
value, in order of first appearance; rows need not be contiguous).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Sequence

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, UsageError
from dmpctl.io.common import (
    POSE_NAMES,
    POSE_UNITS,
    PathOrStream,
    kind_of_names,
    load_source,
    sha256_of,
)

#: Time column names looked for (case-insensitive) when ``time_column`` is not given.
TIME_COLUMNS = ("t", "time", "timestamp")
#: Divisor that turns a time in the given unit into seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e3, "us": 1e6, "µs": 1e6, "ns": 1e9}
DEMO_COLUMN = "demo"
_HEX = re.compile(r"[+-]?0[xX]")  # a hexadecimal float such as 0x1p3


class Table:
    """A parsed CSV: header names, rows of stripped cells and their 1-based line numbers."""

    __slots__ = ("name", "header", "rows", "lines", "delimiter")

    def __init__(self, name, header, rows, lines, delimiter):
        self.name: str = name
        self.header: list[str] = header
        self.rows: list[list[str]] = rows
        self.lines: list[int] = lines
        self.delimiter: str = delimiter

    def column(self, j: int) -> list[str]:
        return [r[j] for r in self.rows]


def decode_text(data: bytes | str, name: str) -> str:
    """UTF-8 (BOM tolerated) bytes to text; DataError naming the first bad byte."""
    if isinstance(data, str):
        return data
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise DataError(
            f"{name}: not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}); "
            "is this a CSV file?"
        ) from None


def parse_table(text: str, name: str, delimiter: str | None = None) -> Table:
    """Split CSV text into header and rows, skipping comments and blank lines.

    Raises DataError for an empty file, a header-only file, a missing header, NUL bytes,
    bad quoting and rows with the wrong number of fields, naming ``name:line``.
    """
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise DataError(f"{name}:{line}: contains a NUL byte; is this a text file?")
    kept = [
        (i + 1, s)
        for i, s in enumerate(text.splitlines())
        if s.strip() and not s.lstrip().startswith("#")
    ]
    if not kept:
        raise DataError(f"{name}: empty file")
    first = kept[0][1]
    if delimiter is None:
        delimiter = "\t" if first.count("\t") > first.count(",") else ","
    reader = csv.reader((s for _, s in kept), delimiter=delimiter, strict=True)
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    try:
        for cells in reader:
            line = kept[reader.line_num - 1][0]
            cells = [c.strip() for c in cells]
            if header is None:
                header = _check_header(cells, name, line)
                continue
            if len(cells) != len(header):
                raise DataError(f"{name}:{line}: expected {len(header)} fields, found {len(cells)}")
            rows.append(cells)
            lines.append(line)
    except csv.Error as e:
        line = kept[min(reader.line_num, len(kept)) - 1][0]
        raise DataError(f"{name}:{line}: malformed CSV ({e})") from None
    assert header is not None
    if not rows:
        raise DataError(f"{name}: header only, no data rows")
    return Table(name, header, rows, lines, delimiter)


def _check_header(cells: list[str], name: str, line: int) -> list[str]:
    if all(_is_number(c) for c in cells):
        raise DataError(f"{name}:{line}: no header row (the first row is numbers)")
    for j, c in enumerate(cells):
        if not c:
            raise DataError(f"{name}:{line}: column {j + 1} has an empty name")
    seen = set()
    for c in cells:
        if c in seen:
            raise DataError(f"{name}:{line}: duplicate column name {c!r}")
        seen.add(c)
    return cells


def _is_number(s: str) -> bool:
    """A decimal number (or nan/inf): what ``float`` reads, without its ``1_000`` digit groups."""
    try:
        float(s)
    except ValueError:
        return False
    return "_" not in s


def _looks_numeric(s: str) -> bool:
    """A number in a notation this reader refuses rather than skips: ``1_000``, ``0x1p3``."""
    if _is_number(s):
        return True
    try:
        if "_" in s:
            float(s)
        elif _HEX.match(s):
            float.fromhex(s)
        else:
            return False
    except ValueError:
        return False
    return True


def _find(header: list[str], wanted: str) -> int | None:
    """Index of ``wanted`` in ``header``: exact match first, then case-insensitive."""
    if wanted in header:
        return header.index(wanted)
    low = [h.lower() for h in header]
    return low.index(wanted.lower()) if wanted.lower() in low else None


def numeric_column(table: Table, j: int, rows: Sequence[int] | None = None) -> np.ndarray:
    """Column ``j`` as finite floats; DataError naming ``file:line`` and the column otherwise."""
    cells = table.column(j) if rows is None else [table.rows[i][j] for i in rows]
    col = table.header[j]
    try:
        if any("_" in c for c in cells):
            raise ValueError
        a = np.array([float(c) for c in cells], dtype=float)
    except ValueError:
        for k, c in enumerate(cells):
            if not _is_number(c):
                line = table.lines[k if rows is None else rows[k]]
                what = "empty cell" if c == "" else f"not a number: {c!r}"
                if _looks_numeric(c):
                    what = f"not a decimal number: {c!r} (write it as {_decimal(c)})"
                raise DataError(f"{table.name}:{line}: column {col!r}: {what}") from None
        raise  # unreachable: some cell failed float() above
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.argmax(bad))
        line = table.lines[k if rows is None else rows[k]]
        raise DataError(f"{table.name}:{line}: column {col!r}: NaN or inf ({cells[k]!r})")
    return a


def _decimal(s: str) -> str:
    """A refused notation's number as a decimal (:func:`_looks_numeric`)."""
    return repr(float(s) if "_" in s else float.fromhex(s))


def _is_text_column(table: Table, j: int) -> bool:
    """A column none of whose cells is a number (e.g. a label): skipped, not an error.

    Numbers in a refused notation (:func:`_looks_numeric`) are not text: the column
    is read, and refused with the cell named.
    """
    return not any(_looks_numeric(c) for c in table.column(j))


def resolve_columns(
    table: Table, columns: Sequence[str] | None, time_column: str | None
) -> tuple[int, int | None, list[int], list[str]]:
    """Pick the time column, the demo column and the dimension columns.

    Returns
    -------
    time_index, demo_index, dim_indices, skipped_text_columns
    """
    header, name = table.header, table.name
    cols = ", ".join(header)
    if time_column is not None:
        ti = _find(header, time_column)
        if ti is None:
            raise DataError(f"{name}: no time column {time_column!r}; columns: {cols}")
    else:
        ti = next((i for w in TIME_COLUMNS if (i := _find(header, w)) is not None), None)
        if ti is None:
            raise DataError(
                f"{name}: no time column (looked for 't', 'time', 'timestamp'; "
                f"pass time_column); columns: {cols}"
            )
    di = _find(header, DEMO_COLUMN)
    if di == ti:
        di = None
    skipped: list[str] = []
    if columns is not None:
        if isinstance(columns, str):
            columns = [c.strip() for c in columns.split(",") if c.strip()]
        dims = []
        for c in columns:
            j = _find(header, c)
            if j is None:
                raise DataError(f"{name}: no column {c!r}; columns: {cols}")
            if j in (ti, di):
                role = "time" if j == ti else "demo"
                raise DataError(f"{name}: column {c!r} is the {role} column, not a dimension")
            if j in dims:
                raise UsageError(f"column {c!r} is selected twice")
            dims.append(j)
        if not dims:
            raise UsageError("columns: select at least one column")
    else:
        dims = []
        for j in range(len(header)):
            if j in (ti, di):
                continue
            if _is_text_column(table, j):
                skipped.append(header[j])
            else:
                dims.append(j)
    if not dims:
        raise DataError(f"{name}: no numeric dimension columns besides {header[ti]!r}")
    return ti, di, dims, skipped


def _check_order(
    table: Table, t: np.ndarray, idx: list[int], ti: int, dedupe: bool
) -> tuple[np.ndarray, int]:
    """Positions (into ``idx``) of the rows to keep; errors name the file line.

    Repeated timestamps are an error unless ``dedupe``, which keeps the first row of each
    run of equal timestamps (no averaging: a mean of quaternions is not a unit quaternion).
    """
    dt = np.diff(t)
    keep = np.ones(t.shape[0], dtype=bool)
    if dedupe:
        keep[1:] = dt != 0
        kept = np.flatnonzero(keep)
        dt = np.diff(t[kept])
    else:
        kept = np.arange(t.shape[0])
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        row, prev = idx[kept[k]], idx[kept[k - 1]]
        line = table.lines[row]
        col = table.header[ti]
        cell, prev_cell = table.rows[row][ti], table.rows[prev][ti]
        if dt[k - 1] == 0:
            raise DataError(
                f"{table.name}:{line}: repeated timestamp {col} = {cell} "
                "(dedupe=True keeps the first sample)"
            )
        raise DataError(
            f"{table.name}:{line}: decreasing timestamp {col} = {cell} after {prev_cell}"
        )
    return kept, t.shape[0] - kept.shape[0]


def read_csv(
    path: PathOrStream,
    *,
    columns: Sequence[str] | None = None,
    time_column: str | None = None,
    time_unit: str = "s",
    dedupe: bool = False,
    delimiter: str | None = None,
    _data: bytes | str | None = None,
    _name: str | None = None,
) -> list[Demo]:
    """Read one or several demonstrations from a CSV or TSV file.

    Parameters
    ----------
    path : str, path-like or file object
        The file; ``-`` reads standard input; an open text stream is read too.
    columns : sequence of str, optional
        Dimension columns, in this order. Default: every numeric column except the time and
        ``demo`` columns (columns holding no number at all, e.g. labels, are skipped).
        Columns ``x y z qw qx qy qz`` in any order make a pose demo, stored in that order
        (``meta['kind'] == 'pose'``).
    time_column : str, optional
        Name of the time column. Default: the first of ``t``, ``time``, ``timestamp``
        (case-insensitive).
    time_unit : {'s', 'ms', 'us', 'ns'}
        Unit of the time column; times are returned in float seconds, as written (not
        shifted to start at 0).
    dedupe : bool
        Drop rows that repeat the previous timestamp (keeping the first) instead of failing.
    delimiter : str, optional
        Field separator; default: tab if the header has more tabs than commas, else comma.

    Returns
    -------
    list of Demo
        One per value of the ``demo`` column (one if there is none); ``t`` shape
        (n_steps,), ``y`` shape (n_steps, n_dims).
    """
    if time_unit not in TIME_UNITS:
        raise UsageError(f"time unit must be one of s, ms, us, ns; got {time_unit!r}")
    if _data is None:
        _data, _name = load_source(path)
    name = _name or "<stream>"
    table = parse_table(decode_text(_data, name), name, delimiter)
    ti, di, dims, skipped = resolve_columns(table, columns, time_column)
    if {table.header[j] for j in dims} == set(POSE_NAMES):
        # a pose in any column order (e.g. ROS's qx qy qz qw) is stored x y z qw qx qy qz
        dims = [next(j for j in dims if table.header[j] == n) for n in POSE_NAMES]
    t_all = numeric_column(table, ti) / TIME_UNITS[time_unit]
    y_all = np.column_stack([numeric_column(table, j) for j in dims])
    names = tuple(table.header[j] for j in dims)
    groups: dict[str, list[int]] = {}
    if di is None:
        groups[""] = list(range(len(table.rows)))
    else:
        for i, r in enumerate(table.rows):
            groups.setdefault(r[di], []).append(i)
    kind = kind_of_names(names)
    units: tuple[str, ...] = ()
    if kind == "pose":
        units = POSE_UNITS
        zero = np.linalg.norm(y_all[:, 3:], axis=1) < 1e-9
        if zero.any():
            line = table.lines[int(np.argmax(zero))]
            raise DataError(f"{name}:{line}: the quaternion (qw, qx, qy, qz) is zero")
    sha = sha256_of(_data)
    demos = []
    for label, idx in groups.items():
        t = t_all[idx]
        kept, dropped = _check_order(table, t, idx, ti, dedupe)
        rows = np.asarray(idx)[kept]
        source = name if di is None else f"{name} (demo {label or '<empty>'})"
        meta = {
            "path": name,
            "sha256": sha,
            "format": "csv",
            "kind": kind,
            "columns": list(names),
            "time_column": table.header[ti],
            "time_unit": time_unit,
            "delimiter": table.delimiter,
            "first_line": table.lines[idx[0]],
        }
        if di is not None:
            meta["demo"] = label
        if skipped:
            meta["skipped_columns"] = skipped
        if dropped:
            meta["dropped_repeats"] = int(dropped)
        demos.append(Demo(t_all[rows], y_all[rows], names, units, source, meta))
    return demos
