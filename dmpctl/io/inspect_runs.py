"""What a run output of ``generalize``/``rollout`` holds, for ``dmpctl inspect FILE``.

Recognised by their content, not their names: a Parquet file (``PAR1``) or a folder
output (its manifest :data:`dmpctl.io.parquet.MANIFEST`), an HDF5 file of rollouts
(attribute ``format = "dmpctl-rollouts"``, :mod:`dmpctl.io.batch_h5`) and a Rerun
recording (``RRF2``). Only metadata is read: the row counts, the schema and the
primitive's name and kind, never the rows (a 10^7-row output is described at once).
"""

from __future__ import annotations

import json
import os

from dmpctl.errors import DataError

PARQUET_MAGIC = b"PAR1"
HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
RRD_MAGIC = b"RRF2"


def runs_format(path: str) -> str | None:
    """``parquet``, ``parquet-parts``, ``rollouts-h5`` or ``rrd`` for a run output at
    ``path``; None for anything else (a demonstration, a library)."""
    from dmpctl.io.batch_h5 import FORMAT
    from dmpctl.io.parquet import MANIFEST

    if os.path.isdir(path):
        return "parquet-parts" if os.path.isfile(os.path.join(path, MANIFEST)) else None
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError:
        return None
    if head.startswith(PARQUET_MAGIC):
        return "parquet"
    if head.startswith(RRD_MAGIC):
        return "rrd"
    if head == HDF5_MAGIC and _hdf5_format(path) == FORMAT:
        return "rollouts-h5"
    return None


def _hdf5_format(path: str) -> str | None:
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as f:
            value = f.attrs.get("format")
    except OSError:
        return None
    return value.decode() if isinstance(value, bytes) else value


def _primitive(meta: dict) -> dict:
    """The primitive a run output came from (its stored parameters left out: large)."""
    return {k: meta[k] for k in ("primitive", "kind", "names") if k in meta}


def inspect_runs(path: str, fmt: str | None = None) -> dict:
    """A JSON-ready description of the run output at ``path`` (``fmt``: its
    :func:`runs_format`, when the caller has it)."""
    fmt = fmt or runs_format(path)
    if fmt is None:
        raise DataError(f"{path}: not a run output of dmpctl")
    return {"path": path, "format": fmt, **_READERS[fmt](path)}


def _parquet(path: str) -> dict:
    import pyarrow.parquet as pq

    from dmpctl.io.parquet import METADATA_KEY

    try:
        f = pq.ParquetFile(path)
    except (OSError, ValueError) as e:  # pyarrow's ArrowInvalid is a ValueError
        raise DataError(f"{path}: unreadable Parquet file ({e})") from None
    meta = f.schema_arrow.metadata or {}
    ours = json.loads(meta[METADATA_KEY.encode()]) if METADATA_KEY.encode() in meta else {}
    out = {
        "size_bytes": os.path.getsize(path),
        "table": ours.get("format", "not written by dmpctl"),
        "rows": f.metadata.num_rows,
        "row_groups": f.metadata.num_row_groups,
        **_run_range(f),
        **_primitive(ours),
        "columns": [f"{field.name}: {field.type}" for field in f.schema_arrow],
    }
    return out


def _run_range(f) -> dict:
    """``first_run`` and ``last_run`` from the ``run`` column's statistics, if it has any."""
    names = f.schema_arrow.names
    if "run" not in names or not f.metadata.num_row_groups:
        return {}
    i = names.index("run")
    stats = [f.metadata.row_group(g).column(i).statistics for g in range(f.metadata.num_row_groups)]
    if not all(s is not None and s.has_min_max for s in stats):
        return {}
    return {"first_run": min(s.min for s in stats), "last_run": max(s.max for s in stats)}


def _parts(path: str) -> dict:
    from dmpctl.io.parquet import MANIFEST

    where = os.path.join(path, MANIFEST)
    try:
        with open(where, encoding="utf-8") as fh:
            doc = json.load(fh)
        parts = doc["parts"]
        missing = [p["path"] for p in parts if not os.path.isfile(os.path.join(path, p["path"]))]
        out = {
            "table": doc["metadata"]["format"],
            "runs": int(doc["runs"]),
            "rows": int(doc["rows"]),
            "parts": len(parts),
            "size_bytes": sum(int(p["bytes"]) for p in parts),
            **_primitive(doc["metadata"]),
            "columns": list(doc["columns"]),
        }
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise DataError(f"{where}: not a manifest of dmpctl ({type(e).__name__}: {e})") from None
    if missing:
        raise DataError(
            f"{path}: {len(missing)} of the {len(parts)} parts its manifest names are "
            f"missing (first: {missing[0]})"
        )
    return out


def _rollouts_h5(path: str) -> dict:
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as f:
            hard = {k for k in f if isinstance(f.get(k, getlink=True), h5py.HardLink)}
            x = f["x"] if "x" in hard else None
            shape = x.shape if isinstance(x, h5py.Dataset) else ()
            primitive, names = f.attrs.get("primitive"), f.attrs.get("names")
        names = json.loads(names) if names is not None else []
    except (OSError, ValueError, TypeError) as e:  # JSONDecodeError is a ValueError
        raise DataError(f"{path}: unreadable rollouts file ({type(e).__name__}: {e})") from None
    out = {"size_bytes": os.path.getsize(path), "primitive": primitive}
    if len(shape) == 3:
        out.update(runs=shape[0], max_samples=shape[1], names=names)
    out["datasets"] = sorted(hard)
    return out


def _rrd(path: str) -> dict:
    return {"size_bytes": os.path.getsize(path), "viewer": f"rerun {path}"}


_READERS = {
    "parquet": _parquet,
    "parquet-parts": _parts,
    "rollouts-h5": _rollouts_h5,
    "rrd": _rrd,
}
