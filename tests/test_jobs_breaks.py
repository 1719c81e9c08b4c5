"""Naming the limits a path breaks: joint, limit, bound, value and time."""

from __future__ import annotations

import math

import numpy as np

from dmpctl.core.batch import Limits
from dmpctl.jobs.breaks import broken_limits, describe


def test_a_path_over_its_upper_limit_and_its_velocity_limit():
    t = np.linspace(0, math.pi, 1001)
    x = np.stack([np.sin(t), 0.1 * t], axis=1)
    v = np.stack([np.cos(t), np.full_like(t, 0.1)], axis=1)
    a = np.stack([-np.sin(t), np.zeros_like(t)], axis=1)
    limits = Limits(
        max_vel=np.array([0.5, 1.0]),
        max_acc=np.array([np.inf, np.inf]),
        lower=np.array([-1.0, -1.0]),
        upper=np.array([0.9, 1.0]),
    )
    breaks = broken_limits(("j1", "j2"), limits, t, x, v, a)
    assert [(b["dimension"], b["limit"], b["bound"]) for b in breaks] == [
        ("j1", "upper", 0.9),
        ("j1", "velocity", 0.5),
    ]
    up, vel = breaks
    # the values bound the continuous extremes (1.0) from above, by h^2 / 4 max |x''| here
    assert 1.0 <= up["value"] < 1.0 + 3e-6 and abs(up["t"] - math.pi / 2) < 2e-3
    assert 1.0 <= vel["value"] < 1.0 + 3e-6 and vel["t"] in (0.0, t[-1])
    assert describe(breaks) == "j1 upper position limit 0.9: 1 at t = 1.571 s, and 1 more"
    held = limits.held(np.array([[1.0, 0.1]]), np.array([[0.0, 0.0]]))
    assert held.tolist() == [False]
    inside = limits.positions_held(
        np.array([[-0.5, 0.0], [-0.5, 0.0]]), np.array([[0.9, 0.3], [0.95, 0.3]])
    )
    assert inside.tolist() == [True, False]  # 0.9 is on the limit, 0.95 past it
