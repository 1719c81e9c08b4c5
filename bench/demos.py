"""Deterministic benchmark demonstrations: 2-D handwriting strokes and 7-D reaching movements.

Every demo has 1000 samples on a uniform grid starting at t = 0, a duration between 1 and 3 s,
and is smooth (C^2 or better), at rest at both ends (zero velocity and acceleration). Shapes,
sizes, durations and timing are drawn from ``np.random.default_rng(seed)``, so the same seed
gives bit-identical demos on every machine.

Two demos have a dimension whose start and goal coincide, the case where the classic
``(g - x0)`` scaling of the forcing term breaks down:

* ``loop-l`` (2-D): a looped "l" whose x ends about 1e-4 of the extent from its start;
* ``reach-return-j3`` (7-D): joint 3 swings out and returns exactly to its start.

Usage::

    from demos import make_demos
    for demo in make_demos():
        demo.name, demo.group, demo.t, demo.y   # t (n,), y (n, d)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

N_SAMPLES = 1000
SEED = 20240607


@dataclass(frozen=True)
class BenchDemo:
    """One benchmark demo.

    Attributes
    ----------
    name : str
        Short identifier, unique within the set.
    group : str
        ``"2-D"`` (handwriting, metres) or ``"7-D"`` (joint space, radians).
    t : array, shape (n,)
        Time in seconds, uniform, from 0.
    y : array, shape (n, d)
        Positions.
    note : str
        What is special about the demo.
    """

    name: str
    group: str
    t: np.ndarray
    y: np.ndarray
    note: str = ""

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def extent(self) -> float:
        """Diagonal of the bounding box: the norm of the per-dimension ranges."""
        return float(np.linalg.norm(np.ptp(self.y, axis=0)))

    @property
    def ranges(self) -> np.ndarray:
        """Per-dimension range max - min, shape (d,)."""
        return np.ptp(self.y, axis=0)


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 10 tau^3 - 15 tau^4 + 6 tau^5: 0 -> 1, at rest at both ends."""
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def _warp(tau: np.ndarray, eps: float, phase: float) -> np.ndarray:
    """Monotone time warp of [0, 1] onto itself (|eps| < 1): varies the speed profile."""
    return tau + eps * (np.sin(2.0 * np.pi * tau + phase) - np.sin(phase)) / (2.0 * np.pi)


