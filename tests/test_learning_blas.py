"""A fit's bits do not depend on how many threads BLAS has (serial vs Dask workers)."""

import numpy as np
from threadpoolctl import threadpool_limits

from dmpctl.core.demo import Demo
from dmpctl.learning import LearnOptions, fit, fit_quality


def _reach(n: int = 2000, d: int = 7) -> Demo:
    """A 7-D reach large enough that a threaded BLAS splits the fit's products."""
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 4.0, n)
    u = t / 4.0
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    x0, g, amp = rng.uniform(-1, 1, d), rng.uniform(-1, 1, d), rng.uniform(0.02, 0.2, d)
    y = (
        x0
        + (g - x0) * mj[:, None]
        + amp * np.sin(3 * np.pi * mj[:, None]) * np.sin(np.pi * u)[:, None]
    )
    return Demo(t, y, tuple(f"j{k}" for k in range(d)))


def test_the_fit_is_the_same_on_one_blas_thread_and_on_four():
    demo = _reach()
    results = []
    for threads in (1, 4):
        with threadpool_limits(threads, "blas"):
            prim = fit([demo], LearnOptions())
            results.append((prim, fit_quality(prim, [demo])))
    (a, qa), (b, qb) = results
    assert np.array_equal(a.weights, b.weights)
    assert a.to_mapping().keys() == b.to_mapping().keys()
    for key, value in a.to_mapping().items():
        other = b.to_mapping()[key]
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, other), key
    assert qa == qb
