"""Deterministic demonstrations of one movement at several goals, whose shape changes with the goal.

Three sets (each 8 demonstrations, 100 Hz, at rest at both ends, 1 mm jitter on the
via points as a person's repetitions have):

* ``shelf``: the sample data's reaches onto shelves at 8 heights
  (``sample_data/generate.py:shelf_reach``): the higher the shelf, the higher the
  arc over its front edge, the earlier the rise and the longer the reach. Query:
  the goal's height ``z``.
* ``pour``: carrying a bottle to a cup at 8 positions on the table (x, y, z of the
  hand): the farther the cup, the higher the arc (over the other things on the
  table) and the later it peaks; the hand approaches the cup from the side away
  from the person, swinging out laterally by an amount that grows with the cup's
  ``y``. Query: the goal's ``x, y``.
* ``stroke``: a LASA-like "S" handwriting stroke, scaled (0.7 to 1.3) and rotated
  (-60 to 60 degrees) together, so that its goal moves on an arc: a DMP moved to a
  new goal keeps its frame and does not rotate its shape. Query: the goal ``x, y``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sample_data"))
sys.dont_write_bytecode = True  # no __pycache__ in sample_data/
import generate  # noqa: E402  (the sample data's generator: the shelf reaches)

RATE = 100
SEED = 20261218


@dataclass(frozen=True)
class DemoSet:
    """One movement at several goals: ``t[i]`` (n_i,), ``y[i]`` (n_i, d), query dims by name."""

    name: str
    names: tuple[str, ...]
    query: tuple[str, ...]
    t: list[np.ndarray]
    y: list[np.ndarray]


def timed(via, s_via, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """A clamped cubic spline through ``via`` at ``s_via``, timed by minimum jerk."""
    path = CubicSpline(s_via, via, axis=0, bc_type="clamped")
    n = round(duration * RATE)
    t = np.arange(n + 1) / RATE
    return t, path(generate.minjerk(t / duration))


def shelf_set() -> DemoSet:
    rng = generate.rng_for(7)  # the very demonstrations of sample_data/shelf/
    runs = [generate.shelf_reach(h, rng) for h in generate.SHELF_HEIGHTS]
    return DemoSet("shelf", ("x", "y", "z"), ("z",), [t for t, _ in runs], [y for _, y in runs])


def pour(cx: float, cy: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    start = np.array([0.30, -0.25, 0.12])
    goal = np.array([cx - 0.05, cy, 0.22])
    dist = float(np.linalg.norm(goal[:2] - start[:2]))
    r = (dist - 0.3) / 0.5  # about 0 (near cup) to 1 (far cup)
    top = 0.26 + 0.14 * r
    side = 0.04 + 0.10 * (cy + 0.05) / 0.35
    mid = start + (goal - start) * (0.45 + 0.15 * r)
    via = np.array(
        [
            start,
            [start[0] + 0.04, start[1] + 0.02, 0.12 + 0.7 * (top - 0.12)],
            [mid[0], mid[1] + side, top],
            [goal[0] - 0.03, goal[1] + 0.3 * side, goal[2] + 0.04],
            goal,
        ]
    )
    via[1:4] += rng.normal(0, 0.001, (3, 3))
    s_via = [0.0, 0.2, 0.5 + 0.1 * r, 0.85, 1.0]
    return timed(via, s_via, round(1.8 + 0.8 * r + rng.normal(0, 0.02), 2))


def pour_set() -> DemoSet:
    rng = np.random.default_rng([SEED, 1])
    cups = [(x, y) for y in (0.0, 0.25) for x in (0.45, 0.55, 0.65, 0.75)]
    runs = [pour(x, y, rng) for x, y in cups]
    return DemoSet("pour", ("x", "y", "z"), ("x", "y"), [t for t, _ in runs], [y for _, y in runs])


def stroke_set() -> DemoSet:
    rng = np.random.default_rng([SEED, 2])
    base = np.asarray(generate.STROKES["s"], dtype=float) / 100.0
    base = base - base[0]
    u = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(base, axis=0), axis=1))])
    ts, ys = [], []
    for k in range(8):
        f = k / 7
        ang = np.deg2rad(-60 + 120 * f)
        scale = 0.7 + 0.6 * f
        rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
        via = base @ rot.T * scale
        via[1:-1] += rng.normal(0, 0.001, via[1:-1].shape)
        t, y = timed(via, u / u[-1], round(1.2 + 0.4 * scale + rng.normal(0, 0.02), 2))
        ts.append(t)
        ys.append(y)
    return DemoSet("stroke", ("x", "y"), ("x", "y"), ts, ys)


def all_sets() -> list[DemoSet]:
    return [shelf_set(), pour_set(), stroke_set()]
