"""Defaults of segmentation, importable without numpy (the CLI shows them in --help)."""

from __future__ import annotations

#: A rest is slower than this fraction of the demonstration's peak speed ...
DEFAULT_REST_SPEED = 0.02
#: ... for at least this many seconds.
DEFAULT_REST_TIME = 0.2
