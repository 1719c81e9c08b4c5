"""Obstacles from the command line's specs (``x,y[,z][,r=R]``) and from CSV files.

Both give :class:`dmpctl.core.coupling.obstacles.Obstacles`; errors name the offending
text, or the file, line and column.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence

import numpy as np

from dmpctl.core.coupling.obstacles import Obstacles
from dmpctl.errors import DataError, UsageError

#: The form of one obstacle spec (:func:`parse_obstacle`).
SPEC_HELP = "x,y[,z][,r=R]"
#: The header of an obstacles CSV file (:func:`read_obstacles_csv`).
CSV_HELP = "x,y[,z][,r][,vx,vy[,vz]]"


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def parse_obstacle(text: str) -> tuple[np.ndarray, float]:
    """Parse an obstacle spec ``x,y[,z][,r=R]`` into ``(center (2,) or (3,), radius)``.

    Raises
    ------
    UsageError
        With the offending text, e.g. ``obstacle '1,a': 'a' is not a number
        (expected x,y[,z][,r=R])``.
    """
    where = f"obstacle {text!r}"
    parts = [p.strip() for p in str(text).split(",")]
    if not text.strip():
        raise UsageError(f"{where}: empty (expected {SPEC_HELP})")
    radius = 0.0
    coords: list[float] = []
    for i, part in enumerate(parts):
        if part.lower().startswith("r="):
            if i != len(parts) - 1:
                raise UsageError(f"{where}: r=R must come last (expected {SPEC_HELP})")
            value = _number(part[2:])
            if value is None:
                raise UsageError(f"{where}: radius {part[2:]!r} is not a number")
            if not math.isfinite(value) or value < 0:
                raise UsageError(f"{where}: radius must be >= 0 and finite, got {part[2:]!r}")
            radius = value
            continue
        if not part:
            raise UsageError(f"{where}: empty coordinate {i + 1} (expected {SPEC_HELP})")
        value = _number(part)
        if value is None:
            raise UsageError(f"{where}: {part!r} is not a number (expected {SPEC_HELP})")
        if not math.isfinite(value):
            raise UsageError(f"{where}: coordinate {i + 1} must be finite, got {part!r}")
        coords.append(value)
    if len(coords) not in (2, 3):
        raise UsageError(
            f"{where}: {len(coords)} coordinate{'s' if len(coords) != 1 else ''}; "
            f"expected 2 or 3 ({SPEC_HELP})"
        )
    return np.array(coords), radius


def parse_obstacles(texts: Sequence[str]) -> Obstacles:
    """Several obstacle specs (see :func:`parse_obstacle`) as one :class:`Obstacles`."""
    if not texts:
        raise UsageError("no obstacles given")
    parsed = [parse_obstacle(t) for t in texts]
    d = parsed[0][0].shape[0]
    for text, (c, _) in zip(texts, parsed, strict=True):
        if c.shape[0] != d:
            raise UsageError(
                f"obstacle {text!r} has {c.shape[0]} coordinates, obstacle {texts[0]!r} has {d}"
            )
    return Obstacles(np.array([c for c, _ in parsed]), np.array([r for _, r in parsed]))


_CSV_COLUMNS = ("x", "y", "z", "r", "vx", "vy", "vz")


def read_obstacles_csv(path: str | os.PathLike) -> Obstacles:
    """Read obstacles from a CSV file with the header ``x,y[,z][,r][,vx,vy[,vz]]``.

    Columns may come in any order; ``r`` defaults to 0 and the velocities (per second)
    to 0. Blank lines are skipped.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    Obstacles

    Raises
    ------
    DataError
        Naming the file and line, e.g. ``obs.csv, line 3, column 'r': radius must be >= 0,
        got '-1'``.
    """
    name = os.fspath(path)
    try:
        with open(name, newline="", encoding="utf-8-sig") as fh:
            rows = [(i + 1, row) for i, row in enumerate(csv.reader(fh))]
    except OSError as exc:
        raise DataError(f"{name}: cannot read obstacles file: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise DataError(f"{name}: not a CSV text file: {exc}") from None
    rows = [(n, row) for n, row in rows if any(cell.strip() for cell in row)]
    if not rows:
        raise DataError(f"{name}: empty obstacles file (expected a header {CSV_HELP})")
    hline, header = rows[0]
    cols = [c.strip().lower() for c in header]
    where = f"{name}, line {hline}"
    for c in cols:
        if c not in _CSV_COLUMNS:
            raise DataError(f"{where}: unknown column {c!r} (expected {CSV_HELP})")
    for c in cols:
        if cols.count(c) > 1:
            raise DataError(f"{where}: duplicate column {c!r}")
    for c in ("x", "y"):
        if c not in cols:
            raise DataError(f"{where}: missing column {c!r} (expected {CSV_HELP})")
    pos = ["x", "y"] + (["z"] if "z" in cols else [])
    vel_cols = [c for c in ("vx", "vy", "vz") if c in cols]
    want_vel = ["vx", "vy", "vz"][: len(pos)]
    if vel_cols and vel_cols != want_vel:
        raise DataError(
            f"{where}: velocity columns must be {','.join(want_vel)} for "
            f"{len(pos)}-D obstacles, got {','.join(vel_cols)}"
        )
    idx = {c: cols.index(c) for c in cols}
    centers, radii, vels = [], [], []
    for n, row in rows[1:]:
        if len(row) != len(cols):
            raise DataError(
                f"{name}, line {n}: {len(row)} values, expected {len(cols)} ({','.join(cols)})"
            )
        vals = {}
        for c in cols:
            cell = row[idx[c]].strip()
            value = _number(cell)
            if value is None:
                raise DataError(f"{name}, line {n}, column {c!r}: {cell!r} is not a number")
            if not math.isfinite(value):
                raise DataError(
                    f"{name}, line {n}, column {c!r}: value must be finite, got {cell!r}"
                )
            vals[c] = value
        if vals.get("r", 0.0) < 0:
            raise DataError(
                f"{name}, line {n}, column 'r': radius must be >= 0, got {row[idx['r']].strip()!r}"
            )
        centers.append([vals[c] for c in pos])
        radii.append(vals.get("r", 0.0))
        vels.append([vals[c] for c in want_vel] if vel_cols else [0.0] * len(pos))
    if not centers:
        raise DataError(f"{name}: no obstacles (only a header)")
    return Obstacles(np.array(centers), np.array(radii), np.array(vels))
