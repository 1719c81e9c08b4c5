"""The listing as columns: one structured array per namespace (docs/library-format.md).

A folder library's segment stores, besides its JSON ``/index``, the dataset
``/listing/<namespace>``: one row per entry, sorted by name, in the HDF5 compound
type of :func:`table_dtype`. A listing of 10^5 entries then reads a few arrays instead
of parsing 10^5 JSON objects. The columns hold each entry's index exactly:

* ``name``, ``kind``: the entry's name and kind (UTF-8 bytes);
* ``n_dims``, ``n_kernels``: the index's ints (:data:`NO_INT` when absent);
* ``duration``, ``period``, ``rmse``: its floats (NaN when absent: JSON has no NaN);
* ``created``: its string (empty when absent);
* ``tags``: the JSON text of its ``tags`` value (empty when absent);
* ``extra``: a JSON object of every other key, and of any of the above whose value
  the typed column cannot hold exactly (an int duration, an empty ``created``, ...);
  empty when there is none.

So ``entries(table)`` gives back what the JSON index holds, key for key and type for type.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np

from dmpctl.storage.record import dumps

#: The group holding one listing dataset per namespace.
LISTING = "listing"
#: ``n_dims`` / ``n_kernels`` of an entry whose index has none.
NO_INT = np.iinfo(np.int64).min
INT_KEYS = ("n_dims", "n_kernels")
FLOAT_KEYS = ("duration", "period", "rmse")
#: Columns of raw text (``name``, ``kind``, ``created``) and of JSON text (``tags``, ``extra``).
TEXT_KEYS = ("name", "kind", "created", "tags", "extra")


def table_dtype(widths: Mapping[str, int]) -> np.dtype:
    """The row type: fixed-length UTF-8 strings of ``widths[key]`` bytes, int64, float64."""
    import h5py

    fields: list[tuple[str, Any]] = [
        (k, h5py.string_dtype("utf-8", max(1, widths.get(k, 1)))) for k in ("name", "kind")
    ]
    fields += [(k, "<i8") for k in INT_KEYS] + [(k, "<f8") for k in FLOAT_KEYS]
    fields += [(k, h5py.string_dtype("utf-8", max(1, widths.get(k, 1)))) for k in TEXT_KEYS[2:]]
    return np.dtype(fields)


def _split(entry: Mapping[str, Any]) -> dict[str, Any]:
    """One row's values: what each typed column holds exactly, the rest in ``extra``."""
    rest = dict(entry)
    row: dict[str, Any] = {"kind": str(rest.pop("kind", "")).encode()}
    for key in INT_KEYS:
        value = rest.get(key)
        exact = type(value) is int and value != NO_INT and -(2**63) <= value < 2**63
        row[key] = rest.pop(key) if exact else NO_INT
    for key in FLOAT_KEYS:
        row[key] = rest.pop(key) if type(rest.get(key)) is float else np.nan
    created = rest.get("created")
    row["created"] = rest.pop("created").encode() if isinstance(created, str) and created else b""
    row["tags"] = dumps(rest.pop("tags")).encode() if "tags" in rest else b""
    row["extra"] = dumps(rest).encode() if rest else b""
    return row


def to_table(entries: Mapping[str, Mapping[str, Any]]) -> np.ndarray:
    """The rows of ``{name: index entry (with its kind)}``, sorted by name."""
    names = sorted(entries)
    rows = [_split(entries[n]) for n in names]
    encoded = {"name": [n.encode() for n in names]}
    encoded.update({k: [r[k] for r in rows] for k in TEXT_KEYS[1:]})
    widths = {k: max(map(len, v), default=1) for k, v in encoded.items()}
    table = np.zeros(len(names), dtype=table_dtype(widths))
    for key, values in encoded.items():
        table[key] = values
    for key in (*INT_KEYS, *FLOAT_KEYS):
        table[key] = [r[key] for r in rows]
    return table


