"""Payloads kept as tables of fixed-size records read like the bytes they stand for, and an
MCAP written by mcap-ros2's writer decodes to the same demonstrations either way."""

from __future__ import annotations

import numpy as np
import pytest
from mcap_helpers import expected, joint_messages, ros2_file

import dmpctl.io.mcap as mc
from dmpctl.io import read_demos
from dmpctl.io.payloads import Payloads, length_groups


def _table(first: int, n: int, size: int) -> np.ndarray:
    return np.array([[(first + k + j) % 256 for j in range(size)] for k in range(n)], np.uint8)


def test_payloads_read_as_the_list_of_bytes():
    rows = _table(0, 4, 5)
    items = [b"ab", b"cde"]
    p = Payloads(items)
    p.add_table(rows)
    p.append(b"z")
    p.add_table(_table(9, 2, 5))
    want = items + [r.tobytes() for r in rows] + [b"z"] + [r.tobytes() for r in _table(9, 2, 5)]
    assert len(p) == len(want) == 9
    assert list(p) == want and p == want and p == Payloads(want)
    assert [p[k] for k in range(-9, 9)] == want + want
    assert p[2:7:2] == want[2:7:2]
    with pytest.raises(IndexError):
        p[9]
    assert p.table() is None  # lists among the runs
    assert p != want[:-1]


def test_tables_of_one_size_are_one_array_and_group_as_the_list_does():
    p = Payloads()
    p.add_table(_table(0, 3, 6))
    p.add_table(_table(5, 2, 6))
    np.testing.assert_array_equal(p.table(), np.concatenate([_table(0, 3, 6), _table(5, 2, 6)]))
    one = Payloads()
    one.add_table(t := _table(1, 3, 6))
    assert one.table() is t  # no copy
    mixed = [b"x" * 6, b"yy", b"z" * 6]
    for datas in (p, list(p), mixed):
        got = [(gi.tolist(), rows.tobytes()) for gi, rows in length_groups(datas)]
        want = {}
        for i, d in enumerate(datas):
            want.setdefault(len(d), []).append(i)
        assert [g for g, _ in got] == [want[k] for k in sorted(want)]
        assert [b for _, b in got] == [b"".join(datas[i] for i in want[k]) for k in sorted(want)]


@pytest.mark.parametrize("chunk_size", [600, 1 << 20])
def test_mcap_tables_decode_as_message_by_message(tmp_path, monkeypatch, chunk_size):
    path = ros2_file(tmp_path / "a.mcap", joint_messages(n=40), chunk_size=chunk_size)
    calls = []
    real = mc.same_length_messages

    def spy(buf, off):
        calls.append(out := real(buf, off))
        return out

    monkeypatch.setattr(mc, "same_length_messages", spy)
    (fast,) = read_demos(path)
    monkeypatch.setattr(mc, "same_length_messages", lambda b, o: None)
    (slow,) = read_demos(path)
    assert any(c is not None for c in calls)  # the table path was taken
    np.testing.assert_array_equal(fast.y, expected(40))
    np.testing.assert_array_equal(fast.y, slow.y)
    np.testing.assert_array_equal(fast.t, slow.t)
    assert fast.meta == slow.meta
