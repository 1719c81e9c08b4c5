"""CSV as tools export it: pandas ``to_csv``, ``rostopic echo -p``, ``ros2 topic echo --csv``,
epoch time stamps in ns/us/ms; and the warnings about dimensions that are no movement.

Fixtures are written by pandas or by hand in the tools' own formats (rostopic's ``%time``
header and integer-nanosecond stamps; ros2's headerless rows), never by dmpctl.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pandas as pd
import pytest
from cli_helpers import run

from dmpctl.cli.main import for_the_command_line
from dmpctl.errors import DataError, DmpctlNote, DmpctlWarning
from dmpctl.io import read_demos
from dmpctl.io.csv_exports import compress, detect_time_unit
from dmpctl.io.preprocess import dimension_warnings
from dmpctl.learning import LearnOptions, fit, fit_quality, read_file

JOINTS = [f"panda_joint{k + 1}" for k in range(7)]
T = np.round(np.linspace(0.0, 2.0, 201), 12)  # 100 Hz, 2 s
NS0 = 1_700_000_000_000_000_000  # 2023-11-14 22:13:20 UTC, in ns
#: The fit error of 50 kernels on this demo (rad), measured on the plain CSV: 5.3e-6.
KERNEL_RMSE = 1e-5


def exact(message: str) -> str:
    return "^" + re.escape(message) + "$"


def joint_motion() -> np.ndarray:
    """A smooth reach of seven joints, shape (201, 7): each joint moves, none alike."""
    s = 0.5 - 0.5 * np.cos(np.pi * T / 2.0)
    return np.column_stack(
        [0.05 * k + 0.1 * (k + 1) * s + 0.02 * np.sin(3 * T + k) for k in range(7)]
    )


def stamps_ns() -> np.ndarray:
    return NS0 + np.round(T * 1e9).astype(np.int64)


def plain_csv(tmp_path) -> str:
    df = pd.DataFrame(joint_motion(), columns=JOINTS)
    df.insert(0, "t", T)
    p = tmp_path / "plain.csv"
    df.to_csv(p, index=False)
    return str(p)


def rostopic_joint_states(tmp_path, name="rostopic.csv", names=None) -> str:
    """What ``rostopic echo -p /joint_states > f.csv`` writes for sensor_msgs/JointState."""
    y = joint_motion()
    v = np.gradient(y, T, axis=0)
    ns = stamps_ns()
    n = len(JOINTS)
    header = ["%time", "field.header.seq", "field.header.stamp", "field.header.frame_id"]
    header += [
        f"field.{f}{k}" for f in ("name", "position", "velocity", "effort") for k in range(n)
    ]
    lines = [",".join(header)]
    for i in range(T.size):
        row = [str(ns[i]), str(4711 + i), str(ns[i]), ""]
        row += (names or (lambda i: JOINTS))(i)
        row += [repr(float(a)) for a in y[i]] + [repr(float(a)) for a in v[i]] + ["0.0"] * n
        lines.append(",".join(row))
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return str(p)


def notes_of(fn, *args, **kw):
    """``fn(*args, **kw)`` and the DmpctlNote messages it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args, **kw)
    return out, [str(w.message) for w in caught if issubclass(w.category, DmpctlNote)]


# --- pandas to_csv ------------------------------------------------------------------------


def test_pandas_index_is_ignored(tmp_path):
    df = pd.DataFrame(joint_motion(), columns=JOINTS)
    df.insert(0, "t", T)
    p = tmp_path / "indexed.csv"
    df.to_csv(p)  # with the index, under an empty name
    assert p.read_text().startswith(",t,panda_joint1,")
    ((d,), notes) = notes_of(read_demos, str(p))
    ((plain,),) = [read_demos(plain_csv(tmp_path))]
    assert notes == []
    assert d.names == tuple(JOINTS)
    np.testing.assert_array_equal(d.t, plain.t)
    np.testing.assert_array_equal(d.y, plain.y)
    (d,) = read_demos(str(p), columns=["panda_joint3", "panda_joint1"])
    np.testing.assert_array_equal(d.y, plain.y[:, [2, 0]])


