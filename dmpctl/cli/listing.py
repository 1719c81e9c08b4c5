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


def _spread(values, text: Callable[[Any], str]) -> list[str]:
    """``[text(v) for v in values]``, calling ``text`` once per distinct value."""
    import numpy as np

    if not len(values):
        return []
    distinct, where = np.unique(values, return_inverse=True)
    return np.array([text(v) for v in distinct.tolist()], dtype=object)[where].tolist()


def primitive_columns(rows) -> list[list[str]]:
    """The table's columns for listing rows (:mod:`dmpctl.storage.columns`), equal to
    :func:`primitive_cells` of each row's summary."""
    import json

    from dmpctl.storage.columns import NO_INT, entry
    from dmpctl.storage.view import summary_row

    def number(spec: str, missing) -> Callable[[Any], str]:
        return lambda v: "-" if v == missing or v != v else format(v, spec)

    columns = [
        rows["name"].astype(str).tolist() if len(rows) else [],
        _spread(rows["kind"], bytes.decode),
        _spread(rows["n_dims"], number("d", NO_INT)),
        _spread(rows["n_kernels"], number("d", NO_INT)),
        _spread(rows["duration"], number(".3f", None)),
        _spread(rows["period"], number(".3f", None)),
        _spread(rows["rmse"], number(".3g", None)),
        _spread(rows["tags"], lambda t: ",".join(json.loads(t) or []) if t else ""),
        _spread(rows["created"], lambda c: c.decode() or "-"),
    ]
    for i in (rows["extra"] != b"").nonzero()[0].tolist():
        row = rows[i]
        cells = primitive_cells(summary_row(row["name"].decode(), entry(row)))
        for column, cell in zip(columns, cells, strict=True):
            column[i] = cell
    return columns
