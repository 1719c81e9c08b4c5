"""Records of an MCAP chunk read at once, where they allow it."""

from __future__ import annotations

import struct

import numpy as np


def same_length_messages(buf: bytes, off: int) -> list[tuple[int, int, bytes]] | None:
    """The messages of a chunk from ``off`` if the rest is message records of one length.

    Else None. What the record loop of :func:`dmpctl.io.mcap.scan` returns for them (a
    recorder's chunk of fixed-size messages after its schema and channel records: JointState
    with the same joints, poses), with the record headers read by numpy at once instead of
    one by one: (channel id, log time, payload) each.
    """
    n = len(buf) - off
    op, length = struct.unpack_from("<BQ", buf, off)
    size = 9 + length
    if op != 0x05 or length < 22 or n % size or n < 2 * size:  # 0x05: Opcode.MESSAGE
        return None
    rec = np.frombuffer(buf, np.uint8, offset=off).reshape(n // size, size)
    if (rec[:, :9] != rec[0, :9]).any():  # every record: the same opcode and length
        return None
    cids = rec[:, 9:11].copy().view("<u2")[:, 0].tolist()
    log_times = rec[:, 15:23].copy().view("<u8")[:, 0].tolist()
    payloads = [buf[k + 31 : k + size] for k in range(off, len(buf), size)]
    return list(zip(cids, log_times, payloads, strict=True))
