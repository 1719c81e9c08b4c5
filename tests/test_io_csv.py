"""CSV demonstrations: every accepted variant and every bad input, with the exact message."""

from __future__ import annotations

import io
import re
import sys

import numpy as np
import pytest

from dmpctl.errors import DataError, UsageError
from dmpctl.io import read_demos
from dmpctl.io.csv import read_csv

ROWS = "".join(f"{k / 10:g},{k},{2 * k}\n" for k in range(6))  # t = 0 .. 0.5


def exact(message: str) -> str:
    return "^" + re.escape(message) + "$"


def write(tmp_path, text: str | bytes, name: str = "demo.csv") -> str:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return str(p)


def test_basic_comma(tmp_path):
    p = write(tmp_path, "t,x,y\n" + ROWS)
    (d,) = read_demos(p)
    assert d.names == ("x", "y")
    np.testing.assert_array_equal(d.t, [0, 0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_array_equal(d.y[:, 0], np.arange(6))
    np.testing.assert_array_equal(d.y[:, 1], 2 * np.arange(6))
    assert d.source == p
    assert d.meta["path"] == p
    assert len(d.meta["sha256"]) == 64
    assert d.meta["columns"] == ["x", "y"]
    assert d.meta["kind"] == "position"
    assert d.meta["format"] == "csv"
    assert d.meta["time_column"] == "t"


def test_tab_comments_blank_lines_crlf_and_spaces(tmp_path):
    text = "# recorded by hand\r\n\r\ntime\t j1 \tj2\r\n# mid comment\r\n" + "".join(
        f"{k / 10:g}\t {k} \t{-k}\r\n" for k in range(5)
    )
    p = write(tmp_path, text, "demo.tsv")
    (d,) = read_demos(p)
    assert d.names == ("j1", "j2")
    assert d.meta["delimiter"] == "\t"
    assert d.meta["kind"] == "joint"
    np.testing.assert_array_equal(d.y[:, 1], -np.arange(5))


@pytest.mark.parametrize("col", ["t", "time", "timestamp", "Time", "TIMESTAMP"])
def test_time_column_names(tmp_path, col):
    (d,) = read_demos(write(tmp_path, f"a,{col},b\n" + "".join(f"1,{k},2\n" for k in range(5))))
    assert d.names == ("a", "b")
    np.testing.assert_array_equal(d.t, np.arange(5.0))


def test_time_column_argument(tmp_path):
    p = write(tmp_path, "stamp,x\n" + "".join(f"{k},{k}\n" for k in range(5)))
    (d,) = read_demos(p, time_column="stamp")
    assert d.names == ("x",)
    assert d.meta["time_column"] == "stamp"


@pytest.mark.parametrize(("unit", "scale"), [("s", 1), ("ms", 1e3), ("us", 1e6), ("ns", 1e9)])
def test_time_units(tmp_path, unit, scale):
    p = write(tmp_path, "t,x\n" + "".join(f"{k * 25 * scale / 1000:g},{k}\n" for k in range(5)))
    (d,) = read_demos(p, time_unit=unit)
    np.testing.assert_allclose(d.t, np.arange(5) * 0.025, rtol=1e-12)
    assert d.meta["time_unit"] == unit


def test_columns_pick_and_order(tmp_path):
    p = write(tmp_path, "t,x,y,z\n" + "".join(f"{k},{k},{10 * k},{100 * k}\n" for k in range(5)))
    (d,) = read_demos(p, columns=["z", "x"])
    assert d.names == ("z", "x")
    np.testing.assert_array_equal(d.y[:, 0], 100 * np.arange(5))
    (d,) = read_demos(p, columns="y,x")  # the CLI's comma-separated form
    assert d.names == ("y", "x")


def test_text_column_is_skipped(tmp_path):
    p = write(tmp_path, "t,x,label\n" + "".join(f"{k},{k},phase{k}\n" for k in range(5)))
    (d,) = read_demos(p)
    assert d.names == ("x",)
    assert d.meta["skipped_columns"] == ["label"]


def test_demo_column_groups_rows(tmp_path):
    rows = [f"a,{k},{k}" for k in range(5)] + [f"b,{k},{-k}" for k in range(6)] + ["a,5,5"]
    p = write(tmp_path, "demo,t,x\n" + "\n".join(rows) + "\n")
    a, b = read_demos(p)
    assert (a.meta["demo"], b.meta["demo"]) == ("a", "b")
    assert (a.n_steps, b.n_steps) == (6, 6)
    assert a.source == f"{p} (demo a)"
    np.testing.assert_array_equal(b.y[:, 0], -np.arange(6))


def test_stdin(tmp_path, monkeypatch):
    data = "t,x\n" + "".join(f"{k},{k}\n" for k in range(5))
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data.encode())))
    (d,) = read_demos("-")
    assert d.source == "<stdin>"
    assert d.n_steps == 5


