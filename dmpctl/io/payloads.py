"""One channel's message payloads in file order, a chunk of fixed-size records kept as one.

A recorder writes JointState or pose messages of one size, so that a chunk's message
records are a table of fixed-size rows (:func:`~dmpctl.io.mcap_chunks.same_length_block`).
:class:`Payloads` keeps such a table as one ``(n, size)`` numpy view of the decompressed
chunk, and other messages as bytes, in the order they were read. It reads like the list of
bytes it stands for (``len``, indexing, iteration, ``==``); :func:`length_groups` gives the
bulk CDR decoder (:mod:`dmpctl.io.msgdecode`) the messages of each payload length as one
``(n, length)`` uint8 array: for a table, the view itself, with no bytes object made per
message (2,000 of them cost 0.4 ms to slice and 0.1 ms to join again).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

import numpy as np


class Payloads(Sequence):
    """Payloads (bytes) in file order, as runs: lists of bytes and ``(n, size)`` uint8
    tables of same-length payloads."""

    def __init__(self, items: Iterable[bytes] = ()) -> None:
        self._runs: list[list[bytes] | np.ndarray] = []
        self._starts: list[int] = []  # index of each run's first payload
        self._n = 0
        self.extend(items)

    def _open_list(self) -> list[bytes]:
        if not self._runs or not isinstance(self._runs[-1], list):
            self._runs.append([])
            self._starts.append(self._n)
        return self._runs[-1]

    def append(self, payload: bytes) -> None:
        self._open_list().append(payload)
        self._n += 1

    def extend(self, payloads: Iterable[bytes]) -> None:
        items = list(payloads)
        if items:
            self._open_list().extend(items)
            self._n += len(items)

    def add_table(self, rows: np.ndarray) -> None:
        """Append the payloads that are the rows of ``rows (n, size)`` (uint8)."""
        if rows.shape[0]:
            self._runs.append(rows)
            self._starts.append(self._n)
            self._n += rows.shape[0]

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(self._n))]
        i = int(i)
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError("payload index out of range")
        run = int(np.searchsorted(self._starts, i, side="right")) - 1
        item = self._runs[run][i - self._starts[run]]
        return item.tobytes() if isinstance(item, np.ndarray) else item

    def __iter__(self) -> Iterator[bytes]:
        for run in self._runs:
            if isinstance(run, list):
                yield from run
            else:
                for row in run:
                    yield row.tobytes()

    def __eq__(self, other) -> bool:
        if not isinstance(other, Payloads | list | tuple):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))

    __hash__ = None  # mutable, like a list

    def __repr__(self) -> str:
        return f"Payloads({self._n} messages in {len(self._runs)} runs)"

    def table(self) -> np.ndarray | None:
        """All payloads as one ``(n, size)`` uint8 array if every run is a table of the same
        size (the view itself for one run), else None."""
        runs = self._runs
        if not runs or any(isinstance(r, list) for r in runs):
            return None
        if len({r.shape[1] for r in runs}) != 1:
            return None
        return runs[0] if len(runs) == 1 else np.concatenate(runs)


def length_groups(datas: Sequence[bytes]) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """``(indices, rows)`` for each payload length of ``datas``: the indices (k,) of its
    messages and their bytes as a ``(k, length)`` uint8 array, lengths in ascending order."""
    table = datas.table() if isinstance(datas, Payloads) else None
    if table is not None:
        yield np.arange(table.shape[0]), table
        return
    lengths = np.fromiter(map(len, datas), dtype=np.int64, count=len(datas))
    for length in np.unique(lengths):
        gi = np.flatnonzero(lengths == length)
        # every message of one length (the usual case): the list as it is
        group = datas if gi.size == len(datas) else [datas[i] for i in gi.tolist()]
        yield gi, np.frombuffer(b"".join(group), np.uint8).reshape(gi.size, length)