def test_pandas_filtered_and_concatenated_index(tmp_path):
    df = pd.DataFrame({"t": T, "x": np.sin(T)})
    two = pd.concat([df.iloc[20:120].assign(demo="a"), df.iloc[50:150].assign(demo="b")])
    p = tmp_path / "two.csv"
    two.to_csv(p)  # index 20..119 then 50..149
    a, b = read_demos(str(p))
    assert (a.n_steps, b.n_steps) == (100, 100)
    np.testing.assert_array_equal(b.t, T[50:150])


@pytest.mark.parametrize("tz", [None, "UTC"])
def test_pandas_datetime_index_is_the_time(tmp_path, tz):
    idx = pd.to_datetime(stamps_ns(), unit="ns")
    df = pd.DataFrame(joint_motion()[:, :2], columns=["a", "b"], index=idx)
    if tz:
        df.index = df.index.tz_localize(tz)
    p = tmp_path / "dated.csv"
    df.to_csv(p)
    ((d,), notes) = notes_of(read_demos, str(p))
    assert notes == [
        f"{p}: the unnamed first column (a pandas DatetimeIndex) is the time, "
        "in seconds since the epoch"
    ]
    assert d.names == ("a", "b")
    np.testing.assert_allclose(d.t - d.t[0], T, atol=1e-6)
    assert d.t[0] == pytest.approx(NS0 / 1e9, abs=1e-6)


def test_unnamed_first_column_that_is_no_index(tmp_path):
    p = tmp_path / "odd.csv"
    p.write_text(",t,x\n" + "".join(f"a{k},{k / 10},{k}\n" for k in range(6)))
    with pytest.raises(DataError, match=exact(f"{p}:1: column 1 has an empty name")):
        read_demos(str(p))


# --- rostopic echo -p ---------------------------------------------------------------------


ROSTOPIC_NOTE = (
    "{p}: rostopic echo -p columns: time %time (ns); dimensions field.position0..6 as "
    + ", ".join(JOINTS)
    + " (named after field.name0..6); left out field.header.seq, field.header.stamp, "
    "field.header.frame_id, field.name0..6, field.velocity0..6, field.effort0..6"
)


def test_rostopic_joint_states(tmp_path):
    p = rostopic_joint_states(tmp_path)
    ((d,), notes) = notes_of(read_demos, p)
    assert notes == [ROSTOPIC_NOTE.format(p=p)]
    assert d.names == tuple(JOINTS)
    assert d.meta["time_unit"] == "ns" and d.meta["time_column"] == "%time"
    np.testing.assert_allclose(d.t, stamps_ns() / 1e9, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(d.y, joint_motion())


def test_rostopic_columns_by_joint_or_field_name(tmp_path):
    p = rostopic_joint_states(tmp_path)
    ((d,), notes) = notes_of(read_demos, p, columns=["panda_joint2", "field.velocity0"])
    assert d.names == ("panda_joint2", "velocity0")
    np.testing.assert_array_equal(d.y[:, 0], joint_motion()[:, 1])
    assert notes == [
        f"{p}: rostopic echo -p columns: time %time (ns); dimensions field.position1, "
        "field.velocity0 as panda_joint2, velocity0 (named after field.name0..6); left out "
        "field.header.seq, field.header.stamp, field.header.frame_id, field.name0..6, "
        "field.position0, field.position2..6, field.velocity1..6, field.effort0..6"
    ]


def test_rostopic_learns_what_the_plain_csv_learns(tmp_path):
    """Same motion as rostopic writes it and as a plain CSV: both fit within the kernel
    error, and the rostopic-learned primitive reproduces the plain demonstration."""
    opts = LearnOptions()
    with warnings.catch_warnings():
        warnings.simplefilter("error", DmpctlWarning)  # no dimension is warned about
        warnings.simplefilter("ignore", DmpctlNote)
        ros = read_file(rostopic_joint_states(tmp_path), opts)
        plain = read_file(plain_csv(tmp_path), opts)
    p_ros, p_plain = fit(ros, opts), fit(plain, opts)
    assert p_ros.names == p_plain.names == tuple(JOINTS)
    assert fit_quality(p_plain, plain)["rmse"] < KERNEL_RMSE
    assert fit_quality(p_ros, ros)["rmse"] < KERNEL_RMSE
    assert fit_quality(p_ros, plain)["rmse"] < KERNEL_RMSE
    assert p_ros.tau == pytest.approx(p_plain.tau, abs=1e-6)


def test_rostopic_pose_stamped_is_a_pose(tmp_path):
    """geometry_msgs/PoseStamped: position.x .. orientation.w become x y z qw qx qy qz."""
    ns = stamps_ns()
    header = "%time,field.header.seq,field.header.stamp,field.header.frame_id,"
    header += "field.pose.position.x,field.pose.position.y,field.pose.position.z,"
    header += "field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,"
    header += "field.pose.orientation.w"
    half = 0.25 * T  # rotation angle / 2 about z
    rows = [
        f"{ns[i]},{i},{ns[i]},base,{0.3 + 0.1 * T[i]:.17g},{0.2 * T[i]:.17g},0.5,0.0,0.0,"
        f"{np.sin(half[i]):.17g},{np.cos(half[i]):.17g}"
        for i in range(T.size)
    ]
    p = tmp_path / "pose.csv"
    p.write_text(header + "\n" + "\n".join(rows) + "\n")
    ((d,), notes) = notes_of(read_demos, str(p))
    assert d.names == ("x", "y", "z", "qw", "qx", "qy", "qz")
    assert d.meta["kind"] == "pose"
    np.testing.assert_allclose(d.y[:, 3], np.cos(half))
    assert notes == [
        f"{p}: rostopic echo -p columns: time %time (ns); dimensions field.pose.position.x, "
        "field.pose.position.y, field.pose.position.z, field.pose.orientation.w, "
        "field.pose.orientation.x, field.pose.orientation.y, field.pose.orientation.z as "
        "x, y, z, qw, qx, qy, qz; left out field.header.seq, field.header.stamp, "
        "field.header.frame_id"
    ]


def test_rostopic_joint_names_that_change(tmp_path):
    swapped = [JOINTS[1], JOINTS[0], *JOINTS[2:]]
    p = rostopic_joint_states(tmp_path, names=lambda i: JOINTS if i < 50 else swapped)
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:52: field.name0 changes from 'panda_joint1' to 'panda_joint2'; "
            "split the file where the joints change"
        ),
    ):
        read_demos(p)


