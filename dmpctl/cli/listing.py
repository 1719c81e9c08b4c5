"""The text table of ``dmpctl inspect``, built column by column from the listing's columns.

A fleet's library lists 10^5 rows: formatting each cell of each row in Python would cost
more than reading the library. Columns repeat few distinct values (kinds, dimensions,
durations, tags), so each distinct value is formatted once and spread to its rows; only
rows whose index holds keys beyond the typed columns (``extra``) go through the per-row
path, which gives the same text for every row.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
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


def _spread(values, text: Callable[[Any], str]):
    """``[text(v) for v in values]`` as UTF-8 bytes (a numpy ``S`` array), calling ``text``
    once per distinct value."""
    import numpy as np

    if not len(values):
        return np.zeros(0, dtype="S1")
    distinct, where = np.unique(values, return_inverse=True)
    return np.array([text(v).encode() for v in distinct.tolist()], dtype="S")[where.ravel()]


def primitive_columns(rows) -> list:
    """The table's columns (numpy ``S`` arrays of UTF-8) for listing rows
    (:mod:`dmpctl.storage.columns`), equal to :func:`primitive_cells` of each row's summary."""
    import json

    import numpy as np

    from dmpctl.storage.columns import NO_INT, entry
    from dmpctl.storage.view import summary_row

    def number(spec: str, missing) -> Callable[[Any], str]:
        return lambda v: "-" if v == missing or v != v else format(v, spec)

    columns = [
        np.asarray(rows["name"], dtype="S") if len(rows) else np.zeros(0, dtype="S1"),
        _spread(rows["kind"], bytes.decode),
        _spread(rows["n_dims"], number("d", NO_INT)),
        _spread(rows["n_kernels"], number("d", NO_INT)),
        _spread(rows["duration"], number(".3f", None)),
        _spread(rows["period"], number(".3f", None)),
        _spread(rows["rmse"], number(".3g", None)),
        _spread(rows["tags"], lambda t: ",".join(json.loads(t) or []) if t else ""),
        _spread(rows["created"], lambda c: c.decode() or "-"),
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
    """``text_table`` of :func:`primitive_columns`, joined by numpy when every cell is ASCII
    and no row ends in white space (what ``rstrip`` would change); else row by row."""
    import numpy as np

    columns = primitive_columns(rows)
    last = columns[-1]
    ascii_only = all(not len(c) or c.view(np.uint8).max() < 0x80 for c in columns)
    if not len(last) or not ascii_only or (np.char.str_len(last) == 0).any():
        return _decoded_table(columns)
    ends = last.view(np.uint8).reshape(len(last), -1)
    tail = ends[np.arange(len(last)), np.char.str_len(last) - 1]
    if (tail <= 0x20).any():  # a value ending in white space: rstrip decides
        return _decoded_table(columns)
    header = PRIMITIVE_HEADER
    lengths = [int(np.char.str_len(c).max()) for c in columns]
    widths = [max(len(h), n) for h, n in zip(header, lengths, strict=True)]
    lines = np.char.ljust(columns[0], widths[0] + 2, fillchar=b" ")  # the cell, then "  "
    for width, column in zip(widths[1:-1], columns[1:-1], strict=True):
        lines = np.char.add(lines, np.char.ljust(column, width + 2, fillchar=b" "))
    lines = np.char.add(lines, last)  # not padded: the line ends with its last cell
    head = "  ".join(f"{h:<{w}}" for h, w in zip(header, widths, strict=True)).rstrip()
    return head + "\n" + b"\n".join(lines.tolist()).decode("ascii")


def _decoded_table(columns) -> str:
    return text_table([[b.decode() for b in c.tolist()] for c in columns], PRIMITIVE_HEADER)
