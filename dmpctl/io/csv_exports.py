"""CSV as tools export it: a pandas index, ``rostopic echo -p`` columns, epoch time stamps.

:func:`dmpctl.io.csv.read_csv` calls these on the parsed :class:`~dmpctl.io.csv.Table`:

- :func:`unnamed_first_column`: ``DataFrame.to_csv`` writes the index first, under an empty
  name. An integer index (``0, 1, 2, ...``, or what filtering left of it) is dropped; a
  ``DatetimeIndex`` becomes the time (seconds since the epoch, naive dates read as UTC).
- :func:`rostopic_columns`: ``rostopic echo -p`` (ROS 1) writes a header ``%time,field.a,
  field.b.c,...``, ``%time`` in integer nanoseconds. ``%time`` is the time;
  ``field.position<k>`` is named after ``field.name<k>``; ``field.header.*``, velocities,
  efforts and covariances are left out; ``field.pose.position.x`` ... ``orientation.w``
  become ``x y z qx qy qz qw``.
- ``ros2 topic echo --csv`` writes no header and no receive time (one line per message,
  its fields flattened in message order, strings unquoted, an empty sequence as one empty
  cell): such a file needs ``columns`` naming its columns in order
  (:func:`dmpctl.io.csv.parse_table`); columns named ``sec`` and ``nanosec`` (a
  ``header.stamp``) become the time (:func:`stamp_pair_as_time`).
- :func:`detect_time_unit`: a time column in nanoseconds, microseconds or milliseconds
  (epochs, recognised by their magnitude; or relative times whose step and duration make no
  sense in seconds) is converted, with a note; ``time_unit`` overrides.
"""

from __future__ import annotations

import re
from datetime import UTC, datetime

import numpy as np

from dmpctl.errors import DataError

#: A time stamp in seconds since the epoch lies in this range (2001-09-09 .. 2099-12-03).
EPOCH_S = (1e9, 4.1e9)
#: Step in seconds that sampled robot data has, at most (1 Hz) ...
MAX_STEP_S = 1.0
#: ... and a recording whose step is above it and that lasts longer than this (s) is not
#: in seconds.
MAX_SLOW_DURATION_S = 60.0
#: The sample step detection aims for when several units fit (100 Hz, the typical rate).
TYPICAL_STEP_S = 0.01
UNIT_DIVISORS = {"s": 1.0, "ms": 1e3, "us": 1e6, "ns": 1e9}
UNIT_WORDS = {"s": "seconds", "ms": "milliseconds", "us": "microseconds", "ns": "nanoseconds"}

ROSTOPIC_TIME = "%time"
_FIELD = "field."
#: Columns no dimension is made of unless asked for: stamps, names, rates, forces, layouts.
_LEFT_OUT = re.compile(
    r"^field\.(header\.|layout\.|.*(velocity|effort|covariance)\d*$|(.*\.)?name\d+$)"
)
_SHORT = {
    "position": {"x": "x", "y": "y", "z": "z"},
    "translation": {"x": "x", "y": "y", "z": "z"},
    "orientation": {"x": "qx", "y": "qy", "z": "qz", "w": "qw"},
    "rotation": {"x": "qx", "y": "qy", "z": "qz", "w": "qw"},
}


def _dates(cells: list[str]) -> np.ndarray | None:
    """ISO 8601 dates as float seconds since the epoch (naive: UTC), None if any is not one."""
    out = np.empty(len(cells))
    for k, c in enumerate(cells):
        try:
            d = datetime.fromisoformat(c)
        except ValueError:
            try:  # nanosecond digits, which datetime does not read
                out[k] = np.datetime64(c, "ns").astype("int64") / 1e9
            except ValueError:
                return None
            continue
        out[k] = (d if d.tzinfo else d.replace(tzinfo=UTC)).timestamp()
    return out