# --- ros2 topic echo --csv: no header -----------------------------------------------------


def ros2_echo_pose(tmp_path) -> str:
    """``ros2 topic echo --csv /pose`` (geometry_msgs/PoseStamped): header.stamp.sec,
    .nanosec, frame_id, position x y z, orientation x y z w; no header row."""
    ns = stamps_ns()
    rows = [
        f"{ns[i] // 10**9},{ns[i] % 10**9},base,{0.3 + 0.1 * T[i]:.17g},{0.2 * T[i]:.17g},0.5,"
        "0.0,0.0,0.0,1.0"
        for i in range(T.size)
    ]
    p = tmp_path / "echo.csv"
    p.write_text("\n".join(rows) + "\n")
    return str(p)


def test_ros2_echo_csv_needs_columns(tmp_path):
    p = ros2_echo_pose(tmp_path)
    message = (
        f"{p}:1: no header row (the first row is data); name the file's columns, in order, "
        "with columns=NAME,... (ros2 topic echo --csv writes none)"
    )
    with pytest.raises(DataError, match=exact(message)):
        read_demos(p)
    r = run("learn", p, "--name", "x", "--library", tmp_path / "l.h5")
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {p}:1: no header row (the first row is data); name the file's columns, in "
        "order, with --columns NAME,... (ros2 topic echo --csv writes none)\n"
    )
    assert not (tmp_path / "l.h5").exists()


def test_ros2_echo_csv_named_by_columns(tmp_path):
    p = ros2_echo_pose(tmp_path)
    names = "sec,nanosec,frame,x,y,z,qx,qy,qz,qw"
    ((d,), notes) = notes_of(read_demos, p, columns=names)
    assert notes == [f"{p}: time = sec + nanosec / 1e9 (a ROS 2 stamp)"]
    assert d.names == ("x", "y", "z", "qw", "qx", "qy", "qz")
    np.testing.assert_allclose(d.t, stamps_ns() / 1e9, rtol=0, atol=1e-6)
    np.testing.assert_allclose(d.y[:, 0], 0.3 + 0.1 * T)
    # fewer names leave the rest out; "-" leaves one out
    ((d,), notes) = notes_of(read_demos, p, columns="sec,nanosec,-,x,-,z")
    assert d.names == ("x", "z") and len(notes) == 1
    # an unnamed first column of a file without a header is left out, not taken for an index
    ((d,), notes) = notes_of(read_demos, p, columns="-,nanosec,frame,x,y", time_column="y")
    assert d.names == ("nanosec", "x") and notes == []
    np.testing.assert_allclose(d.t, 0.2 * T)
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:1: no header row, and columns=NAME,... names 11 columns; the rows have 10 fields"
        ),
    ):
        read_demos(p, columns=names + ",extra")
    r = run("learn", p, "--name", "x", "--columns", names + ",extra", "--library", tmp_path / "l")
    assert r.exit_code == 1 and r.stderr == (
        f"Error: {p}:1: no header row, and --columns NAME,... names 11 columns; "
        "the rows have 10 fields\n"
    )


