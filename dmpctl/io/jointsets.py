"""Joint states of several publishers on one topic, merged by joint name.

On a real arm ``/joint_states`` carries the messages of several publishers (the arm's
joint_state_broadcaster at 100 Hz, the gripper's at 30 Hz), each naming only its own joints.
A *joint set* is the set of names one message carries (its order may change from message to
message); each set is taken as one publisher.

- Without ``joints``: the most frequently published set is read, in the order of its first
  message; the other sets are named in one :class:`~dmpctl.io.common.DataWarning`.
- With ``joints``: each selected joint is read from whichever messages carry it. When they
  all come from one set nothing is interpolated; otherwise every joint is interpolated
  linearly onto one time base, ``y_j(t_k) = interp(t_k; t_j, y_j)``, where ``t_k`` are the
  stamps of the fastest selected publisher (the smallest median interval) inside the time
  every selected joint covers, or a uniform grid of step ``dt``. A selected joint with no
  sample for longer than :data:`GAP_FACTOR` times its own median interval where the base
  publisher has samples is an error naming the joint and the gap: interpolating across it
  would invent a movement.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from dmpctl.io.common import DataWarning

#: A joint's samples further apart than this many of its median intervals are a gap.
GAP_FACTOR = 5.0
OTHER_JOINTS = "the other selected joints have"


@dataclass(frozen=True)
class Group:
    """Messages with one layout: the same names in the same order.

    ``rows`` shape (k,): indices of the messages; ``values`` shape (k, n_values) with
    ``n_values >= len(names)``; ``stamps`` shape (k,) int64 ns, or None (no header stamp).
    """

    rows: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray
    stamps: np.ndarray | None


@dataclass(frozen=True)
class JointSet:
    """One publisher's joint names, its message count and rate (Hz; None: one message)."""

    names: tuple[str, ...]
    messages: int
    rate_hz: float | None

    def describe(self) -> str:
        rate = "-" if self.rate_hz is None else f"{self.rate_hz:.3g} Hz"
        return f"{', '.join(self.names)} ({self.messages} messages, {rate})"


def _rate(ns: np.ndarray) -> float | None:
    ns = np.sort(ns)
    span = (int(ns[-1]) - int(ns[0])) / 1e9 if ns.size else 0.0
    return (ns.size - 1) / span if span > 0 else None


def joint_sets(groups: list[Group], log_times: np.ndarray) -> list[JointSet]:
    """The joint sets of ``groups``, most messages first (ties: first published first).

    Rates from the header stamps when the messages have non-zero ones, else log times.
    """
    by_set: dict[frozenset, list[Group]] = {}
    for g in sorted(groups, key=lambda g: int(log_times[g.rows].min())):
        by_set.setdefault(frozenset(g.names), []).append(g)
    out = []
    for gs in by_set.values():
        rows = np.concatenate([g.rows for g in gs])
        stamps = [g.stamps for g in gs]
        if all(s is not None for s in stamps) and np.concatenate(stamps).any():
            ns = np.concatenate(stamps)
        else:
            ns = log_times[rows]
        out.append(JointSet(gs[0].names, int(rows.size), _rate(ns)))
    return sorted(out, key=lambda s: -s.messages)


def _check_group(g: Group, ctx, selected: tuple[str, ...] | None) -> None:
    i = int(g.rows[np.argmin(ctx.log_times[g.rows])])
    if g.values.shape[1] < len(g.names):
        ctx.fail(i, f"{len(g.names)} joint names but {g.values.shape[1]} positions")
    if selected is None and not g.names:
        ctx.fail(i, "no joint names")
    dup = [n for n in g.names if g.names.count(n) > 1 and (selected is None or n in selected)]
    if dup:
        ctx.fail(i, f"duplicate joint name {dup[0]!r}")


def select(groups: list[Group], joints: tuple[str, ...] | None, ctx, frame_id=None):
    """The selected joints of every message that carries any, as one Extracted.

    Rows follow the message order; a joint a message does not carry is NaN with
    ``present`` False; ``publisher`` numbers the joint set of each row.
    """
    from dmpctl.io.series import Extracted

    for g in groups:
        _check_group(g, ctx, joints)
    sets = joint_sets(groups, ctx.log_times)
    if joints is None:
        chosen = sets[0]
        joints = chosen.names
        if len(sets) > 1:
            others = "; ".join(s.describe() for s in sets[1:])
            warnings.warn(
                DataWarning(
                    f"{ctx.where}: {len(sets)} joint sets on one topic; reading "
                    f"{chosen.describe()}, not {others} (select them with joints)"
                ),
                stacklevel=7,  # the caller of read_demos
            )
        groups = [g for g in groups if frozenset(g.names) == frozenset(joints)]
    else:
        known = [n for s in sets for n in s.names]
        missing = [j for j in joints if j not in known]
        if missing:
            first = int(np.argmin(ctx.log_times))
            has = ", ".join(dict.fromkeys(known)) or "none"
            message = "message has" if len(sets) == 1 else "messages have"
            ctx.fail(first, f"no joint {', '.join(map(repr, missing))} ({message}: {has})")
        groups = [g for g in groups if set(g.names) & set(joints)]
    key = {frozenset(s.names): k for k, s in enumerate(sets)}
    if len(groups) == 1:
        return _one_group(groups[0], joints, key, frame_id)
    rows = np.sort(np.concatenate([g.rows for g in groups]))
    where_row = np.empty(int(rows.max()) + 1, dtype=np.intp)
    where_row[rows] = np.arange(rows.size)
    y = np.full((rows.size, len(joints)), np.nan)
    publisher = np.empty(rows.size, dtype=np.intp)
    stamps = np.zeros(rows.size, dtype=np.int64)
    has_stamps = all(g.stamps is not None for g in groups)
    for g in groups:
        at = where_row[g.rows]
        col = {n: k for k, n in reversed(list(enumerate(g.names)))}
        for j, name in enumerate(joints):
            if name in col:
                y[at, j] = g.values[:, col[name]]
        publisher[at] = key[frozenset(g.names)]
        if has_stamps:
            stamps[at] = g.stamps
    present = np.zeros(y.shape, dtype=bool)
    for g in groups:
        present[np.ix_(where_row[g.rows], [j for j, n in enumerate(joints) if n in g.names])] = 1
    st = stamps if has_stamps else None
    return Extracted(st, y, joints, rows, present, publisher, frame_id)


