"""The HDF5 movement library (docs/library-format.md).

``Library`` stores named :class:`Record` s (primitives and tasks) in one HDF5
file with atomic, serialized writes. Submodules are imported lazily so that
``import dmpctl.storage`` stays cheap (h5py and numpy load on first use).
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

#: module (absolute, or a submodule of this package) -> the names it exports here
_EXPORTS = {
    "library": "Library default_library_path DEFAULT_LIBRARY",
    "transaction": "Transaction EntryExistsError",
    "record": "Record identical default_index",
    "names": "check_name KINDS NAMESPACES NAME_RULE",
}


__getattr__, __dir__, __all__ = lazy_exports(globals(), _EXPORTS)
