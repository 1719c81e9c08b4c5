"""What the reader accepts of an HDF5 file before it reads any data (docs/limits.md).

HDF5 can make a read fetch bytes from elsewhere: an external or soft link opens
another object or file, a dataset with *external storage* reads a raw file
named in its header, a *virtual* dataset maps other files' datasets, and a
chunked one runs filters (some loaded as plugins). A header may also declare an
array far larger than the file. The format uses none of these, so every object
is checked here first: hard links only, compact or contiguous datasets whose
declared bytes are stored inside the file, sizes within the caps
(:data:`dmpctl.core.caps.ARRAY_ELEMENTS`, :data:`~dmpctl.core.caps.ARRAY_RANK`).
"""

from __future__ import annotations

import math

from dmpctl.core import caps
from dmpctl.errors import DataError

# Bytes below which an attribute cannot exhaust memory (an object header holds up to 64 KiB).
_SMALL = 1 << 16


class Refused(Exception):
    """An object the format does not allow; the message names it (``/primitives/a/x0 ...``)."""


def array_size_problem(shape: tuple[int, ...]) -> str | None:
    """Why an array of ``shape`` may not be allocated (the cap in the message), or None.

    Its rank and its element count (or its longest side: ``(0, 2**62)`` holds no
    element but no library can take it) are within the caps.
    """
    what = f"shape {tuple(shape)}"
    try:
        caps.ARRAY_RANK.check(len(shape), what, DataError)
        caps.ARRAY_ELEMENTS.check(max(math.prod(shape), *shape, 0), what, DataError)
    except DataError as exc:
        return str(exc)
    return None


def _h5py():
    import h5py

    return h5py


def _path(group, name: str) -> str:
    return f"{group.name.rstrip('/')}/{name}"


def check_link(group, name: str) -> None:
    """Refuse ``group/name`` unless it is a hard link (soft and external links lead elsewhere)."""
    h5py = _h5py()
    link = group.get(name, getlink=True)
    if link is None or isinstance(link, h5py.HardLink):
        return
    where = _path(group, name)
    if isinstance(link, h5py.SoftLink):
        raise Refused(f"{where} is a soft link to {link.path}")
    if isinstance(link, h5py.ExternalLink):
        raise Refused(f"{where} is an external link to {link.filename}:{link.path}")
    raise Refused(f"{where} is a link of an unknown type")


def _file_size(obj) -> int:
    return _h5py().h5i.get_file_id(obj.id).get_filesize()


def check_dataset(dset) -> None:
    """Refuse a dataset that is not stored, whole, inside the file as the format says.

    Allowed: compact or contiguous layout, no external storage, declared bytes
    (shape x item size) equal to the bytes stored, and within the file and the
    caps. Nothing is read.
    """
    h5d = _h5py().h5d
    where = dset.name
    plist = dset.id.get_create_plist()
    layout = plist.get_layout()
    if layout == h5d.VIRTUAL:
        raise Refused(f"{where} is a virtual dataset (its data would come from other files)")
    if layout == h5d.CHUNKED:
        raise Refused(f"{where} uses chunked storage (the format stores compact or contiguous)")
    if layout not in (h5d.COMPACT, h5d.CONTIGUOUS):
        raise Refused(f"{where} has an unknown storage layout ({layout})")
    if plist.get_external_count():
        raise Refused(f"{where} uses external storage (its data would be read from another file)")
    shape = dset.shape
    if shape is None:
        return  # a null dataspace holds nothing; the codec refuses it as malformed
    declared = math.prod(shape) * dset.dtype.itemsize
    size = _file_size(dset)
    _check_declared(where, f"shape {shape}, {declared} bytes", declared, size, shape)
    stored = dset.id.get_storage_size()
    if stored != declared:
        raise Refused(f"{where} declares {declared} bytes of data but stores {stored}")
    if layout == h5d.CONTIGUOUS and declared:
        offset = dset.id.get_offset()
        if offset is None or offset + declared > size:
            raise Refused(f"{where}: its data lies beyond the end of the file ({size} bytes)")


def check_attribute(obj, key: str) -> None:
    """Refuse attribute ``key`` of ``obj`` if it declares more bytes than the file or the caps."""
    aid = obj.attrs.get_id(key)
    shape = aid.shape or ()
    declared = math.prod(shape) * aid.get_type().get_size()  # 0 elements: H5A says error
    if declared <= _SMALL and len(shape) <= 1:
        return  # a header holds that much: nothing to fear, and reads stay fast
    where = f"attribute {key!r} of {obj.name}"
    _check_declared(where, f"{declared} bytes", declared, _file_size(obj), shape)


def _check_declared(where: str, what: str, declared: int, size: int, shape: tuple) -> None:
    """Refuse an object declaring more bytes than the whole file, or more than the caps."""
    if declared > size:
        raise Refused(f"{where} declares {what}, more than the whole file ({size} bytes)")
    problem = array_size_problem(shape)
    if problem is not None:
        raise Refused(f"{where} has {problem}")


def check_tree(group) -> None:
    """:func:`check_link` and :func:`check_dataset` for everything below ``group``.

    For objects a writer copies without reading (compaction): a copy must not
    pull another file's data into the library.
    """
    h5py = _h5py()
    for name in group:
        check_link(group, name)
        obj = group[name]
        if isinstance(obj, h5py.Dataset):
            check_dataset(obj)
        elif isinstance(obj, h5py.Group):
            check_tree(obj)
