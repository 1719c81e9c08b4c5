"""Obstacles from command-line specs and CSV files (dmpctl.io.obstacles)."""

from __future__ import annotations

import numpy as np
import pytest

from dmpctl.errors import DataError, UsageError
from dmpctl.io.obstacles import parse_obstacle, parse_obstacles, read_obstacles_csv


@pytest.mark.parametrize(
    ("text", "center", "radius"),
    [
        ("1,2", [1, 2], 0.0),
        ("1, 2.5, -3", [1, 2.5, -3], 0.0),
        ("0.1,0.2,r=0.05", [0.1, 0.2], 0.05),
        ("1e-1,2,3,R=2", [0.1, 2, 3], 2.0),
    ],
)
def test_parse_obstacle(text, center, radius):
    c, r = parse_obstacle(text)
    np.testing.assert_allclose(c, center)
    assert r == radius


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "obstacle '': empty (expected x,y[,z][,r=R])"),
        ("1", "obstacle '1': 1 coordinate; expected 2 or 3 (x,y[,z][,r=R])"),
        ("1,2,3,4", "obstacle '1,2,3,4': 4 coordinates; expected 2 or 3 (x,y[,z][,r=R])"),
        ("1,a", "obstacle '1,a': 'a' is not a number (expected x,y[,z][,r=R])"),
        ("1,,2", "obstacle '1,,2': empty coordinate 2 (expected x,y[,z][,r=R])"),
        ("1,nan", "obstacle '1,nan': coordinate 2 must be finite, got 'nan'"),
        ("1,r=2,3", "obstacle '1,r=2,3': r=R must come last (expected x,y[,z][,r=R])"),
        ("1,2,r=big", "obstacle '1,2,r=big': radius 'big' is not a number"),
        ("1,2,r=-1", "obstacle '1,2,r=-1': radius must be >= 0 and finite, got '-1'"),
        ("r=1", "obstacle 'r=1': 0 coordinates; expected 2 or 3 (x,y[,z][,r=R])"),
    ],
)
def test_parse_obstacle_errors(text, message):
    with pytest.raises(UsageError) as info:
        parse_obstacle(text)
    assert str(info.value) == message


def test_parse_obstacles_combines_and_checks_dimensions():
    obs = parse_obstacles(["1,2", "3,4,r=0.5"])
    assert obs.centers.tolist() == [[1, 2], [3, 4]] and obs.radii.tolist() == [0, 0.5]
    with pytest.raises(UsageError) as info:
        parse_obstacles(["1,2", "1,2,3"])
    assert str(info.value) == "obstacle '1,2,3' has 3 coordinates, obstacle '1,2' has 2"


def test_read_obstacles_csv(tmp_path):
    p = tmp_path / "obs.csv"
    p.write_text("x,y,z,r,vx,vy,vz\n0,0,0,0.1,0,0,0\n\n1, 2, 3, 0, 0.5, 0, -0.5\n")
    obs = read_obstacles_csv(p)
    assert obs.centers.tolist() == [[0, 0, 0], [1, 2, 3]]
    assert obs.radii.tolist() == [0.1, 0.0]
    assert obs.velocities.tolist() == [[0, 0, 0], [0.5, 0, -0.5]]
    q = tmp_path / "two.csv"
    q.write_text("\ufeffr,y,x\n0.2,1,2\n")  # any order, a BOM
    obs = read_obstacles_csv(q)
    assert obs.centers.tolist() == [[2, 1]] and obs.radii.tolist() == [0.2]
    assert not obs.moving


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "{p}: empty obstacles file (expected a header x,y[,z][,r][,vx,vy[,vz]])"),
        ("x,y\n", "{p}: no obstacles (only a header)"),
        ("x,y,w\n1,2,3\n", "{p}, line 1: unknown column 'w' (expected x,y[,z][,r][,vx,vy[,vz]])"),
        ("x,z\n1,2\n", "{p}, line 1: missing column 'y' (expected x,y[,z][,r][,vx,vy[,vz]])"),
        ("x,y,x\n1,2,3\n", "{p}, line 1: duplicate column 'x'"),
        (
            "x,y,vx\n1,2,3\n",
            "{p}, line 1: velocity columns must be vx,vy for 2-D obstacles, got vx",
        ),
        (
            "x,y,vx,vy,vz\n1,2,3,4,5\n",
            "{p}, line 1: velocity columns must be vx,vy for 2-D obstacles, got vx,vy,vz",
        ),
        ("x,y\n1,2\n3\n", "{p}, line 3: 1 values, expected 2 (x,y)"),
        ("x,y\n1,2\n\n3,abc\n", "{p}, line 4, column 'y': 'abc' is not a number"),
        ("x,y\n1,inf\n", "{p}, line 2, column 'y': value must be finite, got 'inf'"),
        ("x,y,r\n1,2,-1\n", "{p}, line 2, column 'r': radius must be >= 0, got '-1'"),
    ],
)
def test_read_obstacles_csv_errors(tmp_path, content, message):
    p = tmp_path / "obs.csv"
    p.write_text(content)
    with pytest.raises(DataError) as info:
        read_obstacles_csv(p)
    assert str(info.value) == message.format(p=p)


def test_read_obstacles_csv_missing_file(tmp_path):
    p = tmp_path / "nope.csv"
    with pytest.raises(DataError) as info:
        read_obstacles_csv(p)
    assert str(info.value) == f"{p}: cannot read obstacles file: No such file or directory"
