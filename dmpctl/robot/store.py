"""The robot stored with a primitive: ``meta["robot"]`` of its library entry.

``{"name": <the URDF's robot name>, "source": "panda" or the URDF file's name,
"sha256": <hex digest of the UTF-8 URDF text>, "joints": [<joint names>],
"urdf": <the URDF text>}`` (docs/library-format.md). Reading it back checks the
digest, so a URDF changed in the file is refused, not used. Entries without it
(libraries written before robots, or learned without ``--robot``) have no robot.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from dmpctl.errors import DataError
from dmpctl.robot.model import RobotModel, robot_from_urdf

KEY = "robot"


def robot_meta(robot: RobotModel) -> dict[str, Any]:
    """What ``meta["robot"]`` holds for ``robot``."""
    source = robot.source if robot.source == robot.name else os.path.basename(robot.source)
    return {
        "name": robot.name,
        "source": source,
        "sha256": robot.sha256,
        "joints": list(robot.joint_names),
        "urdf": robot.urdf,
    }


def with_robot(record, robot: RobotModel, where: str):
    """``record`` (a primitive's library record) with ``robot`` in its meta.

    DataError when one of its dimensions is not a joint of the robot.
    """
    from dmpctl.storage import Record

    names = record.data.get("names")
    robot.check_joints(tuple(names) if isinstance(names, tuple) else (), f"{where}: dimension")
    return Record(record.kind, dict(record.data), {**record.meta, KEY: robot_meta(robot)})


def robot_of_meta(meta: Mapping[str, Any], where: str) -> RobotModel | None:
    """The robot stored in an entry's ``meta`` (None: none); DataError if it is damaged."""
    entry = meta.get(KEY)
    if entry is None:
        return None
    if not isinstance(entry, Mapping) or not isinstance(entry.get("urdf"), str):
        raise DataError(f"{where}: meta.robot must hold the robot's URDF text")
    import hashlib  # here: loading OpenSSL is for robots, not for every rollout

    text = entry["urdf"]
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    if entry.get("sha256") != digest:
        raise DataError(
            f"{where}: the stored robot's URDF does not match its sha256 "
            f"({str(entry.get('sha256'))[:12]}... stored, {digest[:12]}... computed)"
        )
    try:
        return robot_from_urdf(text, str(entry.get("source") or entry.get("name") or "robot"))
    except DataError as e:
        raise DataError(f"{where}: stored robot: {e}") from None


def stored_robot(library, name: str) -> RobotModel | None:
    """The robot stored with primitive ``name`` of ``library`` (None: none)."""
    return robot_of_meta(library.get(name).meta, f"{library.path}: {name}")


def listed(entry: Mapping[str, Any]) -> dict[str, Any]:
    """``meta["robot"]`` for listings: everything but the URDF text (its size instead)."""
    out = {k: v for k, v in entry.items() if k != "urdf"}
    out["urdf_bytes"] = len(str(entry.get("urdf", "")).encode("utf-8"))
    return out
