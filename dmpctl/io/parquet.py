"""Runs as Apache Parquet: ``generalize -o runs.parquet``, ``--summary runs.parquet``, ``-o DIR/``.

Two tables, typed columns, the same names as the CSV outputs:

- the long format (``runs``): ``run`` (int64), ``t``, then ``<dim>, <dim>_vel,
  <dim>_acc`` per dimension (float64), one row per sample;
- the summary (``summary``): ``run`` (int64), the summary CSV's number columns
  (float64), ``within_limits`` (bool), one row per run.

Every file carries, under the key ``dmpctl`` of its key-value metadata, a JSON
object: ``format`` (``dmpctl-runs`` or ``dmpctl-summary``), ``version``, the
primitive's ``primitive`` name, ``kind``, ``names``, ``point_names`` and
``parameters`` (its stored mapping: weights, kernels, gains, ...).

A file is written by :class:`TableWriter` under a temporary name and renamed
over its target when closed. Row groups hold :data:`ROW_GROUP_ROWS` rows (the
last one fewer) whatever the writes were cut into, so one file's bytes depend
on its rows only, not on how the job was split.

A folder output (``-o DIR/``) holds parts ``part-00000.parquet``, ... written by
the tasks themselves, and the manifest :data:`MANIFEST` the job writes last
(see docs/runs-parquet.md). pyarrow is imported by the functions that need it.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.errors import DataError

#: Key of the JSON metadata in every file's key-value metadata.
METADATA_KEY = "dmpctl"
VERSION = 1
#: ``format`` of each table.
FORMATS = {"runs": "dmpctl-runs", "summary": "dmpctl-summary"}
#: The manifest of a folder output, written last.
MANIFEST = "_manifest.json"
MANIFEST_FORMAT = "dmpctl-parquet-parts"
#: Rows per row group (the last of a file fewer): ~48 MB of a 7-D long table.
ROW_GROUP_ROWS = 1 << 18
#: Summary columns of text (the rest are numbers): the link nearest an obstacle.
TEXT_COLUMNS = ("link_clearance_link",)
#: Compression of a column that it shrinks (measured in bench/bench_outputs.py).
COMPRESSION = "snappy"
#: A column is compressed if :data:`COMPRESSION` shrinks a sample of it below this
#: fraction: random floats do not shrink, and compressing them costs a third of
#: the writer's time; a column a sweep leaves the same in every run shrinks 5x.
COMPRESSED_BELOW = 0.875
#: Values of a column sampled for the choice: 64 KiB, a block of snappy (its window),
#: 20 runs of 401 samples: enough to see a column repeat run after run. One block: each
#: costs more in calls than in compressing (measured).
SAMPLE_VALUES = 1 << 12
#: Values the writer encodes at a time (pyarrow's 1024 costs ~20% more, measured).
WRITE_BATCH_SIZE = 1 << 16


def part_name(index: int) -> str:
    """The file name of part ``index`` of a folder output."""
    return f"part-{index:05d}.parquet"


def is_part_name(name: str) -> bool:
    """Whether ``name`` is a part's file name (:func:`part_name`)."""
    return re.fullmatch(r"part-[0-9]{5,}\.parquet", name) is not None