def entry(row) -> dict[str, Any]:
    """The index entry (with ``kind``) of one row, keys sorted as the JSON index has them."""
    out: dict[str, Any] = {"kind": row["kind"].decode()}
    out.update({k: int(row[k]) for k in INT_KEYS if row[k] != NO_INT})
    out.update({k: float(row[k]) for k in FLOAT_KEYS if row[k] == row[k]})
    if row["created"]:
        out["created"] = row["created"].decode()
    if row["tags"]:
        out["tags"] = json.loads(row["tags"])
    if row["extra"]:
        out.update(json.loads(row["extra"]))
    return dict(sorted(out.items()))


def entries(table: np.ndarray) -> dict[str, dict[str, Any]]:
    """``{name: index entry}`` of every row (the JSON index's form)."""
    names = table["name"].astype(str) if len(table) else []
    return {n: entry(row) for n, row in zip(names, table, strict=True)}


def names(table: np.ndarray) -> list[str]:
    """The rows' names, in order."""
    return table["name"].astype(str).tolist() if len(table) else []


def write_listing(f, index: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> None:
    """Store ``/listing/<namespace>`` for every namespace of ``index`` (a new file only)."""
    group = f.create_group(LISTING)
    for namespace, items in index.items():
        group.create_dataset(namespace, data=to_table(items))


def read_listing(f, namespace: str) -> np.ndarray | None:
    """The stored rows of ``namespace``; None if there are none, or if their count differs
    from the entries the file holds (edited by another tool: the JSON index decides)."""
    from dmpctl.storage.checks import check_dataset, check_link

    if LISTING not in f:
        return None
    check_link(f, LISTING)
    group = f[LISTING]
    if namespace not in group:
        return None
    check_link(group, namespace)
    dset = group[namespace]
    if (
        dset.ndim != 1
        or dset.dtype.names is None
        or set(dset.dtype.names) != set((*TEXT_KEYS, *INT_KEYS, *FLOAT_KEYS))
    ):
        return None
    check_dataset(dset)
    held = len(f[namespace]) if namespace in f else 0
    if dset.shape[0] != held:
        return None
    return dset[()]


def merged(tables: list[np.ndarray], removed: list[set[str]]) -> np.ndarray:
    """The live rows of segments oldest first (``tables[i]``, ``removed[i]`` of segment
    ``i``), sorted by name: a name's row is that of the newest segment storing it, unless
    a newer one removes it."""
    if len(tables) == 1 and not removed[0]:
        return tables[0]
    if not tables:
        return np.zeros(0, dtype=table_dtype({}))
    widths = {k: max([1, *(t.dtype[k].itemsize for t in tables)]) for k in TEXT_KEYS}
    dtype = table_dtype(widths)
    order = None if any(removed) else _disjoint_order(tables)
    if order is not None:  # a fleet's segments, merged by name ranges: no sort needed
        joined = [tables[i].astype(dtype, copy=False) for i in order]
        return np.concatenate([np.zeros(0, dtype), *joined])
    rows = np.concatenate([t.astype(dtype) for t in tables]) if tables else np.zeros(0, dtype)
    gone = [np.array(sorted(r), dtype=f"S{widths['name']}") for r in removed]
    width = max([widths["name"], *(g.dtype.itemsize for g in gone)])
    keys = np.concatenate(
        [rows["name"].astype(f"S{width}"), *(g.astype(f"S{width}") for g in gone)]
    )
    seg = np.concatenate(
        [np.full(len(t), i) for i, t in enumerate(tables)]
        + [np.full(len(g), i) for i, g in enumerate(gone)]
    ).astype(np.int64)
    # Newest first within each name: the first of each run of equal names decides.
    order = np.lexsort((-seg, keys))
    first = np.ones(len(order), dtype=bool)
    first[1:] = keys[order[1:]] != keys[order[:-1]]
    decided = order[first]
    return rows[decided[decided < len(rows)]]


def _disjoint_order(tables: list[np.ndarray]) -> list[int] | None:
    """The order of the non-empty ``tables`` (each sorted by name) in which their names
    follow one another without overlapping, so that joined they are sorted (None: some
    overlap)."""
    full = sorted((i for i, t in enumerate(tables) if len(t)), key=lambda i: tables[i]["name"][0])
    for a, b in zip(full[:-1], full[1:], strict=True):
        if not tables[a]["name"][-1] < tables[b]["name"][0]:
            return None
    return full
