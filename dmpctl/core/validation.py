"""``check_*`` validators: each returns a clean array or raises DataError.

Messages are exact and tested; ``where`` prefixes them with the file or
argument the data came from.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from dmpctl.errors import DataError, UsageError

MIN_SAMPLES = 5
#: Shortest time step of a demonstration (s): a thousandth of the finest clock
#: the recording formats store (1 ns, which rounds below 1e-9 s); steps near
#: 1e-154 s make 1/dt^2 overflow in the derivatives.
MIN_TIME_STEP = 1e-12


def _fail(where: str, message: str) -> DataError:
    return DataError(f"{where}: {message}" if where else message)


def check_finite(a: np.ndarray, what: str, where: str = "", names: Sequence[str] = ()) -> None:
    """Raise if ``a`` holds NaN or inf, naming the first offending sample."""
    bad = ~np.isfinite(a)
    if bad.any():
        idx = np.argwhere(bad)[0]
        detail = f"sample {idx[0]}"
        if a.ndim == 2:
            col = names[idx[1]] if len(names) > idx[1] else str(idx[1])
            detail += f", dimension {col!r}"
        raise _fail(where, f"{what} contains NaN or inf (first at {detail})")


def check_times(t, where: str = "") -> np.ndarray:
    """Return ``t`` as a float array of shape (n_steps,), strictly increasing.

    Raises DataError for a wrong shape, NaN/inf, fewer than ``MIN_SAMPLES``
    samples, repeated or decreasing timestamps, zero duration, or a step
    shorter than ``MIN_TIME_STEP``.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise _fail(where, f"t must have shape (n_steps,), got {t.shape}")
    if t.shape[0] < MIN_SAMPLES:
        raise _fail(
            where, f"demonstration has {t.shape[0]} samples; at least {MIN_SAMPLES} are needed"
        )
    check_finite(t, "t", where)
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0)) + 1
        kind = "repeated" if dt[k - 1] == 0 else "decreasing"
        raise _fail(
            where,
            f"timestamps must be strictly increasing: {kind} timestamp at sample {k} "
            f"(t = {float(t[k])!r} after {float(t[k - 1])!r})",
        )
    if dt.min() < MIN_TIME_STEP:
        k = int(np.argmin(dt)) + 1
        raise _fail(
            where,
            f"timestamps {float(dt[k - 1]):g} s apart at sample {k}; steps shorter than "
            f"{MIN_TIME_STEP:g} s are not supported",
        )
    return t


