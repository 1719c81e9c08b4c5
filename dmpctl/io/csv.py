"""Read demonstrations from CSV (or TSV) text.

Format: one header row naming the columns; a time column; numeric dimension columns; ``#``
comment lines and blank lines anywhere; comma or tab separated (sniffed from the header).
An optional ``demo`` column splits one file into several demonstrations (rows grouped by its
value, in order of first appearance; rows need not be contiguous).
"""

from __future__ import annotations

import csv
import re
import warnings
from collections.abc import Sequence

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, DmpctlNote, UsageError
from dmpctl.io.common import (
    POSE_NAMES,
    POSE_UNITS,
    PathOrStream,
    kind_of_names,
    load_source,
    sha256_of,
)
from dmpctl.io.csv_exports import (
    ROSTOPIC_TIME,
    detect_time_unit,
    rostopic_columns,
    rostopic_note,
    stamp_pair_as_time,
    unnamed_first_column,
)

#: Time column names looked for (case-insensitive) when ``time_column`` is not given.
TIME_COLUMNS = ("t", "time", "timestamp")
#: Divisor that turns a time in the given unit into seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e3, "us": 1e6, "µs": 1e6, "ns": 1e9}
DEMO_COLUMN = "demo"
_HEX = re.compile(r"[+-]?0[xX]")  # a hexadecimal float such as 0x1p3


class Table:
    """A parsed CSV: header names, rows of stripped cells and their 1-based line numbers.

    ``raw`` holds the names as written (``header`` may rename them: a joint after its
    ``field.name<k>``), ``left_out`` the columns that are no dimension unless asked for,
    ``header_line`` the header's line (0 for a file without one, named by ``columns``).
    """

    __slots__ = ("name", "header", "rows", "lines", "delimiter", "raw", "left_out", "header_line")

    def __init__(self, name, header, rows, lines, delimiter, header_line=1):
        self.name: str = name
        self.header: list[str] = header
        self.rows: list[list[str]] = rows
        self.lines: list[int] = lines
        self.delimiter: str = delimiter
        self.raw: list[str] = list(header)
        self.left_out: set[int] = set()
        self.header_line: int = header_line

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