def _plain(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def primitive_metadata(name: str, prim, names: Sequence[str] | None = None) -> dict:
    """What every file says about the primitive ``name`` it was rolled out from; ``names``:
    the runs' dimensions where they are not the primitive's (a pose run by joints)."""
    return {
        "primitive": name,
        "kind": prim.kind,
        "names": list(prim.names if names is None else names),
        "point_names": list(prim.point_names),
        "parameters": json.loads(json.dumps(prim.to_mapping(), default=_plain)),
    }


@dataclass(frozen=True)
class TableSpec:
    """One table's columns and metadata: plain values, sent to the workers as they are.

    table : ``runs`` or ``summary``
    columns : the column names, in order (the CSV header's)
    metadata : :func:`primitive_metadata` as JSON
    """

    table: str
    columns: tuple[str, ...]
    metadata: str

    @classmethod
    def of(cls, table: str, columns: Sequence[str], meta: Mapping) -> TableSpec:
        body = {"format": FORMATS[table], "version": VERSION, **meta}
        return cls(table, tuple(columns), json.dumps(body))

    def schema(self):
        """The Arrow schema: ``run`` int64, ``within_limits`` bool, :data:`TEXT_COLUMNS`
        strings, every other column float64."""
        import pyarrow as pa

        def type_of(c: str):
            if c in TEXT_COLUMNS:
                return pa.string()
            return {"run": pa.int64(), "within_limits": pa.bool_()}.get(c, pa.float64())

        fields = [pa.field(c, type_of(c), nullable=False) for c in self.columns]
        return pa.schema(fields, metadata={METADATA_KEY: self.metadata})


def runs_table(spec: TableSpec, traj, first_run: int):
    """The long-format rows of every run of ``traj`` (a BatchTrajectory), from run ``first_run``.

    traj.t : (n_steps,) shared by the runs; traj.x, v, a : (n_runs, n_steps, n_dims).
    """
    import pyarrow as pa

    R, n, d = traj.x.shape
    # Every column a contiguous row of one block, filled in one copy each. The block is
    # in Arrow's memory pool, which recycles what the written tables free: a fresh numpy
    # array of this size costs the kernel's page faults, 3 times the copy (measured).
    block = np.frombuffer(pa.allocate_buffer((2 + 3 * d) * R * n * 8), dtype=np.float64)
    block = block.reshape(2 + 3 * d, R, n)
    run = block[0].view(np.int64)
    run[:] = np.arange(first_run, first_run + R, dtype=np.int64)[:, None]
    block[1] = traj.t
    xva = block[2:].reshape(d, 3, R, n)  # column 2 + 3 j + k: dimension j's x, v or a
    for k, values in enumerate((traj.x, traj.v, traj.a)):
        xva[:, k] = values.transpose(2, 0, 1)
    cols = [run.reshape(-1), *(row.reshape(-1) for row in block[1:])]
    return pa.Table.from_arrays(cols, schema=spec.schema())


def summary_table(spec: TableSpec, runs, first_run: int):
    """The summary rows of :class:`dmpctl.jobs.summary.Runs`, numbered from ``first_run``."""
    import pyarrow as pa

    numbers = [runs.start, runs.goal, runs.duration, runs.final_error, runs.peak_vel]
    block = np.column_stack([*numbers, runs.peak_acc])
    cols: list = [np.arange(first_run, first_run + runs.n_runs, dtype=np.int64)]
    cols += [np.ascontiguousarray(block[:, j], dtype=float) for j in range(block.shape[1])]
    for name, values in runs.extra.items():  # names (a link's) as text, the rest as numbers
        text = name in TEXT_COLUMNS
        cols.append(pa.array([str(v) for v in values]) if text else np.asarray(values, float))
    cols.append(np.asarray(runs.within_limits, dtype=bool))
    if len(cols) != len(spec.columns):
        raise DataError(f"summary has {len(cols)} columns, its header {len(spec.columns)}")
    return pa.Table.from_arrays(cols, schema=spec.schema())


def column_codecs(table) -> dict[str, str]:
    """Per column, :data:`COMPRESSION` if it shrinks a sample of the column enough, else none.

    The sample: :data:`SAMPLE_VALUES` values in the middle of ``table`` (the file's
    first row group, so the choice depends on the rows only). A column of random floats
    stays uncompressed; ``run``, ``t`` and the columns a sweep repeats run after run
    are compressed.
    """
    import pyarrow as pa

    start = max(0, table.num_rows // 2 - SAMPLE_VALUES // 2)
    codecs = {}
    for name, column in zip(table.column_names, table.columns, strict=True):
        if pa.types.is_string(column.type):  # names (TEXT_COLUMNS): few, repeated
            codecs[name] = COMPRESSION
            continue
        block = np.ascontiguousarray(column.slice(start, SAMPLE_VALUES).to_numpy())
        packed = pa.compress(block.view(np.uint8), codec=COMPRESSION).size
        shrinks = block.nbytes > 0 and packed < COMPRESSED_BELOW * block.nbytes
        codecs[name] = COMPRESSION if shrinks else "none"
    return codecs


class TableWriter:
    """Rows of one table into one Parquet file, replacing ``path`` only on :meth:`close`.

    Row groups of exactly :data:`ROW_GROUP_ROWS` rows (the last fewer), whatever
    the tables given to :meth:`write`; each column compressed or not as
    :func:`column_codecs` of the first row group says. :meth:`abort` deletes the
    temporary file.
    """

    def __init__(self, path: str, spec: TableSpec) -> None:
        from dmpctl.io.atomic import PendingFile

        self.path = path
        self.spec = spec
        self.n_rows = 0
        self._schema = spec.schema()
        self._pending = PendingFile(path)
        self._held: list = []
        self._held_rows = 0
        self._writer = None  # opened on the first row group, which decides the codecs

    def _open(self, first) -> None:
        import pyarrow.parquet as pq

        self._writer = pq.ParquetWriter(
            str(self._pending.path),
            self._schema,
            compression=column_codecs(first),
            use_dictionary=["run"],
            write_statistics=["run"],
            write_batch_size=WRITE_BATCH_SIZE,
        )

    def write(self, table) -> None:
        """Append ``table``'s rows (its schema is the spec's)."""
        if not table.schema.equals(self._schema):
            raise DataError(f"{self.path}: rows with another schema: {table.schema.names}")
        self._held.append(table)
        self._held_rows += table.num_rows
        self.n_rows += table.num_rows
        if self._held_rows >= ROW_GROUP_ROWS:
            self._flush(last=False)

    def _flush(self, last: bool) -> None:
        import pyarrow as pa

        if not self._held:
            if last and self._writer is None:
                self._open(self._schema.empty_table())
            return
        held = pa.concat_tables(self._held)
        full = held.num_rows if last else held.num_rows - held.num_rows % ROW_GROUP_ROWS
        if self._writer is None:
            self._open(held.slice(0, min(held.num_rows, ROW_GROUP_ROWS)))
        if full:
            self._writer.write_table(held.slice(0, full), row_group_size=ROW_GROUP_ROWS)
        rest = held.slice(full)
        self._held = [rest] if rest.num_rows else []
        self._held_rows = rest.num_rows

    def close(self) -> dict:
        """Write what is held, close, rename over the target; the file's manifest entry."""
        try:
            self._flush(last=True)
            self._writer.close()
            size = os.path.getsize(self._pending.path)
            self._pending.commit()
        except BaseException:
            self.abort()
            raise
        return {"path": os.path.basename(self.path), "rows": self.n_rows, "bytes": size}

    def abort(self) -> None:
        """Delete the temporary file (nothing once :meth:`close` renamed it)."""
        if self._writer is not None:
            with contextlib.suppress(Exception):
                self._writer.close()
        self._pending.discard()


@contextlib.contextmanager
def open_table(path: str, spec: TableSpec) -> Iterator[TableWriter]:
    """A :class:`TableWriter` whose temporary file is deleted if the block fails.

    The block calls :meth:`TableWriter.close` (a writer left open is aborted).
    """
    writer = TableWriter(path, spec)
    try:
        yield writer
    except BaseException:
        writer.abort()
        raise
    writer.abort()  # a no-op once closed


def write_manifest(folder: str, spec: TableSpec, parts: Sequence[Mapping]) -> None:
    """The manifest of a folder output: the table, its metadata, and every part in run order.

    parts : per part ``path`` (its file name), ``first_run``, ``runs``, ``rows``, ``bytes``
    """
    from dmpctl.io.atomic import atomic_output

    body = {
        "format": MANIFEST_FORMAT,
        "version": VERSION,
        "table": spec.table,
        "columns": list(spec.columns),
        "metadata": json.loads(spec.metadata),
        "runs": sum(int(p["runs"]) for p in parts),
        "rows": sum(int(p["rows"]) for p in parts),
        "parts": [dict(p) for p in parts],
    }
    with atomic_output(os.path.join(folder, MANIFEST)) as fh:
        json.dump(body, fh, indent=1)
        fh.write("\n")


def read_metadata(path: str) -> dict:
    """The ``dmpctl`` metadata of a Parquet file written here."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(METADATA_KEY.encode())
    if raw is None:
        raise DataError(f"{path}: not a dmpctl Parquet file (no {METADATA_KEY!r} metadata)")
    return json.loads(raw)
