"""Records of an MCAP chunk read at once, where they allow it."""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Table:
    """A chunk's message records of one size, read at once: channel ids ``cids (n,)``,
    log times (n ints) and the payloads as the rows of ``rows (n, size)``, a uint8 view of
    the chunk's bytes."""

    cids: np.ndarray
    log_times: list[int]
    rows: np.ndarray

    def messages(self) -> list[tuple[int, int, bytes]]:
        """(channel id, log time, payload) each, as the record loop reads them."""
        payloads = [row.tobytes() for row in self.rows]
        return list(zip(self.cids.tolist(), self.log_times, payloads, strict=True))


def same_length_messages(buf: bytes, off: int) -> Table | None:
    """The messages of a chunk from ``off`` if the rest is message records of one length.

    Else None. What the record loop of :func:`dmpctl.io.mcap.scan` reads from them (a
    recorder's chunk of fixed-size messages after its schema and channel records: JointState
    with the same joints, poses), with the record headers read by numpy at once instead of
    one by one, and the payloads left where they are.
    """
    n = len(buf) - off
    op, length = struct.unpack_from("<BQ", buf, off)
    size = 9 + length
    if op != 0x05 or length < 22 or n % size or n < 2 * size:  # 0x05: Opcode.MESSAGE
        return None
    rec = np.frombuffer(buf, np.uint8, offset=off).reshape(n // size, size)
    if (rec[:, :9] != rec[0, :9]).any():  # every record: the same opcode and length
        return None
    cids = rec[:, 9:11].copy().view("<u2")[:, 0]
    log_times = rec[:, 15:23].copy().view("<u8")[:, 0].tolist()
    return Table(cids, log_times, rec[:, 31:])