def test_text_stream():
    data = io.StringIO("t,x\n" + "".join(f"{k},{k}\n" for k in range(5)))
    (d,) = read_demos(data)
    assert d.n_steps == 5
    assert d.source == "<stream>"


def test_dedupe_keeps_first(tmp_path):
    p = write(tmp_path, "t,x\n0,0\n0.1,1\n0.1,99\n0.1,98\n0.2,2\n0.3,3\n0.4,4\n")
    (d,) = read_demos(p, dedupe=True)
    np.testing.assert_array_equal(d.y[:, 0], [0, 1, 2, 3, 4])
    assert d.meta["dropped_repeats"] == 2


def test_pose_csv_kind(tmp_path):
    rows = "".join(f"{k},{k},0,0,1,0,0,0\n" for k in range(5))
    (d,) = read_demos(write(tmp_path, "t,x,y,z,qw,qx,qy,qz\n" + rows))
    assert d.meta["kind"] == "pose"
    assert d.units == ("m", "m", "m", "", "", "", "")


def test_pose_columns_in_ros_order_are_reordered(tmp_path):
    rows = "".join(f"{k},0.6,0,0,0.8,{k},{2 * k},{3 * k}\n" for k in range(5))
    (d,) = read_demos(write(tmp_path, "t,qx,qy,qz,qw,x,y,z\n" + rows))
    assert d.names == ("x", "y", "z", "qw", "qx", "qy", "qz")
    np.testing.assert_array_equal(d.y[2], [2, 4, 6, 0.8, 0.6, 0, 0])


def test_pose_csv_zero_quaternion(tmp_path):
    rows = "".join(f"{k},{k},0,0,{int(k != 3)},0,0,0\n" for k in range(5))
    p = write(tmp_path, "t,x,y,z,qw,qx,qy,qz\n" + rows)
    with pytest.raises(DataError, match=exact(f"{p}:5: the quaternion (qw, qx, qy, qz) is zero")):
        read_demos(p)


