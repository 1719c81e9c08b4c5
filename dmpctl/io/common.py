"""Shared helpers of the ingestion layer: the warning category, file loading, naming.

Kept free of heavy imports: every reader imports this module.
"""

from __future__ import annotations

import io
import os
import sys
from typing import IO

from dmpctl.errors import DataError, UsageError

#: Dimension names of a pose demo, in the order dmpctl stores them (quaternion w first).
POSE_NAMES = ("x", "y", "z", "qw", "qx", "qy", "qz")
#: Units of a pose demo, per dimension.
POSE_UNITS = ("m", "m", "m", "", "", "", "")
#: Names of the quaternion block inside a pose demo.
QUAT_NAMES = ("qw", "qx", "qy", "qz")

PathOrStream = str | os.PathLike | IO


class DataWarning(UserWarning):
    """Data was read, but not all of it: e.g. a truncated MCAP whose complete chunks were kept.

    Raised through :func:`warnings.warn`; the message names the file and what was recovered.
    """


def display_name(path: PathOrStream) -> str:
    """The name errors use for ``path``: the path as given, ``<stdin>`` for ``-``."""
    if isinstance(path, str | os.PathLike):
        p = os.fspath(path)
        return "<stdin>" if p == "-" else p
    name = getattr(path, "name", None)
    return name if isinstance(name, str) and name else "<stream>"


def load_source(path: PathOrStream) -> tuple[bytes | str, str]:
    """Read a whole input into memory, once (the bytes are hashed and parsed from memory).

    Parameters
    ----------
    path : str, path-like or file object
        A file path, ``-`` for standard input, or an open text or binary stream.

    Returns
    -------
    data : bytes or str
        ``str`` when ``path`` is a text stream, else the raw bytes.
    name : str
        The display name for messages.
    """
    name = display_name(path)
    if isinstance(path, str | os.PathLike):
        p = os.fspath(path)
        if p == "-":
            stream = getattr(sys.stdin, "buffer", sys.stdin)
            data = stream.read()
            return data, name
        try:
            with open(p, "rb") as f:
                return f.read(), name
        except OSError as e:
            raise open_error(name, e) from None
    if not hasattr(path, "read"):
        raise UsageError(f"cannot read demonstrations from a {type(path).__name__}")
    data = path.read()
    if not isinstance(data, bytes | str):
        raise UsageError(f"{name}: the stream returned {type(data).__name__}, not text or bytes")
    return data, name


def open_error(name: str, exc: OSError, what: str = "file") -> DataError:
    """The one-line error for a file that could not be opened (``what``: "task file", ...)."""
    if isinstance(exc, FileNotFoundError):
        return DataError(f"{name}: no such file")
    if isinstance(exc, IsADirectoryError):
        return DataError(f"{name}: is a folder, not a {what}")
    return DataError(f"{name}: cannot read ({exc.strerror or exc})")


def read_text(path: str, what: str = "file") -> tuple[str, str]:
    """Read a whole UTF-8 text file (``-``: standard input).

    Returns the text and the name to show in messages (``<stdin>`` for ``-``); a file that
    is missing, a folder, unreadable or not UTF-8 is one :class:`DataError` naming it and
    ``what`` it should have been.
    """
    if path == "-":
        return sys.stdin.read(), "<stdin>"
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read(), path
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a {what} (not UTF-8 text)") from None
    except OSError as e:
        raise open_error(path, e, what) from None


def sha256_of(data: bytes | str) -> str:
    """Hex sha256 of the input as read (text streams are hashed as UTF-8)."""
    if isinstance(data, str):
        data = data.encode("utf-8", "surrogatepass")
    import hashlib  # here: loading OpenSSL is for provenance, not for every reader

    return hashlib.sha256(data).hexdigest()


def fmt_ns(ns: int) -> str:
    """Format integer nanoseconds as exact decimal seconds: ``1700000000.250000000``."""
    ns = int(ns)
    sign = "-" if ns < 0 else ""
    ns = abs(ns)
    return f"{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def printable(s: str) -> str:
    """``s`` with control characters escaped, so that an error message stays on one line."""
    return s if s.isprintable() else s.encode("unicode_escape").decode("ascii")


def binary_stream(data: bytes) -> io.BytesIO:
    """A seekable in-memory stream over ``data``."""
    return io.BytesIO(data)


def kind_of_names(names: tuple[str, ...]) -> str:
    """``pose`` for the pose names, ``position`` for a subset of x, y, z, else ``joint``.

    (What a recording holds, not a primitive kind.)
    """
    if tuple(names) == POSE_NAMES:
        return "pose"
    if names and set(names) <= {"x", "y", "z"}:
        return "position"
    return "joint"
