"""Which limits a rollout breaks: dimension, limit, bound, value and time, for people.

The judgement itself is :class:`dmpctl.core.batch.Limits` (``held``,
``positions_held``); this module names what broke, with the same peaks and
tolerances, for the summaries (``"limits_broken"``) and the exit-3 message.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmpctl.core.batch import Limits, peak

RTOL = 1e-9  # as Limits.held
ATOL = 1e-12  # as Limits.positions_held


def extremes(x: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest position along ``axis``, between samples (as :func:`peak`)."""
    return -peak(-x, axis=axis), peak(x, axis=axis)


def broken_limits(
    names: Sequence[str], limits: Limits, t: np.ndarray, x: np.ndarray, v: np.ndarray, a: np.ndarray
) -> list[dict]:
    """Every limit the path ``x``, ``v``, ``a`` (n, d) at times ``t`` breaks, position first.

    Each: ``{"dimension", "limit", "bound", "value", "t"}``, ``limit`` one of
    ``lower``, ``upper`` (position), ``velocity``, ``acceleration``; ``t`` the
    sample at which the value is reached.
    """
    lo, hi = extremes(x)
    checks = []
    if limits.lower is not None:
        checks.append(("lower", limits.lower, lo, x, lo < limits.lower - ATOL, np.argmin))
    if limits.upper is not None:
        checks.append(("upper", limits.upper, hi, x, hi > limits.upper + ATOL, np.argmax))
    pv, pa = peak(np.abs(v)), peak(np.abs(a))
    checks.append(
        ("velocity", limits.max_vel, pv, np.abs(v), pv > limits.max_vel * (1 + RTOL), np.argmax)
    )
    checks.append(
        ("acceleration", limits.max_acc, pa, np.abs(a), pa > limits.max_acc * (1 + RTOL), np.argmax)
    )
    out = []
    for limit, bound, value, series, bad, where in checks:
        for d in np.flatnonzero(bad):
            k = int(where(series[:, d]))
            out.append(
                {
                    "dimension": names[d],
                    "limit": limit,
                    "bound": float(bound[d]),
                    "value": float(value[d]),
                    "t": float(t[k]),
                }
            )
    return out


def run_breaks(
    names: Sequence[str],
    limits: Limits,
    peak_vel: np.ndarray,
    peak_acc: np.ndarray,
    pos_min: np.ndarray | None,
    pos_max: np.ndarray | None,
) -> list[dict]:
    """The limits one run of a summary breaks (as :func:`broken_limits`, without times)."""
    checks = []
    if pos_min is not None and limits.lower is not None:
        checks.append(("lower", limits.lower, pos_min, pos_min < limits.lower - ATOL))
    if pos_max is not None and limits.upper is not None:
        checks.append(("upper", limits.upper, pos_max, pos_max > limits.upper + ATOL))
    checks.append(("velocity", limits.max_vel, peak_vel, peak_vel > limits.max_vel * (1 + RTOL)))
    checks.append(
        ("acceleration", limits.max_acc, peak_acc, peak_acc > limits.max_acc * (1 + RTOL))
    )
    return [
        {"dimension": names[d], "limit": limit, "bound": float(bound[d]), "value": float(value[d])}
        for limit, bound, value, bad in checks
        for d in np.flatnonzero(bad)
    ]


def describe(breaks: Sequence[dict]) -> str:
    """The first broken limit in words, and how many more: for the exit-3 message."""
    b = breaks[0]
    what = f"{b['limit']} position" if b["limit"] in ("lower", "upper") else b["limit"]
    at = f" at t = {b['t']:.3f} s" if "t" in b else ""
    more = f", and {len(breaks) - 1} more" if len(breaks) > 1 else ""
    return f"{b['dimension']} {what} limit {b['bound']:.6g}: {b['value']:.6g}{at}{more}"
