"""Numbers typed by users (options, task files, CSV cells): parsed once, refused with a reason.

Standard library only: the command line parses with it before numpy is imported.
"""

from __future__ import annotations

import math


def finite_float(text: str) -> float:
    """``float(text)`` if it is a finite number, else ValueError("not a number" or
    "not a finite number") for the caller to put in its own message."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError("not a number") from None
    if not math.isfinite(value):
        raise ValueError("not a finite number")
    return value
