"""Read ROS bags through rosbags: rosbag2 folders, a lone ``.db3`` file, ROS 1 ``.bag`` files.

A rosbag2 folder is what ``ros2 bag record`` writes: ``metadata.yaml`` beside one or more
storage files (``mcap``, or ``sqlite3`` ``.db3``, the default of ROS 2 Humble), read in the
order the metadata lists them, compressed per file or per message or not at all.
``rosbags.highlevel.AnyReader`` reads all of these (and ROS 1 bags) without ROS installed;
its type store decodes the messages.

The bag becomes the same :class:`~dmpctl.io.mcap.Scan` an MCAP file does (channels, message
definitions, the kept topics' log times and payloads), and from there the one pipeline of
:mod:`dmpctl.io.topics` reads it: ROS 2 CDR JointState and PoseStamped messages with the
standard definition are decoded in bulk by the MCAP code, anything else by the bag's own
type store (:class:`BagDecoders`). ROS 1 messages keep their ROS 1 serialization.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, UsageError
from dmpctl.io.common import display_name

#: Storage of a lone file, by extension.
FILE_STORAGE = {".db3": "sqlite3", ".bag": "rosbag1", ".mcap": "mcap"}
_SQLITE_MAGIC = b"SQLite format 3\x00"
_ROS1_MAGIC = b"#ROSBAG V2.0"


def is_bag(path) -> bool:
    """Whether ``path`` names a ROS bag: a folder with ``metadata.yaml`` (or storage files),
    a ``.db3`` or ``.bag`` file (or a file with their magic)."""
    if not isinstance(path, str | os.PathLike) or os.fspath(path) == "-":
        return False
    p = os.fspath(path)
    if os.path.isdir(p):  # a bag folder, or one that lost its metadata
        try:
            names = os.listdir(p)
        except OSError:
            return False
        return any(n == "metadata.yaml" or n.endswith((".db3", ".mcap")) for n in names)
    if os.path.splitext(p)[1].lower() in (".db3", ".bag"):
        return True
    try:
        with open(p, "rb") as f:
            head = f.read(16)
    except OSError:
        return False
    return head.startswith((_SQLITE_MAGIC, _ROS1_MAGIC))


@dataclass(frozen=True)
class BagSchema:
    """A connection's message definition, shaped like an MCAP schema record."""

    id: int
    name: str
    encoding: str  # 'ros2msg' or 'ros1msg'
    data: bytes


@dataclass(frozen=True)
class BagChannel:
    """A connection, shaped like an MCAP channel record."""

    id: int
    topic: str
    schema_id: int
    message_encoding: str  # 'cdr' or 'ros1'


class BagDecoders:
    """Message decoders from the bag's own type store (the pipeline's ``factories``)."""

    def __init__(self, typestore) -> None:
        self.typestore = typestore

    def decoder(self, message_encoding: str, schema):
        ts, name = self.typestore, schema.name
        if message_encoding == "cdr":
            return lambda data: ts.deserialize_cdr(data, name)
        if message_encoding == "ros1":
            return lambda data: ts.deserialize_ros1(data, name)
        raise ValueError(f"no decoder for encoding {message_encoding!r}")


def _metadata(path: Path, name: str) -> dict:
    """The ``rosbag2_bagfile_information`` of a folder's metadata.yaml."""
    import yaml

    meta = path / "metadata.yaml"
    if not meta.is_file():
        raise DataError(f"{name}: a folder without metadata.yaml is not a rosbag2 bag")
    try:
        info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError) as e:
        raise DataError(f"{name}: metadata.yaml is not rosbag2 metadata ({e})") from None
    if not isinstance(info, dict):
        raise DataError(f"{name}: metadata.yaml is not rosbag2 metadata")
    return info


def bag_files(path: Path, name: str) -> tuple[dict, list[Path]]:
    """(what the bag says about itself, its files in order: metadata first)."""
    if not path.is_dir():
        storage = FILE_STORAGE.get(path.suffix.lower(), "sqlite3")
        return {"storage": storage}, [path]
    info = _metadata(path, name)
    rel = info.get("relative_file_paths") or []
    files = [path / "metadata.yaml", *(path / str(r) for r in rel)]
    compression = info.get("compression_format") or ""
    mode = info.get("compression_mode") or ""
    out = {
        "storage": str(info.get("storage_identifier") or "-"),
        "files": [str(r) for r in rel],
        "compression": f"{compression} ({mode.lower()})" if compression else "none",
        "rosbag2_version": info.get("version"),
    }
    return out, files