def unnamed_first_column(table, time_names: tuple[str, ...]) -> list[str]:
    """Drop or convert a pandas index (an unnamed first column) in place; the notes to show.

    Integers (``0, 1, 2, ...``; or what filtering, slicing or ``pd.concat`` left of it) are
    dropped silently. Dates become the column ``time`` (if no column of ``time_names``
    exists, else they are dropped). Anything else: DataError, the column's name is missing.
    """
    if not table.header or table.header[0] != "":
        return []
    cells = table.column(0)
    if all(re.fullmatch(r"\d+", c) for c in cells):
        _drop(table, 0)
        return []
    seconds = _dates(cells)
    if seconds is None:
        raise DataError(f"{table.name}:{table.header_line}: column 1 has an empty name")
    low = {h.lower() for h in table.header}
    if any(n in low for n in time_names):
        _drop(table, 0)
        return []
    table.header[0] = "time"
    for r, s in zip(table.rows, seconds, strict=True):
        r[0] = repr(float(s))
    return [
        f"{table.name}: the unnamed first column (a pandas DatetimeIndex) is the time, "
        "in seconds since the epoch"
    ]


def _drop(table, j: int) -> None:
    del table.header[j]
    del table.raw[j]
    for r in table.rows:
        del r[j]


def rostopic_columns(table) -> bool:
    """Rename and leave out ``rostopic echo -p`` columns in place; False for other files.

    ``field.position<k>`` takes the joint name in ``field.name<k>``, ``...position.x`` and
    ``...orientation.w`` become ``x`` and ``qw`` (:func:`_short_names`), other columns lose
    the ``field.`` prefix; ``field.header.*``, names, velocities, efforts and covariances
    are left out (unless asked for by name).
    """
    header = table.header
    if not header or header[0] != ROSTOPIC_TIME:
        return False
    table.left_out.update(j for j, h in enumerate(header) if _LEFT_OUT.match(h))
    used = [j for j in range(1, len(header)) if j not in table.left_out]
    names = _joint_names(table)
    short = _short_names(header, used)
    for j in range(1, len(header)):
        header[j] = names.get(j) or short.get(j) or header[j].removeprefix(_FIELD)
    return True


def rostopic_note(table, ti: int, dims: list[int], unit: str) -> str:
    """The line that says which columns of a ``rostopic echo -p`` file are used, and how."""
    raw = table.raw
    note = f"{table.name}: rostopic echo -p columns: time {raw[ti]} ({unit}); dimensions "
    note += compress([raw[j] for j in dims])
    if any(table.header[j] != raw[j] for j in dims):
        note += f" as {', '.join(table.header[j] for j in dims)}"
    if any(re.fullmatch(r"field\.position\d+", raw[j]) for j in dims) and _name_columns(table):
        note += f" (named after {compress([raw[j] for j in _name_columns(table)])})"
    rest = [raw[j] for j in range(len(raw)) if j != ti and j not in dims]
    if rest:
        note += f"; left out {compress(rest)}"
    return note


def _name_columns(table) -> list[int]:
    return [j for j, h in enumerate(table.raw) if re.fullmatch(r"field\.name\d+", h)]


def _joint_names(table) -> dict[int, str]:
    """``field.position<k>`` column -> the joint name in ``field.name<k>`` (same in every row)."""
    name_cols = {int(table.raw[j][len("field.name") :]): j for j in _name_columns(table)}
    out: dict[int, str] = {}
    if not name_cols:
        return out
    for j, h in enumerate(table.raw):
        m = re.fullmatch(r"field\.position(\d+)", h)
        if m is None or int(m[1]) not in name_cols:
            continue
        nj = name_cols[int(m[1])]
        first = table.rows[0][nj]
        for r, line in zip(table.rows, table.lines, strict=True):
            if r[nj] != first:
                raise DataError(
                    f"{table.name}:{line}: {table.raw[nj]} changes from {first!r} to "
                    f"{r[nj]!r}; split the file where the joints change"
                )
        if not first:
            raise DataError(f"{table.name}:{table.lines[0]}: {table.raw[nj]} is empty")
        out[j] = first
    if len(set(out.values())) != len(out):
        raise DataError(f"{table.name}: a joint name repeats: {', '.join(out.values())}")
    return out


