"""Lazy package exports: names resolved on first access, so importing a package is free.

A package lists what its modules export, ``{module: "name name ..."}`` (a module
absolute, or a submodule's name relative to the package), and sets
``__getattr__, __dir__, __all__ = lazy_exports(globals(), EXPORTS)``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    namespace: dict[str, Any], exports: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for the package whose globals are ``namespace``."""
    package = namespace["__name__"]
    where = {
        name: module if "." in module else f"{package}.{module}"
        for module, names in exports.items()
        for name in names.split()
    }

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value  # resolved once
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where))

    return __getattr__, __dir__, list(where)
