"""Deterministic smooth demonstrations for the core tests."""

from __future__ import annotations

import numpy as np

from dmpctl.core.demo import Demo


def min_jerk(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def smooth_demo(n_dims: int = 2, n_steps: int = 1000, duration: float = 2.0, seed: int = 0) -> Demo:
    """A reaching movement with a wiggle on top, starting and ending at rest."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, duration, n_steps)
    u = t / duration
    amp = rng.uniform(0.3, 1.0, n_dims) * rng.choice([-1, 1], n_dims)
    wig = rng.uniform(0.05, 0.3, n_dims)
    freq = rng.integers(1, 4, n_dims)
    y = amp * min_jerk(u)[:, None] + wig * (
        np.sin(np.pi * freq * u[:, None]) * min_jerk(u)[:, None] * (1 - min_jerk(u)[:, None]) * 4
    )
    y = y + rng.uniform(-1, 1, n_dims)
    return Demo(t, y, names=tuple(f"q{i}" for i in range(n_dims)), source="synthetic")
