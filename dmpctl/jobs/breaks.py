"""Which limits a rollout breaks: dimension, limit, bound, value and time, for people.

The judgement itself is :meth:`dmpctl.core.batch.Limits.broken` (which ``held`` and
``positions_held`` use too); this module names what broke, with the same peaks, for
the summaries (``"limits_broken"``) and the exit-3 message.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmpctl.core.batch import Limits, envelope


def extremes(x: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest position along ``axis``, between samples too
    (:func:`dmpctl.core.batch.envelope`)."""
    e = envelope(x, axis=axis, tol=0.0)
    return e.lower, e.upper


def broken_limits(
    names: Sequence[str],
    limits: Limits,
    t: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    peaks: tuple[np.ndarray, np.ndarray] | None = None,
) -> list[dict]:
    """Every limit the path ``x``, ``v``, ``a`` (n, d) at times ``t`` breaks, position first.

    Each: ``{"dimension", "limit", "bound", "value", "t"}``, ``limit`` one of
    ``lower``, ``upper`` (position), ``velocity``, ``acceleration``; ``t`` the
    sample at which the value is reached. ``peaks``: the peak |v| and |a| the summary
    judged (default: the bounds between these samples).
    """
    lo, hi = extremes(x)
    pv, pa = peaks if peaks is not None else (envelope(v).peak, envelope(a).peak)
    out = run_breaks(names, limits, pv, pa, lo, hi)
    series = {"lower": -x, "upper": x, "velocity": np.abs(v), "acceleration": np.abs(a)}
    for b in out:
        k = int(np.argmax(series[b["limit"]][:, list(names).index(b["dimension"])]))
        b["t"] = float(t[k])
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
    bad = limits.broken(peak_vel, peak_acc, pos_min, pos_max)
    given = {
        "lower": (limits.lower, pos_min),
        "upper": (limits.upper, pos_max),
        "velocity": (limits.max_vel, peak_vel),
        "acceleration": (limits.max_acc, peak_acc),
    }
    return [
        {"dimension": names[d], "limit": key, "bound": float(bound[d]), "value": float(value[d])}
        for key, (bound, value) in given.items()
        if key in bad
        for d in np.flatnonzero(bad[key])
    ]


def describe(breaks: Sequence[dict]) -> str:
    """The first broken limit in words, and how many more: for the exit-3 message."""
    b = breaks[0]
    what = f"{b['limit']} position" if b["limit"] in ("lower", "upper") else b["limit"]
    at = f" at t = {b['t']:.3f} s" if "t" in b else ""
    more = f", and {len(breaks) - 1} more" if len(breaks) > 1 else ""
    return f"{b['dimension']} {what} limit {b['bound']:.6g}: {b['value']:.6g}{at}{more}"


def first_break(point_names: Sequence[str], limits: Limits, runs, first_run: int) -> str:
    """The first broken run of ``runs`` (a :class:`~dmpctl.jobs.summary.Runs`, numbered
    from ``first_run``) and its first broken limit, in words."""
    i = int(np.argmax(~runs.within_limits))
    if i in runs.breaks:  # its joints' (a Cartesian run executed by a robot)
        return f"run {first_run + i}: {runs.breaks[i]}"
    extremes = (None, None) if runs.pos_min is None else (runs.pos_min[i], runs.pos_max[i])
    args = (runs.peak_vel[i], runs.peak_acc[i], *extremes)
    return f"run {first_run + i}: {describe(run_breaks(point_names, limits, *args))}"
