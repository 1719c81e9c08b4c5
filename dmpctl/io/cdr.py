"""Bulk decoding of CDR JointState and PoseStamped messages with numpy.

Messages whose bytes before the values are identical (the same header layout, frame id and
joint names) share one layout: their values are one strided view of the stacked messages,
read without a Python object per message (mcap-ros2's decoder costs about 15 us a
message). :mod:`dmpctl.io.msgdecode` uses it for the standard definitions.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence

import numpy as np

#: Distinct byte layouts tried in bulk per message length before decoding one by one.
MAX_LAYOUTS = 32


def align(off: int, n: int) -> int:
    # CDR aligns relative to the end of the 4-byte encapsulation header
    return off + (-(off - 4)) % n


def cdr_string(data: bytes, off: int, e: str) -> tuple[str, int]:
    off = align(off, 4)
    (n,) = struct.unpack_from(e + "I", data, off)
    off += 4
    if off + n > len(data):
        raise ValueError("string runs past the end of the message")
    s = data[off : off + n - 1].decode("utf-8") if n > 1 else ""
    return s, off + n


def joint_layout(data: bytes) -> tuple[str, int, int, tuple[str, ...]]:
    """(endianness, offset of positions, number of positions, joint names) of a CDR message."""
    e = "<" if data[1] & 1 else ">"
    _, off = cdr_string(data, 12, e)  # frame_id
    off = align(off, 4)
    (count,) = struct.unpack_from(e + "I", data, off)
    if count > len(data):
        raise ValueError("name count larger than the message")
    off += 4
    names = []
    for _ in range(count):
        s, off = cdr_string(data, off, e)
        names.append(s)
    off = align(off, 4)
    (npos,) = struct.unpack_from(e + "I", data, off)
    off = align(off + 4, 8)
    if off + 8 * npos > len(data):
        raise ValueError("positions run past the end of the message")
    return e, off, npos, tuple(names)


def pose_layout(data: bytes) -> tuple[str, int, int, tuple[str, ...]]:
    """(endianness, offset of the 7 pose values, 7, ()) of a CDR PoseStamped."""
    e = "<" if data[1] & 1 else ">"
    _, off = cdr_string(data, 12, e)
    off = align(off, 8)
    if off + 56 > len(data):
        raise ValueError("pose runs past the end of the message")
    return e, off, 7, ()


def bulk_values(datas: Sequence[bytes], layout_fn, on_error) -> Iterable[tuple]:
    """Group messages by identical layout bytes; yield (indices, layout, values, sec, nsec).

    ``values`` has shape (len(indices), n_values). The stamp sits at bytes 4..12 of every
    CDR message with a std_msgs/Header first.
    """
    from dmpctl.io.payloads import length_groups

    for gi, buf in length_groups(datas):
        if buf.shape[1] < 16:
            on_error(int(gi[0]), "message is too short")
        rest = np.arange(gi.size)
        tries = 0
        while rest.size:
            r0 = int(rest[0])
            if tries >= MAX_LAYOUTS:
                # Too many distinct layouts (e.g. names shuffled in every message): one by one
                for r in rest:
                    yield _one(datas, int(gi[r]), layout_fn, on_error)
                break
            tries += 1
            try:
                layout = layout_fn(datas[gi[r0]])
            except (ValueError, struct.error, IndexError) as ex:
                on_error(int(gi[r0]), str(ex))
            e, off, n = layout[0], layout[1], layout[2]
            # no copy of the rows while all are left (the usual case: one layout)
            cur = buf if rest.size == gi.size else buf[rest]
            match = _same_bytes(cur, buf[r0], 0, 4) & _same_bytes(cur, buf[r0], 12, off)
            rows = rest[match]
            sub = cur if rows.size == cur.shape[0] else buf[rows]
            values = sub[:, off : off + 8 * n].copy().view(e + "f8")
            sec = sub[:, 4:8].copy().view(e + "i4")[:, 0]
            nsec = sub[:, 8:12].copy().view(e + "u4")[:, 0]
            yield gi[rows], layout, values, sec, nsec
            rest = rest[~match]


def _same_bytes(rows: np.ndarray, ref: np.ndarray, a: int, b: int) -> np.ndarray:
    """Whether bytes ``a:b`` of each row of ``rows (k, length)`` (uint8) are those of
    ``ref``, (k,) bool: one comparison of ``b - a`` bytes a row (a void view)."""
    if b <= a:
        return np.ones(rows.shape[0], dtype=bool)
    block = np.ascontiguousarray(rows[:, a:b]).view(f"V{b - a}")[:, 0]
    return block == np.ascontiguousarray(ref[a:b]).view(f"V{b - a}")[0]


def _one(datas, i, layout_fn, on_error):
    try:
        layout = layout_fn(datas[i])
        e, off, n = layout[0], layout[1], layout[2]
        values = np.array(struct.unpack_from(f"{e}{n}d", datas[i], off), dtype=float)[None, :]
        sec, nsec = struct.unpack_from(e + "iI", datas[i], 4)
    except (ValueError, struct.error, IndexError) as ex:
        on_error(i, str(ex))
    return np.array([i]), layout, values, np.array([sec]), np.array([nsec])