def _short_names(header: list[str], used: list[int]) -> dict[int, str]:
    """``...position.x`` -> ``x``, ``...orientation.w`` -> ``qw`` (when none repeats)."""
    out = {}
    for j in used:
        parts = header[j].split(".")
        if len(parts) >= 2 and parts[-2] in _SHORT and parts[-1] in _SHORT[parts[-2]]:
            out[j] = _SHORT[parts[-2]][parts[-1]]
    return out if len(set(out.values())) == len(out) else {}


def compress(names: list[str]) -> str:
    """``a0, a1, a2, b`` -> ``a0..2, b``: runs of three or more numbered names as one word."""
    out: list[str] = []
    k = 0
    while k < len(names):
        m = re.fullmatch(r"(.*?)(\d+)", names[k])
        end = k
        if m is not None:
            stem, first = m[1], int(m[2])
            while end + 1 < len(names) and names[end + 1] == f"{stem}{first + end + 1 - k}":
                end += 1
        if end - k >= 2:
            out.append(f"{names[k]}..{first + end - k}")
        else:
            end = k
            out.append(names[k])
        k = end + 1
    return ", ".join(out)


def stamp_pair_as_time(table, time_names: tuple[str, ...]) -> list[str]:
    """Columns ``<p>sec`` and ``<p>nanosec`` (a ROS 2 stamp) -> one column ``time``, in place.

    ``sec, nanosec`` (named so for a headerless ``ros2 topic echo --csv`` file) or
    ``header.stamp.sec, header.stamp.nanosec``; only when no column of ``time_names``
    exists. ``sec + nanosec / 1e9`` is written exactly as a decimal. Returns the note.
    """
    low = [h.lower() for h in table.header]
    if any(n in low for n in time_names):
        return []
    pair = next(
        (
            (j, low.index(h[:-3] + "nanosec"))
            for j, h in enumerate(low)
            if h.endswith("sec") and not h.endswith("nanosec") and h[:-3] + "nanosec" in low
        ),
        None,
    )
    if pair is None:
        return []
    si, ni = pair
    for r, line in zip(table.rows, table.lines, strict=True):
        try:
            sec, nsec = int(r[si]), int(r[ni])
        except ValueError:
            raise DataError(
                f"{table.name}:{line}: {table.header[si]} and {table.header[ni]} must be "
                f"integers, got {r[si]!r}, {r[ni]!r}"
            ) from None
        r[si] = f"{sec}.{nsec:09d}"
    note = f"{table.name}: time = {table.header[si]} + {table.header[ni]} / 1e9 (a ROS 2 stamp)"
    table.header[si] = "time"
    table.left_out.add(ni)
    return [note]


def detect_time_unit(t: np.ndarray) -> tuple[str, str] | None:
    """The unit a raw time column is in, and why, when it is not seconds; None for seconds.

    Epochs: the first and last values, divided by the unit, lie in :data:`EPOCH_S` and the
    median step is at most :data:`MAX_STEP_S`. Relative times: not seconds if the median
    step exceeds :data:`MAX_STEP_S` and the duration :data:`MAX_SLOW_DURATION_S`; then the
    unit of ms, us, ns whose step is nearest to :data:`TYPICAL_STEP_S` (log scale).

    Parameters
    ----------
    t : array, shape (n,)
        The time column as written (several demos may follow each other).
    """
    steps = np.diff(t)
    steps = steps[steps > 0]
    if t.size < 2 or steps.size == 0:
        return None
    step = float(np.median(steps))
    lo, hi = float(t.min()), float(t.max())
    for unit in ("ns", "us", "ms", "s"):
        k = UNIT_DIVISORS[unit]
        if EPOCH_S[0] <= lo / k and hi / k < EPOCH_S[1] and step / k <= MAX_STEP_S:
            return None if unit == "s" else (unit, f"{UNIT_WORDS[unit]} since the epoch")
    if step <= MAX_STEP_S or hi - lo <= MAX_SLOW_DURATION_S:
        return None
    unit = min(
        ("ms", "us", "ns"), key=lambda u: abs(np.log10(step / UNIT_DIVISORS[u] / TYPICAL_STEP_S))
    )
    k = UNIT_DIVISORS[unit]
    return unit, f"{UNIT_WORDS[unit]} (a step of {step:g} would be {step / k:g} s)"
