"""Trajectories and per-run tables as CSV, and goal/start tables in.

Numbers are written with Python's shortest round-trip ``repr``: full float
precision, and the same input always gives the same bytes. Large blocks of
numbers are formatted by a compiled kernel (:mod:`dmpctl.io.shortest`), large
summaries (which may hold names) column by column in C++ (:mod:`dmpctl.io.reprfmt`):
the same bytes as ``repr``, several times faster.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import IO

import numpy as np

from dmpctl.core.numbers import finite_float
from dmpctl.errors import DataError
from dmpctl.io.common import read_text


def trajectory_header(names: Sequence[str]) -> list[str]:
    """``t`` then ``<dim>, <dim>_vel, <dim>_acc`` for each dimension."""
    cols = ["t"]
    for n in names:
        cols += [n, f"{n}_vel", f"{n}_acc"]
    return cols


def trajectory_columns(t, x, v, a) -> np.ndarray:
    """(n_steps, 1 + 3 n_dims) in :func:`trajectory_header` order."""
    n, d = x.shape
    out = np.empty((n, 1 + 3 * d))
    out[:, 0] = t
    out[:, 1::3] = x
    out[:, 2::3] = v
    out[:, 3::3] = a
    return out


#: Values from which a block is formatted by the compiled kernel (:mod:`dmpctl.io.shortest`)
#: or Arrow (:mod:`dmpctl.io.reprfmt`), not by ``repr`` one at a time: below it,
#: importing numba or pyarrow.compute (0.3-1 s here) costs more than they save
#: (~0.06 and ~0.13 vs ~0.2-0.8 us a value, bench/bench_outputs.py). All give the same bytes.
FAST_MIN_VALUES = 1 << 18
#: Rows formatted at a time by the compiled kernel (bounds its buffer: ~25 bytes a value,
#: 9 MB for the 22 columns of a 7-D arm).
BLOCK_ROWS = 1 << 14


def use_fast(n_values: int) -> bool:
    """Whether a job that writes ``n_values`` numbers formats them compiled (or with Arrow)."""
    return n_values >= FAST_MIN_VALUES


def write_block(stream: IO[str], rows: np.ndarray, first: np.ndarray | None = None) -> None:
    """CSV lines of the float rows ``rows`` (n_rows, n_cols), compiled, ``first[i]`` (int) first.

    The bytes go to ``stream``'s binary buffer when it has one (after what it
    holds), else as text.
    """
    from dmpctl.io.shortest import buffer_size, csv_rows_into

    binary = getattr(stream, "buffer", None)
    if binary is not None:
        stream.flush()
    buf = _buffer(buffer_size(min(rows.shape[0], BLOCK_ROWS), rows.shape[1]))
    for lo in range(0, rows.shape[0], BLOCK_ROWS):
        part = None if first is None else first[lo : lo + BLOCK_ROWS]
        text = memoryview(buf)[: csv_rows_into(buf, rows[lo : lo + BLOCK_ROWS], part)]
        binary.write(text) if binary is not None else stream.write(str(text, "ascii"))


_BUFFERS = threading.local()


def _buffer(size: int) -> np.ndarray:
    """This thread's formatting buffer, of at least ``size`` bytes: kept between blocks,
    since a fresh one costs its page faults (a tenth of the formatting, measured)."""
    buf = getattr(_BUFFERS, "buf", None)
    if buf is None or buf.size < size:
        buf = _BUFFERS.buf = np.empty(size, np.uint8)
    return buf


def write_rows(stream: IO[str], rows: np.ndarray, prefix: Sequence[str] | None = None) -> None:
    """Write a 2-D float array as CSV lines (``prefix[i]`` is prepended to row i)."""
    if rows.shape[0] == 0:
        return
    if use_fast(rows.size) and prefix is None:
        write_block(stream, rows)
        return
    if use_fast(rows.size):  # names first: Arrow joins the columns
        import pyarrow as pa

        from dmpctl.io.reprfmt import csv_block, repr_strings

        columns = [repr_strings(rows[:, j]) for j in range(rows.shape[1])]
        stream.write(csv_block(columns, pa.array(list(prefix), pa.string())))
        return
    r = repr
    if prefix is None:
        stream.write("".join(",".join(map(r, row)) + "\n" for row in rows.tolist()))
    else:
        stream.write(
            "".join(
                p + "," + ",".join(map(r, row)) + "\n"
                for p, row in zip(prefix, rows.tolist(), strict=True)
            )
        )


def write_trajectory_csv(stream: IO[str], traj) -> None:
    """One trajectory (``t, x, v, a``) as CSV with a header."""
    stream.write(",".join(trajectory_header(traj.names)) + "\n")
    write_rows(stream, trajectory_columns(traj.t, traj.x, traj.v, traj.a))


def summary_rows(runs, first_run: int = 0, arrow: bool | None = None) -> str:
    """The rows of the ``generalize --summary`` CSV for :class:`dmpctl.jobs.summary.Runs`.

    Runs are numbered from ``first_run``; the extra columns (``runs.extra``,
    e.g. ``min_clearance``) come before ``within_limits``. Every generalize,
    serial or parallel, writes these rows, so their files are the same bytes.
    ``arrow``: format with Arrow (None: if this block is large), the same bytes.
    """
    parts = [runs.start, runs.goal, runs.duration, runs.final_error, runs.peak_vel]
    parts += [runs.peak_acc, *runs.extra.values()]
    cols = np.column_stack(parts)
    held = np.asarray(runs.within_limits, dtype=bool)
    if runs.n_runs and (use_fast(cols.size) if arrow is None else arrow):
        import pyarrow as pa
        import pyarrow.compute as pc

        from dmpctl.io.reprfmt import csv_block, repr_strings

        columns = [_strings(cols[:, j], repr_strings) for j in range(cols.shape[1])]
        columns.append(pc.if_else(pa.array(held), "true", "false"))
        return csv_block(columns, _numbers(first_run, runs.n_runs, 1))
    r = _cell
    return "".join(
        f"{i}," + ",".join(map(r, row)) + ("," + ("true" if h else "false")) + "\n"
        for i, (row, h) in enumerate(
            zip(cols.tolist(), held.tolist(), strict=True), start=first_run
        )
    )


def _cell(value) -> str:
    """A summary cell: a number as its repr (round-trips), a name as it is."""
    return value if isinstance(value, str) else repr(value)


def _strings(column: np.ndarray, repr_strings):
    """A summary column as Arrow strings: names as they are, numbers as their repr (a
    column of dtype object holds either: a link's names, or numbers stacked with them)."""
    import pyarrow as pa

    if column.dtype != object:
        return repr_strings(column)
    if all(isinstance(v, str) for v in column):
        return pa.array(list(column), pa.string())
    return repr_strings(column.astype(float))


def _numbers(first: int, n: int, repeat: int):
    """``first ... first + n - 1``, each ``repeat`` times, as an Arrow string array."""
    import pyarrow as pa
    import pyarrow.compute as pc

    numbers = np.repeat(np.arange(first, first + n, dtype=np.int64), repeat)
    return pc.cast(pa.array(numbers), pa.string())


def write_runs_csv(stream: IO[str], batch, first_run: int, fast: bool | None = None) -> None:
    """Every run of ``batch`` (a BatchTrajectory) as long-format rows, from run ``first_run``.

    Rows ``run, t, <dim>, <dim>_vel, <dim>_acc ...``, run by run. ``fast``: format
    with the compiled kernel (None: if this batch is large), the same bytes.
    """
    R, n, d = batch.x.shape
    if R == 0 or n == 0:
        return
    if not (use_fast(R * n * (1 + 3 * d)) if fast is None else fast):
        for k in range(R):
            rows = trajectory_columns(batch.t, batch.x[k], batch.v[k], batch.a[k])
            write_rows(stream, rows, prefix=[str(first_run + k)] * rows.shape[0])
        return
    rows = np.empty((R, n, 1 + 3 * d))
    rows[:, :, 0] = batch.t
    rows[:, :, 1::3] = batch.x
    rows[:, :, 2::3] = batch.v
    rows[:, :, 3::3] = batch.a
    runs = np.repeat(np.arange(first_run, first_run + R, dtype=np.int64), n)
    write_block(stream, rows.reshape(R * n, -1), runs)


def read_points(path: str, names: Sequence[str], base: np.ndarray, what: str) -> np.ndarray:
    """Rows of per-dimension values (goals, starts) from a CSV file, shape (n_rows, n_dims).

    With a header naming dimensions, the named columns are read and the other
    dimensions keep ``base``; without a header (first row numeric) every row
    must hold one value per dimension. Blank lines and ``#`` comments are skipped.
    Errors name the file and the line.
    """
    import csv
    import io

    text, _ = read_text(path, f"{what} file")
    rows = [
        (i + 1, row)
        for i, row in enumerate(csv.reader(io.StringIO(text)))
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    if not rows:
        raise DataError(f"{path}: no {what} in the file")

    def number(cell: str, line: int, col: str) -> float:
        try:
            return finite_float(cell)
        except ValueError as e:
            raise DataError(f"{path}: line {line}: {col} is {e}: {cell.strip()!r}") from None

    first = [c.strip() for c in rows[0][1]]
    try:
        [float(c) for c in first]
        header = None
    except ValueError:
        header = first
    if header is None:
        cols = list(range(len(names)))
        body = rows
    else:
        unknown = [h for h in header if h not in names and h not in ("run", "")]
        if unknown:
            raise DataError(
                f"{path}: unknown dimension {unknown[0]!r} in the header "
                f"(dimensions: {', '.join(names)})"
            )
        cols = [header.index(n) if n in header else None for n in names]
        body = rows[1:]
        if not body:
            raise DataError(f"{path}: header only, no {what}")
    out = np.empty((len(body), len(names)))
    width = len(header) if header is not None else len(names)
    for k, (line, row) in enumerate(body):
        if len(row) != width:
            raise DataError(f"{path}: line {line}: expected {width} values, got {len(row)}")
        for j, c in enumerate(cols):
            out[k, j] = base[j] if c is None else number(row[c], line, names[j])
    return out
