"""Resource caps: how much one input may make dmpctl allocate, checked before it does.

A few bytes of input can ask for terabytes (``dt = 1e-9``, ``wait = 1e7``, 20,000
kernels on 153 samples); each cap below turns such a request into one error
that names the cap and, where a user may need more, the environment variable
that raises it. The table of ``docs/limits.md`` ("Resource caps") lists
:data:`CAPS`.

Memory of a rollout grows with its samples times the primitive's kernels and
dimensions (the forcing term is evaluated on every sample): the defaults keep
one rollout under about a gigabyte.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass

from dmpctl.errors import DataError, DmpctlError, UsageError


@dataclass(frozen=True)
class Cap:
    """A limit of ``default`` on a count of ``unit``; ``env`` (if any) raises it."""

    name: str
    unit: str
    default: int
    env: str | None = None

    def value(self) -> int:
        """The cap in force: ``env``'s value (a positive integer) or the default."""
        text = os.environ.get(self.env, "") if self.env else ""
        if not text.strip():
            return self.default
        try:
            v = float(text)
        except ValueError:
            v = 0.0
        if not (v >= 1 and v == int(v)):
            raise UsageError(f"{self.env} must be a positive integer, got {text!r}")
        return int(v)

    def check(self, n: float, what: str, error: type[DmpctlError] = UsageError) -> None:
        """Raise ``error`` if the count ``n`` is over the cap; ``what`` says what asked for it."""
        cap = self.value()
        if n > cap:
            how = f" (raise it with {self.env})" if self.env else ""
            raise error(f"{what}: {_count(n)} {self.unit}, more than the cap of {cap}{how}")


def cap(name: str, unit: str, default: int, key: str | None = None) -> Cap:
    """A :class:`Cap`; ``key`` names its environment variable, ``DMPCTL_MAX_<key>``."""
    return Cap(name, unit, default, None if key is None else f"DMPCTL_MAX_{key}")


SAMPLES = cap("samples per rollout", "samples", 1_000_000, "SAMPLES")
DEMO_SAMPLES = cap("samples of a resampled demonstration", "samples", 10_000_000, "DEMO_SAMPLES")
JOB_VALUES = cap(
    "values per generalize job (steps x runs x dimensions)", "values", 200_000_000, "JOB_VALUES"
)
GOALS = cap("goals in a goal grid", "goals", 10_000_000, "GOALS")
KERNELS = cap("kernels of a primitive", "kernels", 1000, "KERNELS")
REGRESSION = cap(
    "kernels x demonstration samples (the regression matrix)", "values", 100_000_000, "REGRESSION"
)
WAIT = cap("seconds of a task step's wait, hold or duration", "s", 3600, "WAIT")
NESTING = cap("nesting depth of a JSON or TOML document", "levels", 64)
# A library or an imported JSON document from elsewhere (2^24 float64: 128 MiB;
# a primitive holds a few hundred; HDF5's own rank limit, H5S_MAX_RANK).
ARRAY_ELEMENTS = cap(
    "elements of one stored or imported array", "elements", 1 << 24, "ARRAY_ELEMENTS"
)
ARRAY_RANK = cap("dimensions (rank) of one stored or imported array", "dimensions", 32)

#: Every cap, in the order of the documentation's table.
CAPS = (
    SAMPLES,
    DEMO_SAMPLES,
    JOB_VALUES,
    GOALS,
    KERNELS,
    REGRESSION,
    WAIT,
    NESTING,
    ARRAY_ELEMENTS,
    ARRAY_RANK,
)


def _count(n: float) -> str:
    return str(int(n)) if float(n).is_integer() and abs(n) < 1e18 else f"{n:.3g}"


def check_samples(n: float, what: str, error: type[DmpctlError] = UsageError) -> None:
    """A rollout of ``n`` samples (``what``: how it was asked for) is within :data:`SAMPLES`."""
    SAMPLES.check(n, what, error)


def check_job(n_runs: int, n_steps: int, n_dims: int) -> None:
    """A job keeping ``n_runs x n_steps x n_dims`` values is within :data:`JOB_VALUES`.

    Counted in Python integers, so no product overflows.
    """
    n = int(n_runs) * int(n_steps) * int(n_dims)
    JOB_VALUES.check(n, f"{n_runs} runs x {n_steps} steps x {n_dims} dimensions")


def check_goal_grid(counts: Sequence[int]) -> None:
    """A goal grid of ``counts`` points per dimension (their product) is within :data:`GOALS`."""
    n = 1
    for c in counts:
        n *= int(c)
    GOALS.check(n, "goal grid of " + " x ".join(str(int(c)) for c in counts))


def check_kernels(n_kernels: int, n_samples: int) -> None:
    """Learning ``n_kernels`` from ``n_samples`` samples (all demonstrations) is within caps.

    :data:`KERNELS` bounds the kernels themselves: narrow kernels densify the
    regression points (about four per kernel width), so memory and time grow with
    the kernels squared whatever the demonstration (1,000: under a gigabyte).
    :data:`REGRESSION` bounds the regression matrix, one row per sample and one
    column per kernel.
    """
    KERNELS.check(n_kernels, "n_kernels")
    REGRESSION.check(int(n_kernels) * int(n_samples), f"{n_kernels} kernels x {n_samples} samples")


def check_seconds(seconds: float, what: str) -> None:
    """A task step's ``what`` of ``seconds`` is within :data:`WAIT` (DataError: a file's value)."""
    WAIT.check(seconds, what, DataError)


# Strings and comments, whose brackets do not nest: JSON's double-quoted strings;
# TOML's basic and literal strings (single-line and multi-line) and comments.
_JSON_SKIP = re.compile(r'"(?:[^"\\]|\\.)*"')
_TOML_SKIP = re.compile(
    r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*'
)
_OTHER = re.compile(r"[^\[\]{}]+")
# A TOML dotted key (a.b.c, or "a"."b" once strings are out) nests a table per dot;
# a float has at most one dot in such a run.
_TOML_KEY_RUN = re.compile(r"[\w\-. \t]+")
_OPEN, _CLOSE = "[{", "]}"


def nesting_depth(text: str, toml: bool = False) -> int:
    """The deepest nesting of ``[`` and ``{`` in JSON (or TOML) ``text``, strings aside.

    TOML adds its longest dotted key. An upper bound for malformed text (an
    unterminated string's brackets count).
    """
    code = (_TOML_SKIP if toml else _JSON_SKIP).sub("", text)
    dots = 0
    if toml:
        dots = max((run.count(".") for run in _TOML_KEY_RUN.findall(code)), default=0)
    depth = deepest = 0
    for ch in _OTHER.sub("", code):
        if ch in _OPEN:
            depth += 1
            deepest = max(deepest, depth)
        elif ch in _CLOSE:
            depth -= 1
    return deepest + dots


def check_nesting(text: str, what: str, toml: bool = False) -> None:
    """``text`` nests no deeper than :data:`NESTING` (DataError naming ``what``), so that
    a parser's recursion cannot overflow the stack."""
    NESTING.check(nesting_depth(text, toml), f"{what}: nested too deep", DataError)
