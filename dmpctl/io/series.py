"""Samples in time order: sorting, repeated times, splitting at gaps, Demo objects.

The numeric end of the recording readers (:mod:`dmpctl.io.topics`, :mod:`dmpctl.io.tf`,
:mod:`dmpctl.io.jointsets`); imports none of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError
from dmpctl.io.common import POSE_NAMES, POSE_UNITS, fmt_ns


class Extracted:
    """One channel as arrays, in file order.

    Attributes
    ----------
    stamps : array of int64, shape (n_rows,), or None
        Header stamps in ns; None when the type or the messages carry none.
    y : array, shape (n_rows, n_dims)
    names : tuple of str
    rows : array of int, shape (n_rows,)
        The message each row comes from (messages of another joint set are left out).
    present : array of bool, shape (n_rows, n_dims)
        False where a message does not carry a joint (``y`` is NaN there).
    publisher : array of int, shape (n_rows,)
        The joint set (publisher) of each row.
    frame_id : str or None
        The first message's (in file order) frame id; None when it has none or it is empty.
    """

    def __init__(self, stamps, y, names, rows=None, present=None, publisher=None, frame_id=None):
        self.stamps = stamps
        self.y = y
        self.names = tuple(names)
        self.frame_id = frame_id or None
        n = y.shape[0]
        self.rows = np.arange(n) if rows is None else rows
        self.present = np.ones(y.shape, dtype=bool) if present is None else present
        self.publisher = np.zeros(n, dtype=np.intp) if publisher is None else publisher


@dataclass(frozen=True)
class Samples:
    """The samples in time order, and where the demonstrations start and end."""

    ns: np.ndarray  # int64 ns, shape (n_kept,)
    y: np.ndarray  # shape (n_kept, n_dims)
    time_source: str  # the one used: 'header' or 'log'
    dropped: int  # repeated timestamps dropped
    bounds: list[int]  # segment k is [bounds[k], bounds[k + 1])
    gap: float


def choose_times(lt: np.ndarray, stamps: np.ndarray | None, time_source: str):
    """('header', stamps) when asked for and not all zero, else ('log', log times)."""
    if time_source == "header" and stamps is not None and stamps.any():
        return "header", stamps
    return "log", lt


def sort_unique(where: str, ns: np.ndarray, y: np.ndarray, used: str, dedupe: bool):
    """Sort by time (stable); drop repeated times (``dedupe``) or refuse them."""
    order = np.argsort(ns, kind="stable")
    ns, y = ns[order], y[order]
    rep = np.diff(ns) == 0
    dropped = 0
    if rep.any():
        if not dedupe:
            k = int(np.argmax(rep)) + 1
            raise DataError(
                f"{where}: repeated timestamp: two messages at {used} time "
                f"{fmt_ns(ns[k])} s (dedupe=True keeps the first)"
            )
        keep_mask = np.concatenate([[True], ~rep])
        dropped = int((~keep_mask).sum())
        ns, y = ns[keep_mask], y[keep_mask]
    return ns, y, dropped


def split(where: str, ns: np.ndarray, y: np.ndarray, used: str, gap: float, dropped=0):
    """:class:`Samples` split at gaps over ``gap`` s (segments of at least 5 samples)."""
    cuts = np.flatnonzero(np.diff(ns) > gap * 1e9) + 1 if math.isfinite(gap) else []
    bounds = [0, *(int(c) for c in cuts), ns.shape[0]]
    n_seg = len(bounds) - 1
    for k in range(n_seg):
        n = bounds[k + 1] - bounds[k]
        if n_seg > 1 and n < 5:
            raise DataError(
                f"{segment_source(where, k, n_seg)}: {n} messages between gaps over "
                f"{gap:g} s; at least 5 are needed (a larger split_gap joins segments)"
            )
    return Samples(ns, y, used, dropped, bounds, gap)


def check_cover(
    where: str, what: str, t: np.ndarray, base: np.ndarray, thr: float, t0: int, others: str
) -> None:
    """Fail where ``what`` (samples ``t``, int64 ns) has none near the base times ``base``.

    A run of ``base`` times farther than ``thr`` ns from any sample of ``t`` is an error
    naming the gap in seconds from ``t0``: interpolating across it would invent a movement.
    ``others`` ends the message: who has samples there.
    """

    def fail(a: int, b: int):
        raise DataError(
            f"{where}: {what} has no samples from t = {(a - t0) / 1e9:.3f} s to "
            f"t = {(b - t0) / 1e9:.3f} s, where {others}"
        )

    if t.size == 0:
        fail(int(base[0]), int(base[-1]))
    if t[0] > base[0] + thr:
        fail(int(base[0]), int(t[0]))
    if t[-1] < base[-1] - thr:
        fail(int(t[-1]), int(base[-1]))
    for k in np.flatnonzero(np.diff(t) > thr):
        a, b = int(t[k]), int(t[k + 1])
        if ((base > a + thr) & (base < b - thr)).any():
            fail(a, b)


def segment_source(where: str, k: int, n_seg: int) -> str:
    return where if n_seg == 1 else f"{where} (segment {k + 1} of {n_seg})"


def make_demos(where: str, kind: str, names, s: Samples, meta: dict) -> list[Demo]:
    """One Demo per segment, ``t`` from 0 and the absolute start in ``meta['t0_ns']``."""
    names = POSE_NAMES if kind == "pose" else tuple(names)
    units = POSE_UNITS if kind == "pose" else ()
    n_seg = len(s.bounds) - 1
    demos = []
    for k in range(n_seg):
        a, b = s.bounds[k], s.bounds[k + 1]
        t = (s.ns[a:b] - s.ns[a]) / 1e9  # exact: integer ns over 1e9
        m = {
            **meta,
            "kind": kind,
            "time_source": s.time_source,
            "t0_ns": int(s.ns[a]),
            "segment": k + 1,
            "n_segments": n_seg,
            "split_gap": s.gap,
            "messages": b - a,
        }
        if kind == "joint":
            m["joints"] = list(names)
        if s.dropped:
            m["dropped_repeats"] = s.dropped
        demos.append(Demo(t, s.y[a:b], names, units, segment_source(where, k, n_seg), m))
    return demos