def _sha256(files: Sequence[Path], name: str) -> str:
    """sha256 over the bag's files, in order (the metadata and every storage file)."""
    h = hashlib.sha256()
    for f in files:
        try:
            with open(f, "rb") as fh:
                while chunk := fh.read(1 << 20):
                    h.update(chunk)
        except FileNotFoundError:
            raise DataError(f"{name}: {f.name}, listed in metadata.yaml, is missing") from None
        except OSError as e:
            raise DataError(f"{name}: cannot read {f.name} ({e.strerror or e})") from None
    return h.hexdigest()


def _reader_errors() -> tuple[type[BaseException], ...]:
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Ros1Error
    from rosbags.rosbag2 import ReaderError as Ros2Error

    return (AnyReaderError, Ros1Error, Ros2Error, OSError, ValueError, KeyError, EOFError)


def _schema(k: int, conn, ros2: bool, typestore) -> BagSchema:
    msgdef = conn.msgdef
    text = getattr(msgdef, "data", "") or ""
    idl = getattr(getattr(msgdef, "format", None), "name", "MSG") != "MSG"
    if (ros2 and idl) or not text:
        try:  # an IDL or missing definition: the type store's own, as .msg text
            text = typestore.generate_msgdef(conn.msgtype, ros_version=2 if ros2 else 1)[0]
        except Exception:  # noqa: BLE001 - an unknown type: decoding fails later, named
            text = ""
    return BagSchema(k, conn.msgtype, "ros2msg" if ros2 else "ros1msg", text.encode())


def scan_bag(path, keep, all_times: bool = False):
    """The bag at ``path`` as a :class:`~dmpctl.io.mcap.Scan`, and what it says about itself.

    Parameters
    ----------
    keep : callable (channel, schema) -> bool
        Which connections' messages to read (counts come from the bag for all).
    all_times : bool
        Also read the log times of every connection, into ``scan.all_times``.

    Returns
    -------
    scan : Scan
    info : dict
        ``storage``, ``files``, ``compression``, ``start_ns``, ``duration_s``,
        ``messages``, ``sha256``.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from dmpctl.io.mcap import Scan

    name = display_name(path)
    p = Path(os.fspath(path))
    if not p.exists():
        raise DataError(f"{name}: no such file or folder")
    info, files = bag_files(p, name)
    info["sha256"] = _sha256(files, name)
    sc = Scan()
    try:
        # a Humble sqlite3 bag stores no message definitions: the standard ones decode it
        with AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            ros2 = bool(reader.is2)
            chans = {}
            for k, conn in enumerate(reader.connections, 1):
                schema = _schema(k, conn, ros2, reader.typestore)
                enc = getattr(conn.ext, "serialization_format", "cdr") if ros2 else "ros1"
                ch = BagChannel(k, conn.topic, k, enc)
                sc.schemas[k], sc.channels[k] = schema, ch
                sc.counts[k] = int(conn.msgcount)
                if keep(ch, schema):
                    chans[id(conn)] = k
                    sc.log_times[k], sc.datas[k] = [], []
            ids = {id(c): k for k, c in enumerate(reader.connections, 1)}
            wanted = [c for c in reader.connections if all_times or id(c) in chans]
            if wanted:
                for conn, t, raw in reader.messages(connections=wanted):
                    if all_times:
                        sc.all_times.setdefault(ids[id(conn)], []).append(int(t))
                    if id(conn) in chans:
                        sc.log_times[chans[id(conn)]].append(int(t))
                        sc.datas[chans[id(conn)]].append(bytes(raw))
            n = int(reader.message_count)
            info["messages"] = n
            info["start_ns"] = int(reader.start_time) if n else None
            # rosbags' end_time is one past the last message's log time
            info["duration_s"] = (reader.end_time - 1 - reader.start_time) / 1e9 if n else None
            typestore = reader.typestore
    except _reader_errors() as e:
        text = str(e).splitlines()[0][:200] if str(e) else type(e).__name__
        raise DataError(f"{name}: cannot read the bag ({text})") from None
    if info["storage"] == "sqlite3" and not ros2:
        info["storage"] = "rosbag1"
    return sc, info, BagDecoders(typestore)


def read_bag(path, **options) -> list[Demo]:
    """Read the demonstrations in a ROS bag.

    ``options`` are those of :func:`dmpctl.io.recording.read_request`.
    ``meta['format']`` is ``rosbag2`` or ``rosbag1`` and ``meta['storage']`` the storage
    (``mcap``, ``sqlite3``, ``rosbag1``).
    """
    from dmpctl.io.recording import Recording, keep_channels, read_recording, read_request

    if not isinstance(path, str | os.PathLike):
        raise UsageError("a ROS bag is read from a path, not a stream")
    request = read_request(**options)
    sc, info, decoders = scan_bag(path, keep_channels(request))
    fmt = "rosbag1" if info["storage"] == "rosbag1" else "rosbag2"
    rec = Recording(
        sc, display_name(path), info["sha256"], fmt, decoders, {"storage": info["storage"]}
    )
    return read_recording(rec, request)