def parse_table(
    text: str, name: str, delimiter: str | None = None, names: Sequence[str] | None = None
) -> Table:
    """Split CSV text into header and rows, skipping comments and blank lines.

    A file whose first row is data (``ros2 topic echo --csv`` writes no header) needs
    ``names``: the names of its columns, in order (fewer than the fields leave the rest
    unnamed; ``-`` leaves one unnamed); unnamed columns are left out.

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
    header_line = kept[0][0]
    rows: list[list[str]] = []
    lines: list[int] = []
    try:
        for cells in reader:
            line = kept[reader.line_num - 1][0]
            cells = [c.strip() for c in cells]
            if header is None:
                header = _check_header(cells, name, line, names)
                if not _is_data(cells):
                    continue
                header_line = 0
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
    table = Table(name, header, rows, lines, delimiter, header_line)
    if header_line == 0:
        table.left_out.update(j for j, h in enumerate(header) if not h)
    return table


def _is_data(cells: list[str]) -> bool:
    """A row that is data, not a header: more than half of its non-empty cells are numbers."""
    filled = [c for c in cells if c]
    return 2 * sum(_is_number(c) for c in filled) > len(filled)


def _check_header(cells: list[str], name: str, line: int, names: Sequence[str] | None) -> list[str]:
    if _is_data(cells):
        if names is None:
            raise DataError(
                f"{name}:{line}: no header row (the first row is data); name the file's "
                "columns, in order, with columns=NAME,... (ros2 topic echo --csv writes none)"
            )
        if len(names) > len(cells):
            raise DataError(
                f"{name}:{line}: no header row, and columns=NAME,... names {len(names)} columns; "
                f"the rows have {len(cells)} fields"
            )
        cells = [n if n != "-" else "" for n in names] + [""] * (len(cells) - len(names))
    else:
        for j, c in enumerate(cells):
            if not c and j > 0:  # an unnamed first column is a pandas index (csv_exports)
                raise DataError(f"{name}:{line}: column {j + 1} has an empty name")
    seen = set()
    for c in cells:
        if c in seen and c:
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


def _find(table: Table, wanted: str) -> int | None:
    """Index of column ``wanted``: exact match first, then case-insensitive; the names as
    shown, then as written (``field.position0`` for a column shown as its joint)."""
    for names in (table.header, table.raw):
        if wanted in names:
            return names.index(wanted)
        low = [h.lower() for h in names]
        if wanted.lower() in low:
            return low.index(wanted.lower())
    return None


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
    cols = ", ".join(h for h in header if h)
    if time_column is not None:
        ti = _find(table, time_column)
        if ti is None:
            raise DataError(f"{name}: no time column {time_column!r}; columns: {cols}")
    else:
        looked = (*TIME_COLUMNS, ROSTOPIC_TIME)
        ti = next((i for w in looked if (i := _find(table, w)) is not None), None)
        if ti is None:
            raise DataError(
                f"{name}: no time column (looked for 't', 'time', 'timestamp'; "
                f"pass time_column=NAME); columns: {cols}"
            )
    di = _find(table, DEMO_COLUMN)
    if di == ti:
        di = None
    skipped: list[str] = []
    if columns is not None:
        columns = _split(columns)
        dims = []
        for c in columns:
            j = _find(table, c)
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
            if j in (ti, di) or j in table.left_out:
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


def _split(columns: Sequence[str] | str | None) -> list[str] | None:
    if isinstance(columns, str):
        return [c.strip() for c in columns.split(",") if c.strip()]
    return None if columns is None else list(columns)


def _tool_table(
    text: str,
    name: str,
    delimiter: str | None,
    columns: Sequence[str] | str | None,
    time_column: str | None,
) -> tuple[Table, list[str] | None, str | None, list[str]]:
    """The table with the conventions of the tool that wrote it applied (:mod:`csv_exports`).

    Returns the table, the dimension ``columns`` (None for a file without a header, whose
    ``columns`` name its columns instead), the time unit its format implies, and the notes
    that say what was recognised. A ``sec``, ``nanosec`` pair is the time only when no
    ``time_column`` is given.
    """
    cols = _split(columns)
    table = parse_table(text, name, delimiter, cols)
    notes: list[str] = []
    if table.header_line == 0:
        cols = None  # the names were the header; an unnamed column is one left out
    else:
        notes += unnamed_first_column(table, TIME_COLUMNS)
    rostopic = rostopic_columns(table)
    if time_column is None:
        notes += stamp_pair_as_time(table, TIME_COLUMNS)
    return table, cols, "ns" if rostopic else None, notes


def _seconds(
    table: Table, ti: int, time_unit: str | None, notes: list[str]
) -> tuple[np.ndarray, str]:
    """The time column in seconds and its unit: as given, else detected (with a note)."""
    t = numeric_column(table, ti)
    if time_unit is None:
        found = detect_time_unit(t)
        time_unit = "s"
        if found is not None:
            time_unit, why = found
            notes.append(
                f"{table.name}: time column {table.header[ti]!r} read as {why} "
                "(time_unit overrides)"
            )
    return t / TIME_UNITS[time_unit], time_unit


def _row_groups(table: Table, di: int | None) -> dict[str, list[int]]:
    """Row indices per value of the demo column (in order of first appearance)."""
    if di is None:
        return {"": list(range(len(table.rows)))}
    groups: dict[str, list[int]] = {}
    for i, r in enumerate(table.rows):
        groups.setdefault(r[di], []).append(i)
    return groups


def _units(table: Table, kind: str, y: np.ndarray) -> tuple[str, ...]:
    """The units of a pose demo (its quaternions checked non-zero), else none."""
    if kind != "pose":
        return ()
    zero = np.linalg.norm(y[:, 3:], axis=1) < 1e-9
    if zero.any():
        line = table.lines[int(np.argmax(zero))]
        raise DataError(f"{table.name}:{line}: the quaternion (qw, qx, qy, qz) is zero")
    return POSE_UNITS


def read_csv(
    path: PathOrStream,
    *,
    columns: Sequence[str] | None = None,
    time_column: str | None = None,
    time_unit: str | None = None,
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
        (``meta['kind'] == 'pose'``). A file without a header row (``ros2 topic echo
        --csv``): the names of its columns, in order (see :func:`parse_table`).
    time_column : str, optional
        Name of the time column. Default: the first of ``t``, ``time``, ``timestamp``
        (case-insensitive), else ``%time`` (``rostopic echo -p``) or a ``sec``,
        ``nanosec`` pair (:mod:`dmpctl.io.csv_exports`).
    time_unit : {'s', 'ms', 'us', 'ns'}, optional
        Unit of the time column; times are returned in float seconds, as written (not
        shifted to start at 0). Default: ``ns`` for ``rostopic echo -p``'s ``%time``, else
        detected (:func:`~dmpctl.io.csv_exports.detect_time_unit`: seconds unless the
        values say otherwise), with a :class:`~dmpctl.errors.DmpctlNote`.

    Tools' exports are recognised (:mod:`dmpctl.io.csv_exports`): a pandas index, the
    columns of ``rostopic echo -p``; what was recognised is said in a DmpctlNote.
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
    if time_unit is not None and time_unit not in TIME_UNITS:
        raise UsageError(f"time unit must be one of s, ms, us, ns; got {time_unit!r}")
    if _data is None:
        _data, _name = load_source(path)
    name = _name or "<stream>"
    text = decode_text(_data, name)
    table, columns, implied, notes = _tool_table(text, name, delimiter, columns, time_column)
    ti, di, dims, skipped = resolve_columns(table, columns, time_column)
    if {table.header[j] for j in dims} == set(POSE_NAMES):
        # a pose in any column order (e.g. ROS's qx qy qz qw) is stored x y z qw qx qy qz
        dims = [next(j for j in dims if table.header[j] == n) for n in POSE_NAMES]
    t_all, time_unit = _seconds(table, ti, time_unit or implied, notes)
    if implied == "ns":
        notes.insert(0, rostopic_note(table, ti, dims, time_unit))
    for note in notes:
        warnings.warn(note, DmpctlNote, stacklevel=2)
    y_all = np.column_stack([numeric_column(table, j) for j in dims])
    names = tuple(table.header[j] for j in dims)
    kind = kind_of_names(names)
    units = _units(table, kind, y_all)
    sha = sha256_of(_data)
    demos = []
    for label, idx in _row_groups(table, di).items():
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