def _bump(tau: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """64 tau^3 (1 - tau)^3 P(tau): zero value, velocity and acceleration at both ends."""
    return 64.0 * tau**3 * (1.0 - tau) ** 3 * np.polyval(coeffs, tau)


# --- 2-D handwriting strokes: paths p(u), u in [0, 1], unit size ------------------------------


def _spline(points: list[tuple[float, float]], rng: np.random.Generator, u: np.ndarray):
    """C^2 cubic spline through jittered via points, parametrized by chord length."""
    from scipy.interpolate import CubicSpline

    pts = np.asarray(points, dtype=float)
    pts[1:-1] += rng.normal(0.0, 0.03, size=pts[1:-1].shape)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return CubicSpline(chord / chord[-1], pts, axis=0)(u)


def _stroke_s(u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    a = rng.uniform(0.8, 1.2)
    return np.column_stack([0.5 * a * np.sin(2.0 * np.pi * u), 1.0 - u])


def _stroke_loop_l(u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    # Up, a loop over to the left, and down again to (almost) the starting x: the end points
    # are not jittered, so x(1) - x(0) = 1e-4 (the stroke is about 1 unit across).
    pts = [(0.0, 0.0), (0.3, 0.35), (0.35, 0.8), (0.1, 1.05), (-0.1, 0.8), (-0.05, 0.3)]
    pts += [(0.0, -0.2), (0.1, -0.45), (1e-4, -0.6)]
    return _spline(pts, rng, u)


def _stroke_wave_m(u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h = rng.uniform(0.4, 0.6)
    return np.column_stack([1.5 * u, h * np.sin(3.0 * np.pi * u) ** 2])


def _stroke_spiral(u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    turns = rng.uniform(1.3, 1.7)
    r = 0.1 + 0.4 * u
    ang = 2.0 * np.pi * turns * u
    return np.column_stack([r * np.cos(ang) - 0.1, r * np.sin(ang)])


def _stroke_two(u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    # A "2": an arc over the top, a diagonal down to the left, a flat base to the right.
    pts = [(-0.35, 0.7), (-0.2, 0.95), (0.1, 1.0), (0.33, 0.8), (0.25, 0.5), (0.0, 0.25)]
    pts += [(-0.3, 0.0), (0.0, -0.02), (0.4, 0.0)]
    return _spline(pts, rng, u)


def _stroke_a(u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    # An "a": a counter-clockwise bowl, back up, and a down-stroke with a small tail.
    pts = [(0.3, 0.45), (0.0, 0.55), (-0.3, 0.3), (-0.2, 0.0), (0.15, 0.05), (0.3, 0.35)]
    pts += [(0.32, 0.55), (0.32, 0.15), (0.45, -0.05)]
    return _spline(pts, rng, u)


STROKES: dict[str, Callable[[np.ndarray, np.random.Generator], np.ndarray]] = {
    "stroke-s": _stroke_s,
    "loop-l": _stroke_loop_l,
    "wave-m": _stroke_wave_m,
    "spiral": _stroke_spiral,
    "digit-2": _stroke_two,
    "letter-a": _stroke_a,
}


def _handwriting(name: str, rng: np.random.Generator) -> BenchDemo:
    duration = rng.uniform(1.0, 3.0)
    t = np.linspace(0.0, duration, N_SAMPLES)
    tau = t / duration
    u = min_jerk(_warp(tau, rng.uniform(-0.4, 0.4), rng.uniform(0.0, 2.0 * np.pi)))
    p = STROKES[name](u, rng)
    # Pen size 2-8 cm, a slant, and an offset on the page, in metres.
    size = rng.uniform(0.02, 0.08)
    ang = rng.uniform(-0.3, 0.3)
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    offset = rng.uniform(-0.1, 0.1, size=2)
    if name == "loop-l":
        rot = np.eye(2)  # no slant: keep the coinciding x axis aligned with the page
    y = size * p @ rot.T + offset
    note = "x start and goal about 1e-4 of the extent apart" if name == "loop-l" else ""
    return BenchDemo(name=name, group="2-D", t=t, y=y, note=note)


# --- 7-D joint-space reaching --------------------------------------------------------------

JOINT_LIMITS = np.array([2.9, 1.76, 2.9, 3.07, 2.9, 3.75, 2.9])  # |q| bound, Panda-like, rad


def _reach(name: str, rng: np.random.Generator, *, return_joint: int | None) -> BenchDemo:
    duration = rng.uniform(1.0, 3.0)
    t = np.linspace(0.0, duration, N_SAMPLES)
    tau = _warp(t / duration, rng.uniform(-0.3, 0.3), rng.uniform(0.0, 2.0 * np.pi))
    q0 = rng.uniform(-0.5, 0.5, size=7) * JOINT_LIMITS
    dq = rng.uniform(-0.6, 0.6, size=7)
    dq += np.sign(dq) * 0.1  # every joint moves at least 0.1 rad net
    if return_joint is not None:
        dq[return_joint] = 0.0
    q1 = q0 + dq
    y = q0 + np.outer(min_jerk(tau), q1 - q0)
    # Via-point-like detours: a different cubic P per joint, amplitude up to 0.4 rad.
    for j in range(7):
        coeffs = rng.normal(0.0, 1.0, size=4) * np.array([0.6, 0.6, 0.4, 0.25])
        y[:, j] += _bump(tau, coeffs)
    if return_joint is not None:
        y[:, return_joint] += _bump(tau, np.array([0.0, 0.0, 0.0, 0.8]))
    note = f"joint {return_joint} returns exactly to its start" if return_joint is not None else ""
    return BenchDemo(name=name, group="7-D", t=t, y=y, note=note)


REACHES: tuple[tuple[str, int | None], ...] = (
    ("reach-a", None),
    ("reach-b", None),
    ("reach-return-j3", 3),
    ("reach-c", None),
    ("reach-d", None),
    ("reach-e", None),
)


def make_demos(seed: int = SEED) -> list[BenchDemo]:
    """All benchmark demos, 2-D first; deterministic for a given seed."""
    rng = np.random.default_rng(seed)
    demos = [_handwriting(name, rng) for name in STROKES]
    demos += [_reach(name, rng, return_joint=j) for name, j in REACHES]
    return demos


if __name__ == "__main__":
    for d in make_demos():
        print(
            f"{d.name:16s} {d.group} T={d.duration:.3f}s extent={d.extent:.4f} "
            f"start-goal={np.round(d.y[-1] - d.y[0], 5)} {d.note}"
        )
