"""One validation for every kind's ``from_mapping``: stored records are input like any other.

Each kind reads its stored mapping through a :class:`MappingReader`, so that a
missing key, a wrong version, a string where a number belongs, a wrong shape or
a NaN all give the same one-line DataError naming the record and the key.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from dmpctl.errors import DataError


class MappingReader:
    """Typed access to a stored primitive mapping ``m`` of kind ``kind``.

    ``where`` (the file and record) prefixes every message.
    """

    def __init__(self, m: Mapping[str, Any], kind: str, where: str = "") -> None:
        self.m = m
        self.kind = kind
        self.pre = f"{where}: " if where else ""

    def fail(self, message: str) -> DataError:
        return DataError(f"{self.pre}{message}")

    def require(self, keys: Sequence[str]) -> None:
        """Every key in ``keys`` is present."""
        missing = [k for k in keys if k not in self.m]
        if missing:
            raise self.fail(f"{self.kind} primitive is missing {', '.join(missing)}")

    def version(self, supported: int | tuple[int, ...]) -> int:
        """The mapping's ``version`` (absent: the first), one of ``supported``."""
        v = self.m.get("version", 1)
        known = (supported,) if isinstance(supported, int) else supported
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or int(v) not in known:
            raise self.fail(f"unsupported {self.kind} primitive version {v!r}")
        return int(v)

    def array(self, key: str, shape: tuple[int | None, ...], positive: bool = False) -> np.ndarray:
        """``m[key]`` as a finite float array of ``shape`` (None: any length, at least 1),
        every entry > 0 when ``positive``."""
        try:
            a = np.asarray(self.m[key])
            if a.dtype.kind not in "iuf":  # not strings ("1.5"), booleans or objects
                raise TypeError
            a = a.astype(float)
        except (TypeError, ValueError):
            raise self.fail(f"{key} must be numbers") from None
        ok = a.ndim == len(shape) and all(
            (n is None and k >= 1) or k == n for k, n in zip(a.shape, shape, strict=False)
        )
        if not ok:
            want = tuple("n" if n is None else n for n in shape)
            raise self.fail(f"{key} must have shape {want}, got {a.shape}".replace("'", ""))
        if not np.isfinite(a).all():
            raise self.fail(f"{key} contains NaN or inf")
        if positive and (a <= 0).any():
            raise self.fail(f"{key} must be positive, got {float(a.min())!r}")
        return a

    def number(self, key: str, *, positive: bool = True, default: float | None = None) -> float:
        """``m[key]`` as a finite float (> 0 when ``positive``)."""
        if key not in self.m and default is not None:
            return default
        value = self.m[key]
        try:
            a = np.asarray(value)
            if isinstance(value, str | bytes | bool) or a.ndim != 0 or a.dtype.kind not in "iuf":
                raise TypeError
            v = float(a)
        except (TypeError, ValueError):
            raise self.fail(f"{key} must be a number, got {value!r}") from None
        if not np.isfinite(v) or (positive and v <= 0):
            raise self.fail(f"{key} must be positive and finite, got {v!r}")
        return v

    def text(self, key: str, choices: Sequence[str] | None = None, default: str | None = None):
        """``m[key]`` as a string, one of ``choices`` when given."""
        value = self.m.get(key, default)
        if isinstance(value, bytes):
            value = value.decode("utf-8", "replace")
        if not isinstance(value, str):
            raise self.fail(f"{key} must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.fail(f"unknown {key} {value!r} (known: {', '.join(choices)})")
        return value

    def names(self, key: str, n: int) -> tuple[str, ...]:
        """``m[key]`` as ``n`` strings."""
        values = self.m[key]
        if isinstance(values, str | bytes):
            values = [values]
        if not isinstance(values, tuple | list | np.ndarray) or not all(
            isinstance(v, str | bytes) for v in values
        ):
            raise self.fail(f"{key} must be strings, got {values!r}")
        out = tuple(v.decode() if isinstance(v, bytes) else str(v) for v in values)
        if len(out) != n:
            raise self.fail(f"{key} must have {n} entries, got {len(out)}")
        return out