# --- bad input: one exact message each ---------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "{p}: empty file"),
        ("# only\n# comments\n\n", "{p}: empty file"),
        ("t,x,y\n", "{p}: header only, no data rows"),
        ("t,x,y\n# no rows\n", "{p}: header only, no data rows"),
        (
            "a,b\n1,2\n",
            "{p}: no time column (looked for 't', 'time', 'timestamp'; pass time_column=NAME); "
            "columns: a, b",
        ),
        ("t,x\n0,1\n0.1,abc\n", "{p}:3: column 'x': not a number: 'abc'"),
        ("t,x\n0,1\n0.1,\n", "{p}:3: column 'x': empty cell"),
        ("t,x\n0,1\n# c\n0.1,nan\n", "{p}:4: column 'x': NaN or inf ('nan')"),
        ("t,x\n0,1\ninf,2\n", "{p}:3: column 't': NaN or inf ('inf')"),
        ("t,x,y\n0,1,2\n0.1,2\n", "{p}:3: expected 3 fields, found 2"),
        (
            "t,x\n0,0\n0.1,1\n0.1,2\n0.2,3\n0.3,4\n",
            "{p}:4: repeated timestamp t = 0.1 (dedupe=True keeps the first sample)",
        ),
        (
            "t,x\n0,0\n0.1,1\n0.05,2\n0.2,3\n0.3,4\n",
            "{p}:4: decreasing timestamp t = 0.05 after 0.1",
        ),
        ("t,x\n0,0\n1,1\n2,2\n", "{p}: demonstration has 3 samples; at least 5 are needed"),
        (
            "0,1\n1,2\n",
            "{p}:1: no header row (the first row is data); name the file's columns, in order, "
            "with columns=NAME,... (ros2 topic echo --csv writes none)",
        ),
        ("t,x,x\n0,1,2\n", "{p}:1: duplicate column name 'x'"),
        ("t,,x\n0,1,2\n", "{p}:1: column 2 has an empty name"),
        ("t\n0\n1\n", "{p}: no numeric dimension columns besides 't'"),
        ("t,x\n0,1\x00\n", "{p}:2: contains a NUL byte; is this a text file?"),
        ('t,x\n0,"1\n', "{p}:2: malformed CSV (unexpected end of data)"),
    ],
)
def test_bad_csv(tmp_path, text, message):
    p = write(tmp_path, text)
    with pytest.raises(DataError, match=exact(message.format(p=p))):
        read_demos(p)


def test_not_utf8(tmp_path):
    p = write(tmp_path, b"t,x\n0,\xff\n")
    with pytest.raises(
        DataError, match=exact(f"{p}: not UTF-8 text (byte 0xff at offset 6); is this a CSV file?")
    ):
        read_demos(p)


def test_missing_time_column_argument(tmp_path):
    p = write(tmp_path, "t,x\n0,1\n")
    with pytest.raises(DataError, match=exact(f"{p}: no time column 'stamp'; columns: t, x")):
        read_demos(p, time_column="stamp")


def test_missing_column(tmp_path):
    p = write(tmp_path, "t,x,y\n" + ROWS)
    with pytest.raises(DataError, match=exact(f"{p}: no column 'z'; columns: t, x, y")):
        read_demos(p, columns=["x", "z"])
    with pytest.raises(
        DataError, match=exact(f"{p}: column 't' is the time column, not a dimension")
    ):
        read_demos(p, columns=["t"])


def test_demo_group_too_short(tmp_path):
    rows = [f"a,{k},{k}" for k in range(5)] + [f"b,{k},{k}" for k in range(2)]
    p = write(tmp_path, "demo,t,x\n" + "\n".join(rows) + "\n")
    with pytest.raises(
        DataError, match=exact(f"{p} (demo b): demonstration has 2 samples; at least 5 are needed")
    ):
        read_demos(p)


def test_no_such_file(tmp_path):
    p = str(tmp_path / "missing.csv")
    with pytest.raises(DataError, match=exact(f"{p}: no such file")):
        read_demos(p)
    with pytest.raises(DataError, match=exact(f"{tmp_path}: is a folder, not a file")):
        read_demos(tmp_path)


def test_bad_arguments(tmp_path):
    p = write(tmp_path, "t,x\n" + ROWS)
    with pytest.raises(UsageError, match="time unit must be one of s, ms, us, ns; got 'h'"):
        read_csv(p, time_unit="h")
    with pytest.raises(UsageError, match="format must be one of csv, mcap, rosbag, got 'xls'"):
        read_demos(p, fmt="xls")


def test_format_sniffed_without_extension(tmp_path):
    p = write(tmp_path, "t,x\n" + "".join(f"{k},{k}\n" for k in range(5)), "demo.data")
    (d,) = read_demos(p)
    assert d.meta["format"] == "csv"
