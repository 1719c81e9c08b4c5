"""The HDF5 movement library (docs/library-format.md).

``Library`` stores named :class:`Record` s (primitives and tasks) in one HDF5
file with atomic, serialized writes. Submodules are imported lazily so that
``import dmpctl.storage`` stays cheap (h5py and numpy load on first use).
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

_LAZY = {
    "Library": "dmpctl.storage.library",
    "Transaction": "dmpctl.storage.library",
    "EntryExistsError": "dmpctl.storage.library",
    "default_library_path": "dmpctl.storage.library",
    "DEFAULT_LIBRARY": "dmpctl.storage.library",
    "Record": "dmpctl.storage.record",
    "identical": "dmpctl.storage.record",
    "default_index": "dmpctl.storage.record",
    "check_name": "dmpctl.storage.names",
    "KINDS": "dmpctl.storage.names",
    "NAMESPACES": "dmpctl.storage.names",
    "NAME_RULE": "dmpctl.storage.names",
}

__all__ = list(_LAZY)

__getattr__, __dir__ = lazy_exports(globals(), _LAZY)
