"""Entries read from outside the library (``dmpctl import``), checked before they are stored.

Here rather than in :mod:`dmpctl.catalog`: a task's index needs its primitives from the
library (:mod:`dmpctl.tasks.store`, which reads them through the catalog).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dmpctl.errors import DataError, LibraryError


def checked_entry(name: str, record, index: dict, *, library) -> dict:
    """Validate an entry read from outside (``dmpctl import``) into ``library`` (a
    :class:`dmpctl.storage.Library`); return the index to store.

    A primitive must rebuild through its kind (an unknown gate or a weight matrix of the
    wrong shape is refused before it is stored) and gets the index its own fields give:
    the document's index is a listing, not a source of truth. A primitive's recorded
    start joints (``meta.start_joints``) and robot (``meta.robot``, its URDF against its
    sha256) must read as rollout reads them (:mod:`dmpctl.robot.start`,
    :mod:`dmpctl.robot.store`). A task must parse as a task and its primitives be in
    ``library``, fitting its steps; its index is derived as ``compose --save`` derives
    it (:func:`dmpctl.tasks.store.imported_task_index`).
    """
    if record.namespace == "tasks":
        from dmpctl.tasks.store import imported_task_index

        return imported_task_index(library, name, record)
    from dmpctl.catalog import primitive_from_record, primitive_index

    try:
        prim = primitive_from_record(record, where=name)
    except LibraryError as e:
        raise DataError(str(e)) from None  # the document is bad, not the library
    _check_robot_meta(name, record.meta)
    return primitive_index(prim, record)


def _check_robot_meta(name: str, meta: Mapping[str, Any]) -> None:
    """DataError naming ``meta.start_joints`` or ``meta.robot`` where either does not read
    back as every rollout reads it."""
    if "start_joints" in meta:
        from dmpctl.robot.start import recorded_start

        recorded_start(meta, name)
    if "robot" in meta:
        from dmpctl.robot.store import robot_of_meta

        robot_of_meta(meta, name)
