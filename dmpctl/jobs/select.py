"""``select``: the library's primitives ranked by how well they fit a new start and goal.

A kind scores itself (:attr:`dmpctl.core.primitive.Kind.fit_score`: a
parameterized primitive by its regression's predicted standard deviation at the
query); the others by :func:`distance_score`. Scores are unitless, 0 for the
demonstrated movement, and ranked ascending. A primitive whose dimensions the
goal does not name (or, given as plain values, whose count differs) is not a
candidate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dmpctl.errors import DataError, UsageError
from dmpctl.tasks.model import GoalSpec


@dataclass(frozen=True)
class Candidate:
    """One ranked primitive: its ``score`` and what the score was made of (``info``)."""

    name: str
    kind: str
    score: float
    goal: dict[str, float]
    tags: tuple[str, ...] = ()
    info: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "score": self.score,
            "goal": self.goal,
            "tags": list(self.tags),
            **self.info,
        }


def distance_score(prim, start: np.ndarray | None, goal: np.ndarray) -> dict:
    """``score = sqrt(|g - g_demo|^2 + |x0 - x0_demo|^2) / max |g_demo - x0_demo|``.

    The distances are Euclidean over the point coordinates; the denominator is
    the demonstrated movement's extent (its largest start-to-goal distance in one
    dimension; a movement that returns to its start: 1).
    """
    n = len(prim.point_names)
    g_demo = np.asarray(prim.goal, dtype=float)[:n]
    x_demo = np.asarray(prim.x0, dtype=float)[:n]
    d_goal = float(np.linalg.norm(goal - g_demo))
    d_start = 0.0 if start is None else float(np.linalg.norm(start - x_demo))
    extent = float(np.abs(g_demo - x_demo).max())
    score = float(np.hypot(d_goal, d_start)) / (extent if extent > 1e-12 else 1.0)
    out = {"score": score, "goal_distance": d_goal}
    return out if start is None else {**out, "start_distance": d_start}


def _point(spec: GoalSpec | None, prim, base) -> np.ndarray | None:
    """``spec`` as a point of ``prim`` (missing dimensions: ``base``), or None when unfit."""
    if spec is None:
        return None
    v = spec.vector(prim.point_names)
    return np.where(np.isnan(v), np.asarray(base, dtype=float)[: v.size], v)


def score(prim, goal: GoalSpec, start: GoalSpec | None = None) -> dict | None:
    """The kind's score of ``prim`` for ``goal`` (and ``start``), or None if they do not fit."""
    from dmpctl import kinds

    try:
        g = _point(goal, prim, prim.goal)
        s = _point(start, prim, prim.x0)
    except DataError:  # other dimensions: not a candidate
        return None
    own = kinds.kind_of(prim).fit_score
    out = (own or distance_score)(prim, s, g)
    out["goal"] = dict(zip(prim.point_names, g.tolist(), strict=True))
    return out


def rank(lib, goal: GoalSpec, *, start: GoalSpec | None = None, tag: str | None = None):
    """The candidates of ``lib`` (only those tagged ``tag``), best first.

    Raises UsageError when no primitive (with the tag) takes the goal's dimensions.
    """
    from dmpctl.catalog import primitive_from_record

    if goal.mode != "absolute":
        raise UsageError("selecting a primitive needs a goal")
    rows = lib.summaries(namespace="primitives")
    if tag is not None:
        rows = [r for r in rows if tag in (r.get("tags") or [])]
    out = []
    for row in rows:
        name = row["name"]
        prim = primitive_from_record(lib.get(name), where=f"{lib.path}: {name}")
        got = score(prim, goal, start)
        if got is None:
            continue
        s, g = got.pop("score"), got.pop("goal")
        out.append(Candidate(name, prim.kind, s, g, tuple(row.get("tags") or ()), got))
    if not out:
        what = f" tagged {tag!r}" if tag is not None else ""
        raise UsageError(f"no primitive{what} in {lib.path} takes this goal's dimensions")
    return sorted(out, key=lambda c: (c.score, c.name))
