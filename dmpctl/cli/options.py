"""Shared options and argument parsing for the commands."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence

import click

from dmpctl.errors import UsageError


def library_option(f):
    return click.option(
        "--library",
        "library_path",
        type=click.Path(dir_okay=False),
        envvar="DMPCTL_LIBRARY",
        default=None,
        help="Library file [default: library/primitives.h5, or $DMPCTL_LIBRARY].",
    )(f)


def json_option(f):
    return click.option("--json", "as_json", is_flag=True, help="Print JSON on stdout.")(f)


def open_library(path: str | None):
    from dmpctl.storage import Library

    return Library(path)


def echo_json(obj) -> None:
    click.echo(json.dumps(obj, indent=2, sort_keys=False, default=_json_default))


def _json_default(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def parse_floats(text: str, what: str) -> list[float]:
    """``"1,2.5,-3"`` -> [1.0, 2.5, -3.0] (UsageError naming ``what``)."""
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            v = float(part)
        except ValueError:
            raise UsageError(f"{what}: {part!r} is not a number") from None
        if not math.isfinite(v):
            raise UsageError(f"{what}: {part!r} is not a finite number")
        out.append(v)
    return out


def parse_vector(texts: Sequence[str], names: Sequence[str], base, what: str):
    """A per-dimension vector from ``--goal`` style values.

    Either comma-separated values for every dimension in order, or
    ``name=value`` pairs (comma-separated or repeated) for some dimensions,
    the others keeping ``base``.
    """
    import numpy as np

    if not texts:
        return None
    parts = [p.strip() for t in texts for p in t.split(",") if p.strip()]
    pairs = [p for p in parts if "=" in p]
    if pairs and len(pairs) != len(parts):
        raise UsageError(f"{what}: mix of name=value pairs and plain values")
    if not pairs:
        values = parse_floats(",".join(parts), what)
        if len(values) != len(names):
            raise UsageError(
                f"{what}: expected {len(names)} values ({', '.join(names)}), got {len(values)}"
            )
        return np.array(values)
    out = np.array(base, dtype=float, copy=True)
    for p in pairs:
        key, _, val = p.partition("=")
        key = key.strip()
        if key not in names:
            raise UsageError(f"{what}: unknown dimension {key!r} (dimensions: {', '.join(names)})")
        out[list(names).index(key)] = parse_floats(val, f"{what} {key}")[0]
    return out


def parse_limit(text: str | None, what: str):
    return None if text is None else parse_floats(text, what)


class Progress:
    """A progress line on stderr, shown only when stderr is a terminal."""

    def __init__(self, total: int, label: str, min_total: int = 2) -> None:
        self.total = total
        self.label = label
        self.enabled = sys.stderr.isatty() and total >= min_total
        self._last = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        pct = int(100 * done / max(self.total, 1))
        if pct != self._last:
            self._last = pct
            width = 30
            filled = width * done // max(self.total, 1)
            bar = "#" * filled + "-" * (width - filled)
            sys.stderr.write(f"\r{self.label} [{bar}] {done}/{self.total}")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def obstacle_options(f):
    """``--obstacle``, ``--obstacles``, ``--avoidance`` and the field's parameters."""
    opts = [
        click.option(
            "--obstacle",
            "obstacle_specs",
            multiple=True,
            metavar="X,Y[,Z][,r=R]",
            help="An obstacle (repeatable): its center, and a radius (distance is to the surface).",
        ),
        click.option(
            "--obstacles",
            "obstacles_path",
            metavar="FILE.csv",
            help="Obstacles from a CSV file (columns x,y[,z][,r][,vx,vy[,vz]]).",
        ),
        click.option(
            "--avoidance",
            type=click.Choice(["park", "steering"]),
            default="park",
            show_default=True,
            help="Dynamic potential field (Park 2008) or steering angle (Hoffmann 2009).",
        ),
        click.option(
            "--lambda",
            "lam",
            type=float,
            help="Park: field strength lambda, relative to the movement's size L (the field "
            "uses lambda L^2) [default: 1.0].",
        ),
        click.option(
            "--beta",
            type=float,
            help="Park: exponent beta [default: 1.5]; steering: beta [default: 20/pi].",
        ),
        click.option("--gamma", type=float, help="Steering: gain gamma [default: 1000]."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f
