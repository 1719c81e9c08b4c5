"""The one entry point for reading demonstrations: :func:`read_demos`."""

from __future__ import annotations

import os
from collections.abc import Sequence

from dmpctl.core.demo import Demo
from dmpctl.errors import UsageError
from dmpctl.io.common import PathOrStream, display_name, load_source
from dmpctl.io.rosbag import is_bag

FORMATS = ("csv", "mcap", "rosbag")
_EXTENSIONS = {".csv": "csv", ".tsv": "csv", ".txt": "csv", ".mcap": "mcap"}
MCAP_MAGIC = b"\x89MCAP0\r\n"


def detect_format(path: PathOrStream, data: bytes | str) -> str:
    """``csv`` or ``mcap``: by extension, else by the MCAP magic bytes, else CSV."""
    if isinstance(path, str | os.PathLike):
        ext = os.path.splitext(os.fspath(path))[1].lower()
        if ext in _EXTENSIONS:
            return _EXTENSIONS[ext]
    if isinstance(data, bytes) and data.startswith(MCAP_MAGIC):
        return "mcap"
    return "csv"


def read_demos(
    path: PathOrStream,
    *,
    fmt: str | None = None,
    topic: str | None = None,
    columns: Sequence[str] | None = None,
    joints: Sequence[str] | None = None,
    time_column: str | None = None,
    time_unit: str | None = None,
    time_source: str = "header",
    split_gap: float | None = None,
    dedupe: bool = False,
    frame: str | None = None,
    base: str | None = None,
    dt: float | None = None,
    joint_topic: str | None = None,
) -> list[Demo]:
    """Read the demonstrations in a CSV or MCAP file or a ROS bag.

    Parameters
    ----------
    path : str, path-like or file object
        The file; ``-`` reads standard input (CSV unless it starts with the MCAP magic or
        ``fmt='mcap'``); an open text stream is read as CSV. A folder, a ``.db3`` or a
        ``.bag`` file is a ROS bag (:mod:`dmpctl.io.rosbag`).
    fmt : {'csv', 'mcap', 'rosbag'}, optional
        Default: a ROS bag for a folder, ``.db3`` or ``.bag``; else from the extension
        (``.csv``, ``.tsv``, ``.txt``, ``.mcap``), else sniffed.
    topic, joints, time_source, split_gap, frame, base, dt, joint_topic
        MCAP and ROS bags; see :func:`dmpctl.io.recording.read_request`.
    columns, time_column, time_unit
        CSV only; see :func:`dmpctl.io.csv.read_csv`.
    dedupe : bool
        Keep the first of samples with repeated timestamps instead of failing.

    Returns
    -------
    list of Demo
        At least one. ``meta`` holds the provenance: ``path``, ``sha256`` of the file,
        ``format``, ``kind`` (``joint``, ``pose`` or ``cartesian``), and the ``topic`` and
        ``message_type`` (MCAP) or the ``columns`` (CSV).

    Raises
    ------
    DataError
        Anything wrong with the file, in one line naming it (and the line, topic or time).
    UsageError
        A bad argument (unknown format, time unit or time source).
    """
    if fmt is not None and fmt not in FORMATS:
        raise UsageError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    recording = {
        "topic": topic,
        "joints": joints,
        "frame": frame,
        "base": base,
        "time_source": time_source,
        "split_gap": split_gap,
        "dedupe": dedupe,
        "dt": dt,
        "joint_topic": joint_topic,
    }
    if fmt == "rosbag" or (fmt is None and is_bag(path)):
        from dmpctl.io.rosbag import read_bag

        return read_bag(path, **recording)
    data, name = load_source(path)
    fmt = fmt or detect_format(path, data)
    if fmt == "mcap":
        from dmpctl.io.mcap import read_mcap

        return read_mcap(path, **recording, _data=data, _name=name)
    from dmpctl.io.csv import read_csv

    return read_csv(
        path,
        columns=columns,
        time_column=time_column,
        time_unit=time_unit,
        dedupe=dedupe,
        _data=data,
        _name=name,
    )


__all__ = ["read_demos", "detect_format", "display_name"]