def _one_group(g: Group, joints: tuple[str, ...], key: dict, frame_id):
    """:func:`select`'s Extracted when one joint set carries every selected joint (the
    usual recording): its columns, with no row to merge."""
    from dmpctl.io.series import Extracted

    col = {n: k for k, n in reversed(list(enumerate(g.names)))}
    cols = [col[n] for n in joints]
    rows, values, stamps = g.rows, g.values, g.stamps
    if rows.size > 1 and not (rows[1:] > rows[:-1]).all():  # in message order
        order = np.argsort(rows, kind="stable")
        rows, values = rows[order], values[order]
        stamps = None if stamps is None else stamps[order]
    if cols == list(range(values.shape[1])):
        y = np.asarray(values, dtype=float)
    else:
        y = np.asarray(values[:, cols], dtype=float)
    present = np.ones(y.shape, dtype=bool)
    publisher = np.full(rows.size, key[frozenset(g.names)], dtype=np.intp)
    stamps = None if stamps is None else np.asarray(stamps, dtype=np.int64)
    return Extracted(stamps, y, joints, rows, present, publisher, frame_id)


def merge(where: str, ns: np.ndarray, ex, request) -> tuple[np.ndarray, np.ndarray]:
    """Every selected joint on one time base (see the module docstring).

    Parameters
    ----------
    ns : array of int64, shape (n_rows,)
        The time of each row of ``ex`` (header stamps or log times).
    ex : Extracted
        From :func:`select`; ``present`` is not all True.

    Returns
    -------
    ns : array of int64, shape (n_steps,)
    y : array, shape (n_steps, n_joints)
    """
    from dmpctl.errors import DataError
    from dmpctl.io.series import check_cover

    t0 = int(ns.min())
    series = [_series(where, ns, ex, j, request.dedupe) for j in range(len(ex.names))]
    pubs = np.unique(ex.publisher[ex.present.any(axis=1)])
    base = min(
        (np.unique(ns[ex.publisher == p]) for p in pubs),
        key=lambda s: np.median(np.diff(s)) if s.size > 1 else np.inf,
    )
    cuts = np.flatnonzero(np.diff(base) > request.split_gap * 1e9) + 1
    out_ns, out_y = [], []
    for seg in np.split(base, cuts):
        lo, hi = int(seg[0]), int(seg[-1])
        cols = []
        for name, (t, v, thr) in zip(ex.names, series, strict=True):
            inside = (t >= lo - thr) & (t <= hi + thr)
            check_cover(where, f"joint {name!r}", t[inside], seg, thr, t0, OTHER_JOINTS)
            cols.append((t[inside], v[inside]))
        lo = max(lo, max(int(t[0]) for t, _ in cols))
        hi = min(hi, min(int(t[-1]) for t, _ in cols))
        if request.dt is None:
            grid = seg[(seg >= lo) & (seg <= hi)]
        else:
            step = round(request.dt * 1e9)
            grid = lo + step * np.arange((hi - lo) // step + 1, dtype=np.int64)
        if grid.size == 0:
            raise DataError(f"{where}: the selected joints are never published at the same time")
        rel = (grid - t0).astype(float)
        out_y.append(np.column_stack([np.interp(rel, (t - t0).astype(float), v) for t, v in cols]))
        out_ns.append(grid)
    return np.concatenate(out_ns), np.concatenate(out_y)


def _series(where: str, ns: np.ndarray, ex, j: int, dedupe: bool):
    """(times, values, gap threshold in ns) of joint ``j``, sorted, repeated times checked."""
    from dmpctl.io.series import sort_unique

    have = ex.present[:, j]
    name = f"{where} (joint {ex.names[j]!r})"
    t, v, _ = sort_unique(name, ns[have], ex.y[have, j], "its", dedupe)
    med = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return t, v, GAP_FACTOR * med