# --- time units ---------------------------------------------------------------------------


def write_timed(tmp_path, times, name="timed.csv", col="timestamp") -> str:
    y = joint_motion()[:, :2]
    p = tmp_path / name
    pd.DataFrame({col: times, "a": y[:, 0], "b": y[:, 1]}).to_csv(p, index=False)
    return str(p)


@pytest.mark.parametrize(
    ("unit", "times", "why"),
    [
        ("ns", stamps_ns(), "nanoseconds since the epoch"),
        ("us", stamps_ns() // 1000, "microseconds since the epoch"),
        ("ms", stamps_ns() // 10**6, "milliseconds since the epoch"),
        ("ms", np.round(T * 1e3).astype(int), "milliseconds (a step of 10 would be 0.01 s)"),
        ("us", np.round(T * 1e6).astype(int), "microseconds (a step of 10000 would be 0.01 s)"),
        ("ns", np.round(T * 1e9).astype(np.int64), "nanoseconds (a step of 1e+07 would be 0.01 s)"),
    ],
)
def test_time_unit_detected(tmp_path, unit, times, why):
    p = write_timed(tmp_path, times)
    ((d,), notes) = notes_of(read_demos, p)
    assert notes == [f"{p}: time column 'timestamp' read as {why} (time_unit overrides)"]
    assert d.meta["time_unit"] == unit
    np.testing.assert_allclose(d.t - d.t[0], T, rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "times",
    [T, T * 30, NS0 / 1e9 + T, np.arange(T.size, dtype=float)],  # 2 s, 60 s, epoch s, 1 Hz
)
def test_seconds_stay_seconds(tmp_path, times):
    ((d,), notes) = notes_of(read_demos, write_timed(tmp_path, times))
    assert notes == [] and d.meta["time_unit"] == "s"
    np.testing.assert_array_equal(d.t, times)


def test_time_unit_given_overrides(tmp_path):
    p = write_timed(tmp_path, np.round(T * 1e3).astype(int))
    ((d,), notes) = notes_of(read_demos, p, time_unit="s")
    assert notes == [] and d.t[-1] == 2000.0
    r = run("learn", p, "--name", "slow", "--time-unit", "s", "--library", tmp_path / "l.h5")
    assert r.exit_code == 0 and r.stderr.startswith(
        "stored slow: discrete, 2 dims, 50 kernels, 2000.000 s"
    )


def test_detect_time_unit_edges():
    assert detect_time_unit(np.array([5.0])) is None
    assert detect_time_unit(np.array([3.0, 3.0])) is None
    # epoch seconds 10 s apart: not a movement's sampling, but not another unit either
    assert detect_time_unit(NS0 / 1e9 + 10.0 * np.arange(5)) is None


def test_compress():
    assert compress(["a0", "a1", "a2", "b", "c1", "c2"]) == "a0..2, b, c1, c2"
    assert compress(["x", "j7", "j8", "j9", "j10"]) == "x, j7..10"


# --- dimensions that are no movement ------------------------------------------------------


def test_counter_constant_and_scale_warnings(tmp_path):
    y = joint_motion()
    df = pd.DataFrame(
        {
            "t": T,
            "seq": np.arange(T.size) + 4711,  # a message counter
            "stamp": NS0 / 1e9 + T,  # a time stamp in seconds, beside the time
            "j1": y[:, 0],
            "gripper": 0.04,  # does not move
            "j2": y[:, 1],
            "force": 1e4 * y[:, 2],  # far outside the joints' scale
        }
    )
    p = tmp_path / "mixed.csv"
    df.to_csv(p, index=False)
    tail = "; is it meant to be learned? (columns=NAME,... selects the dimensions)"
    force = np.abs(df["force"]).max()
    joints = (np.abs(df["j1"]).max() + np.abs(df["j2"]).max()) / 2  # the median of two
    expected = [
        f"{p}: dimension 'seq' changes at a steady rate all along, like a counter or a time "
        "stamp" + tail,
        f"{p}: dimension 'stamp' changes at a steady rate all along, like a counter or a time "
        "stamp" + tail,
        f"{p}: dimension 'gripper' is constant (0.04)" + tail,
        f"{p}: dimension 'force' reaches {force:.3g}, over 1000 times the other dimensions' "
        f"scale ({joints:.3g})" + tail,
    ]
    (d,) = read_demos(str(p))
    assert dimension_warnings(d) == expected
    with pytest.warns(DmpctlWarning) as rec:
        read_file(str(p), LearnOptions())
    assert [str(w.message) for w in rec if w.category is DmpctlWarning] == expected
    # the learn command says them in its words
    r = run("learn", p, "--name", "m", "--library", tmp_path / "l.h5")
    assert r.exit_code == 0
    lines = r.stderr.splitlines()
    assert lines[:4] == [
        "Warning: " + m.replace("(columns=NAME", "(--columns NAME") for m in expected
    ]
    assert lines[4].startswith("stored m: discrete, 6 dims")


def test_no_warning_for_movements_and_quaternions(tmp_path):
    """A monotone reach is no counter; a constant quaternion component is no problem."""
    s = 0.5 - 0.5 * np.cos(np.pi * T / 2.0)
    df = pd.DataFrame(
        {
            "t": T,
            "x": 0.3 * s,
            "y": 0.2 - 0.1 * s,
            "z": 0.4 + 0 * s,
            "qw": 1.0,
            "qx": 0.0,
            "qy": 0.0,
            "qz": 0.0,
        }
    )
    p = tmp_path / "reach.csv"
    df.to_csv(p, index=False)
    (d,) = read_demos(str(p))
    assert d.meta["kind"] == "pose"
    assert dimension_warnings(d) == [
        f"{p}: dimension 'z' is constant (0.4); is it meant to be learned? "
        "(columns=NAME,... selects the dimensions)"
    ]
    (d,) = read_demos(str(p), columns=["x", "y"])
    assert dimension_warnings(d) == []


# --- the command line ---------------------------------------------------------------------


def test_cli_rostopic_and_ns_notes(tmp_path):
    p = rostopic_joint_states(tmp_path)
    r = run("learn", p, "--name", "arm", "--library", tmp_path / "l.h5")
    assert r.exit_code == 0, r.stderr
    note, stored = r.stderr.splitlines()
    assert note == "Note: " + ROSTOPIC_NOTE.format(p=p)
    assert stored.startswith("stored arm: discrete, 7 dims, 50 kernels, 2.000 s, fit RMSE ")
    q = write_timed(tmp_path, stamps_ns(), "ns.csv")
    r = run("learn", q, "--name", "ns", "--library", tmp_path / "l.h5")
    assert r.exit_code == 0, r.stderr
    assert r.stderr.splitlines()[0] == (
        f"Note: {q}: time column 'timestamp' read as nanoseconds since the epoch "
        "(--time-unit overrides)"
    )
    assert "2.000 s" in r.stderr.splitlines()[1]


def test_cli_words():
    assert for_the_command_line(
        "f.csv: no time column (looked for 't', 'time', 'timestamp'; pass time_column=NAME); "
        "columns: a, b"
    ) == (
        "f.csv: no time column (looked for 't', 'time', 'timestamp'; pass --time-column NAME); "
        "columns: a, b"
    )
    assert for_the_command_line("x (time_unit overrides)") == "x (--time-unit overrides)"
    assert for_the_command_line("f.csv: no column 'z'; columns: t, x") == (
        "f.csv: no column 'z'; columns: t, x"  # the word, not the parameter, stays
    )


def test_cli_missing_time_column_speaks_options(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("a,b\n" + "".join(f"{k},{k}\n" for k in range(6)))
    r = run("learn", p, "--name", "a", "--library", tmp_path / "l.h5")
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {p}: no time column (looked for 't', 'time', 'timestamp'; pass --time-column "
        "NAME); columns: a, b\n"
    )