def check_positions(y, n_steps: int, where: str = "", names: Sequence[str] = ()) -> np.ndarray:
    """Return ``y`` as a float array of shape (n_steps, n_dims).

    A 1-D ``y`` is taken as one dimension.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] != n_steps or y.shape[1] < 1:
        raise _fail(where, f"y must have shape (n_steps, n_dims) = ({n_steps}, d), got {y.shape}")
    check_finite(y, "y", where, names)
    return y


def check_vector(value, n_dims: int, what: str, where: str = "") -> np.ndarray:
    """Return ``value`` as a finite float vector of shape (n_dims,).

    A scalar is broadcast to every dimension.
    """
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(n_dims, float(a))
    if a.shape != (n_dims,):
        raise _fail(where, f"{what} must have {n_dims} values, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise _fail(where, f"{what} contains NaN or inf")
    return a


def check_batch(value, n_dims: int, what: str, where: str = "") -> np.ndarray:
    """Return ``value`` as a finite float array of shape (n_runs, n_dims).

    A vector of shape (n_dims,) is one run.
    """
    a = np.asarray(value, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != n_dims:
        raise _fail(where, f"{what} must have shape (n_runs, {n_dims}), got {a.shape}")
    if not np.isfinite(a).all():
        raise _fail(where, f"{what} contains NaN or inf")
    return a


def check_positive(value, what: str, where: str = "") -> float:
    """Return ``value`` as a float that is finite and > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _fail(where, f"{what} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise _fail(where, f"{what} must be positive, got {v!r}")
    return v


@contextlib.contextmanager
def overflow_as_error(where: str = "") -> Iterator[None]:
    """Within the block, a floating-point overflow is one DataError, not screens of warnings.

    Numbers near the largest float (1e308) overflow in the first product that
    touches them; what follows is NaN and more warnings.
    """
    try:
        with np.errstate(over="raise"):
            yield
    except FloatingPointError:
        raise _fail(where, "values too large (overflow)") from None


_QUANTITIES = (("x", "position"), ("v", "velocity"), ("a", "acceleration"))


def check_finite_rollout(result, where: str = ""):
    """Return a Rollout or BatchRollout whose trajectory is finite, else raise DataError.

    The message names the quantity and the first sample (and run) that overflowed.
    """
    traj = result.traj
    for attr, quantity in _QUANTITIES:
        a = getattr(traj, attr)
        # One pass without a mask: a sum is finite unless a value is not (or the
        # sum of finite ones overflows: then look at each).
        with np.errstate(over="ignore", invalid="ignore"):
            if math.isfinite(np.add.reduce(a, axis=None)) or np.isfinite(a).all():
                continue
        idx = np.argwhere(~np.isfinite(a))[0]
        run = f"run {idx[0]}, " if a.ndim == 3 else ""
        k, d = idx[-2], idx[-1]
        col = traj.names[d] if len(traj.names) > d else str(d)
        raise _fail(
            where,
            f"the rollout overflows: its {quantity} is not finite ({run}t = {float(traj.t[k]):g} s,"
            f" dimension {col!r}); the start, goal or weights are too large",
        )
    return result


def finite_rollout(method: Callable) -> Callable:
    """Decorate a kind's ``rollout`` or ``rollout_batch``: overflow inside it gives one
    DataError (:func:`check_finite_rollout`), not warnings and a NaN trajectory."""

    @functools.wraps(method)
    def wrapper(self, request):
        with np.errstate(over="ignore", invalid="ignore"):
            return check_finite_rollout(method(self, request))

    return wrapper


def check_parameter(value, what: str) -> float:
    """A caller's parameter as a float that is finite and > 0: :func:`check_positive`'s
    test and words, raised as a UsageError (the value is the caller's, not data)."""
    from dmpctl.errors import UsageError

    try:
        return check_positive(value, what)
    except DataError as e:
        raise UsageError(str(e)) from None


def check_demos(demos: Sequence) -> tuple[str, ...]:
    """The dimension names that all of ``demos`` (Demo objects) share.

    UsageError if there are none; DataError naming the first demo whose names differ from
    the first demo's.
    """
    from dmpctl.errors import UsageError

    if not demos:
        raise UsageError("no demonstrations to learn from")
    names = demos[0].names
    for d in demos[1:]:
        if d.names != names:
            raise DataError(
                f"{d.source or 'demonstration'}: dimensions {list(d.names)} differ from "
                f"{list(names)} of {demos[0].source or 'the first demonstration'}"
            )
    return names


def parse_tolerance(text: str | float) -> tuple[float, bool]:
    """Read a tolerance: ``"0.001"`` (absolute) or ``"2%"`` (of the movement's extent).

    Parameters
    ----------
    text : str or float
        A positive number, optionally followed by ``%`` (surrounding spaces allowed).

    Returns
    -------
    (value, relative) : (float, bool)
        ``parse_tolerance("2%") == (0.02, True)``,
        ``parse_tolerance("0.001") == (0.001, False)``.

    Raises
    ------
    UsageError
        ``tolerance is empty: give a number (0.001) or a percentage of the extent (2%)``;
        ``tolerance 'abc' is not a number or a percentage (e.g. 0.001 or 2%)``;
        ``tolerance 'inf' must be finite``; ``tolerance '-1' must be positive``;
        ``tolerance '150%' must be at most 100%``.
    """
    if isinstance(text, bool):
        raise UsageError(f"tolerance {text!r} is not a number or a percentage (e.g. 0.001 or 2%)")
    if isinstance(text, int | float):
        value, relative, shown = float(text), False, repr(text)
    else:
        raw = str(text)
        shown = repr(raw)
        body = raw.strip()
        if not body:
            raise UsageError(
                "tolerance is empty: give a number (0.001) or a percentage of the extent (2%)"
            )
        relative = body.endswith("%")
        number = body[:-1].strip() if relative else body
        try:
            value = float(number)
        except ValueError:
            raise UsageError(
                f"tolerance {shown} is not a number or a percentage (e.g. 0.001 or 2%)"
            ) from None
    if not math.isfinite(value):
        raise UsageError(f"tolerance {shown} must be finite")
    if value <= 0:
        raise UsageError(f"tolerance {shown} must be positive")
    if relative:
        if value > 100:
            raise UsageError(f"tolerance {shown} must be at most 100%")
        return value / 100.0, True
    return value, False
