"""The text table of ``dmpctl inspect``, built column by column from the listing's columns.

A fleet's library lists 10^5 rows: formatting each cell of each row in Python would cost
more than reading the library. Columns repeat few distinct values (kinds, dimensions,
durations, tags), so each distinct value is formatted once and spread to its rows; only
rows whose index holds keys beyond the typed columns (``extra``) go through the per-row
path, which gives the same text for every row.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

PRIMITIVE_HEADER = ["name", "kind", "dims", "kernels", "duration", "period", "rmse", "tags"]
PRIMITIVE_HEADER += ["created"]


def fmt(v, spec: str = ".3g") -> str:
    """``v`` formatted, ``-`` for None; a value of another type (another tool's index) as is."""
    if v is None:
        return "-"
    try:
        return format(v, spec)
    except (TypeError, ValueError):
        return str(v)


def text_table(columns: Sequence[Sequence[str]], header: Sequence[str]) -> str:
    """Left-aligned columns two spaces apart, trailing spaces dropped."""
    widths = [max([len(h), *map(len, c)]) for h, c in zip(header, columns, strict=True)]
    line = "  ".join(f"{{:<{w}}}" for w in widths).format  # one format call a row
    return "\n".join(line(*r).rstrip() for r in [header, *zip(*columns, strict=True)])


def primitive_cells(s: dict[str, Any]) -> list[str]:
    """One primitive's row of the table, from its summary (``Library.summaries``)."""
    return [
        s["name"],
        str(s["kind"]),
        fmt(s["n_dims"], "d"),
        fmt(s["n_kernels"], "d"),
        fmt(s["duration"], ".3f"),
        fmt(s.get("period"), ".3f"),  # a rhythmic primitive's, besides its duration
        fmt(s["rmse"]),
        ",".join(s["tags"] or []),
        s["created"] or "-",
    ]


def _distinct(values):
    """``(distinct, where)``: the distinct values of a 1-D array and, per element, the index
    of its value in ``distinct``.

    Values are told apart by their bytes, compared as 64-bit words: sorting those is
    several times faster than sorting strings, and floats that compare equal but print
    differently (``0.0`` and ``-0.0``) stay apart.
    """
    import numpy as np

    values = np.ascontiguousarray(values)
    size = values.dtype.itemsize
    keys = np.zeros((len(values), -(-size // 8) * 8), np.uint8)  # the bytes, NUL-padded
    keys[:, :size] = values.view(np.uint8).reshape(len(values), size)
    keys = keys.view(np.uint64)
    new = np.ones(len(values), dtype=bool)
    if keys.shape[1] == 1:  # most columns: one word a value
        keys = keys[:, 0]
        if (keys == keys[0]).all():  # one value (a fleet's kind, dimensions, kernels)
            return values[:1], np.zeros(len(values), dtype=np.intp)
        order = np.argsort(keys, kind="stable")
        ranked = keys[order]
        new[1:] = ranked[1:] != ranked[:-1]
    else:
        order = np.lexsort(keys.T[::-1])
        ranked = keys[order]
        new[1:] = (ranked[1:] != ranked[:-1]).any(axis=1)
    where = np.empty(len(values), dtype=np.intp)
    where[order] = np.cumsum(new) - 1
    return values[order[new]], where


def _spread(values, text: Callable[[Any], str]):
    """``[text(v) for v in values]`` as UTF-8 bytes (a numpy ``S`` array), calling ``text``
    once per distinct value."""
    import numpy as np

    if not len(values):
        return np.zeros(0, dtype="S1")
    distinct, where = _distinct(values)
    return np.array([text(v).encode() for v in distinct.tolist()], dtype="S")[where]


def primitive_columns(rows) -> list:
    """The table's columns (numpy ``S`` arrays of UTF-8) for listing rows
    (:mod:`dmpctl.storage.columns`), equal to :func:`primitive_cells` of each row's summary."""
    import json

    import numpy as np

    from dmpctl.storage.columns import NO_INT, entry
    from dmpctl.storage.view import summary_row

    def number(spec: str, missing) -> Callable[[Any], str]:
        return lambda v: "-" if v == missing or v != v else format(v, spec)

    def text(name: str):  # a column of text shown as it is: no distinct values needed
        column = np.asarray(rows[name], dtype="S") if len(rows) else np.zeros(0, dtype="S1")
        return column if name == "name" else np.where(column == b"", b"-", column)

    columns = [
        text("name"),
        _spread(rows["kind"], bytes.decode),
        _spread(rows["n_dims"], number("d", NO_INT)),
        _spread(rows["n_kernels"], number("d", NO_INT)),
        _spread(rows["duration"], number(".3f", None)),
        _spread(rows["period"], number(".3f", None)),
        _spread(rows["rmse"], number(".3g", None)),
        _spread(rows["tags"], lambda t: ",".join(json.loads(t) or []) if t else ""),
        text("created"),
    ]
    odd = (rows["extra"] != b"").nonzero()[0].tolist()  # keys beyond the columns: row by row
    cells = [primitive_cells(summary_row(rows[i]["name"].decode(), entry(rows[i]))) for i in odd]
    for k, column in enumerate(columns):
        wide = max([column.dtype.itemsize, *(len(c[k].encode()) for c in cells)])
        columns[k] = column = column.astype(f"S{wide}")
        for i, c in zip(odd, cells, strict=True):
            column[i] = c[k].encode()
    return columns


def primitive_table(rows) -> str:
    """``text_table`` of :func:`primitive_columns` (see :func:`primitive_table_bytes`)."""
    return b"".join(primitive_table_bytes(rows)).decode()[:-1]


#: Rows joined at a time by :func:`primitive_table_bytes` (a few MB of text).
CHUNK_ROWS = 1 << 16


def primitive_table_bytes(rows) -> Iterator[bytes]:
    """The lines of :func:`primitive_table` as UTF-8, each ending in a newline, in chunks.

    When every cell is ASCII, none holds a NUL and no row ends in white space (what
    ``rstrip`` would change), numpy lays the lines out as a byte matrix, each cell at
    its column's offset, and keeps each row up to its last cell; else row by row.
    """
    import numpy as np

    columns = primitive_columns(rows)
    last = columns[-1]
    if not len(last) or not all(map(_plain, columns)) or (np.char.str_len(last) == 0).any():
        yield (_decoded_table(columns) + "\n").encode()
        return
    ends = last.view(np.uint8).reshape(len(last), -1)
    if (ends[np.arange(len(last)), np.char.str_len(last) - 1] <= 0x20).any():
        yield (_decoded_table(columns) + "\n").encode()  # a value ending in white space
        return
    header = PRIMITIVE_HEADER
    lengths = [int(np.char.str_len(c).max()) for c in columns]
    widths = [max(len(h), n) for h, n in zip(header, lengths, strict=True)]
    head = "  ".join(f"{h:<{w}}" for h, w in zip(header, widths, strict=True)).rstrip()
    yield (head + "\n").encode()
    offsets = np.cumsum([0, *(w + 2 for w in widths[:-1])]).tolist()
    for start in range(0, len(last), CHUNK_ROWS):
        part = [c[start : start + CHUNK_ROWS] for c in columns]
        yield _laid_out(part, widths, offsets)


def _plain(column) -> bool:
    """Whether every cell of ``column`` is ASCII without NUL (NULs only pad the cells)."""
    import numpy as np

    if not len(column):
        return True
    codes = column.view(np.uint8)
    if codes.max() >= 0x80:
        return False
    return np.count_nonzero(codes) == np.char.str_len(column).sum()  # NULs only at the ends


def _laid_out(columns, widths: list[int], offsets: list[int]) -> bytes:
    """Rows of plain cells as text lines: each cell at its offset, padded with spaces, the
    line ending after its last cell."""
    import numpy as np

    count, last = len(columns[0]), columns[-1]
    out = np.zeros((count, offsets[-1] + widths[-1] + 1), dtype=np.uint8)
    for column, width, offset in zip(columns, widths, offsets, strict=True):
        size = min(width, column.dtype.itemsize)  # beyond the widest cell: only NUL
        cells = column.view(np.uint8).reshape(count, column.dtype.itemsize)
        out[:, offset : offset + size] = cells[:, :size]
    ends = offsets[-1] + np.char.str_len(last)
    out[out == 0] = ord(" ")
    out[np.arange(count), ends] = ord("\n")
    if (ends == ends[0]).all():  # last cells of one length (time stamps): no gather
        return out[:, : ends[0] + 1].tobytes()
    return out[np.arange(out.shape[1]) <= ends[:, None]].tobytes()


def _decoded_table(columns) -> str:
    return text_table([[b.decode() for b in c.tolist()] for c in columns], PRIMITIVE_HEADER)
