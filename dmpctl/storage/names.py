"""Entry names, data keys, kinds and namespaces, and the messages that refuse them.

This module is cheap to import (no numpy, no h5py): the CLI may use it while
parsing arguments.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from dmpctl.errors import DmpctlError, NotFoundError, UsageError
from dmpctl.kinds import NAMES as PRIMITIVE_KINDS

#: Kind of an entry -> the namespace (top-level HDF5 group) that holds it: every
#: primitive kind of the registry, and tasks.
KINDS: dict[str, str] = {**dict.fromkeys(PRIMITIVE_KINDS, "primitives"), "task": "tasks"}

#: Namespace -> the word used for one of its entries in messages.
NAMESPACES: dict[str, str] = {"primitives": "primitive", "tasks": "task"}

MAX_NAME = 128
_NAME_RE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,127}")
NAME_RULE = "names are 1-128 characters of letters, digits, '_', '-' and '.', not starting with '.'"

# Data keys become HDF5 attribute or dataset names, so they are kept to
# identifiers every language can use as a field name.
_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
#: Attribute names of an entry group that belong to the format, not to ``data``.
RESERVED_KEYS = frozenset({"kind", "meta", "index"})


def check_name(name: object, error: type[DmpctlError] = UsageError) -> str:
    """Return ``name`` if it is a valid entry name, else raise ``error``.

    Parameters
    ----------
    name : object
        The candidate name.
    error : type
        The exception class to raise: :class:`UsageError` for a name a user
        typed, :class:`DataError` for one read from a file.

    Raises
    ------
    UsageError or DataError
        ``invalid name 'a/b': names are 1-128 characters of letters, digits,
        '_', '-' and '.', not starting with '.'``.
    """
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        shown = repr(name) if isinstance(name, str) else f"{name!r} ({type(name).__name__})"
        if isinstance(name, str) and len(name) > MAX_NAME:
            shown = f"{name[:20]!r}... ({len(name)} characters)"
        raise error(f"invalid name {shown}: {NAME_RULE}")
    return name


def check_key(key: object, error: type[DmpctlError]) -> str:
    """Return ``key`` if it can name a value of a record's ``data``, else raise ``error``."""
    if not isinstance(key, str) or not _KEY_RE.fullmatch(key):
        raise error(
            f"invalid data key {key!r}: keys are 1-64 letters, digits and '_', "
            "not starting with a digit"
        )
    if key in RESERVED_KEYS:
        raise error(f"invalid data key {key!r}: reserved by the library format")
    return key


def namespace_of(kind: str, error: type[DmpctlError]) -> str:
    """Return the namespace holding entries of ``kind``, else raise ``error``."""
    try:
        return KINDS[kind]
    except (KeyError, TypeError):
        known = ", ".join(sorted(KINDS))
        raise error(f"unknown kind {kind!r} (known kinds: {known})") from None


def check_namespace(namespace: str) -> str:
    """Return ``namespace`` if it is known, else raise :class:`UsageError`."""
    if namespace not in NAMESPACES:
        known = ", ".join(sorted(NAMESPACES))
        raise UsageError(f"unknown namespace {namespace!r} (known namespaces: {known})")
    return namespace


def _quote_list(items: list[str]) -> str:
    quoted = [repr(i) for i in items]
    if len(quoted) == 1:
        return quoted[0]
    return ", ".join(quoted[:-1]) + " or " + quoted[-1]


def not_found(name: str, namespace: str, path: object, existing: Iterable[str]) -> NotFoundError:
    """Build the error for a missing entry, suggesting close names.

    ``no primitive named 'reahc' in library/primitives.h5 (did you mean 'reach'?)``;
    an empty namespace says ``(the library holds no primitives)``.
    """
    import difflib  # only for a name that is not there

    existing = list(existing)
    word = NAMESPACES.get(namespace, "entry")
    message = f"no {word} named {name!r} in {path}"
    close = difflib.get_close_matches(name, existing, n=3, cutoff=0.6)
    if close:
        message += f" (did you mean {_quote_list(close)}?)"
    elif not existing:
        message += f" (the library holds no {namespace})"
    return NotFoundError(message)


def list_names(names: list[str], limit: int = 5) -> str:
    """``'a', 'b' and 'c'`` (``..., and 7 more`` beyond ``limit``)."""
    quoted = [repr(n) for n in names[:limit]]
    if len(names) > limit:
        return ", ".join(quoted) + f" and {len(names) - limit} more"
    if len(quoted) == 1:
        return quoted[0]
    return ", ".join(quoted[:-1]) + " and " + quoted[-1]
