"""The registry of primitive kinds: stored kind name -> its implementation.

A closed table: the stored kind name selects one of these packages of dmpctl's
own, and nothing named in a file is ever imported. Adding a kind means adding
its package under ``dmpctl.core`` (exposing ``KIND``, a
:class:`dmpctl.core.primitive.Kind`) and one line here.

The packages are imported on first use, so that light commands (``--help``,
listings) never pay for the numerical code.
"""

from __future__ import annotations

import importlib
from functools import cache

#: Stored kind name -> the package that implements it. For ``kind = auto`` the
#: kinds are asked in this order whether demonstrations are theirs; the first
#: (the default) takes what no other claims.
PACKAGES = {
    "discrete": "dmpctl.core.discrete",
    "cartesian": "dmpctl.core.cartesian",
    "rhythmic": "dmpctl.core.rhythmic",
    "parameterized": "dmpctl.core.parameterized",
}
NAMES = tuple(PACKAGES)
DEFAULT = "discrete"


@cache
def get(name: str):
    """The :class:`~dmpctl.core.primitive.Kind` stored as ``name``; KeyError if unknown."""
    return importlib.import_module(PACKAGES[name]).KIND


def known(name: str) -> bool:
    return name in PACKAGES


def all_kinds() -> list:
    """Every registered kind, in registry order."""
    return [get(n) for n in NAMES]


def for_demos(demos) -> str:
    """The kind that ``kind = auto`` learns from ``demos``."""
    for name in NAMES:
        if name != DEFAULT and get(name).matches is not None and get(name).matches(demos):
            return name
    return DEFAULT


def rollout_options() -> list[tuple[str, object]]:
    """``(kind name, RolloutOption)`` of every kind, from the kinds' light ``options`` modules."""
    return [
        (name, opt)
        for name in NAMES
        for opt in importlib.import_module(PACKAGES[name] + ".options").ROLLOUT_OPTIONS
    ]


def kind_of(prim):
    """The registered kind of the primitive ``prim``."""
    return get(prim.kind)
