"""Exact column reductions, and the fit's reused scratch array: the same weights however
fits interleave (one after another, in threads, demonstrations of other lengths between)."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from dmpctl.core.columns import column_any, column_max_abs
from dmpctl.core.demo import Demo
from dmpctl.core.discrete.fit import learn
from dmpctl.core.discrete.gated_fit import SCRATCH_LIMIT, scratch


@pytest.mark.parametrize("layout", ["C", "F", "strided"])
def test_column_reductions_equal_numpys(layout):
    rng = np.random.default_rng(3)
    x = rng.standard_normal((501, 7))
    x[:, 2] = 0.0
    x[17, 4] = np.nan
    x[3, 5] = -0.0
    a = {"C": x, "F": np.asfortranarray(x), "strided": x[::2]}[layout]
    np.testing.assert_array_equal(column_max_abs(a), np.abs(a).max(axis=0))
    np.testing.assert_array_equal(column_any(a), np.any(a != 0, axis=0))
    before = a.copy()
    column_max_abs(a)
    np.testing.assert_array_equal(a, before)  # the input is not touched


def _demo(n: int, seed: int) -> Demo:
    t = np.linspace(0.0, 1.0 + 0.1 * seed, n)
    u = t / t[-1]
    s = u * u * u * (10 - 15 * u + 6 * u * u)  # at rest at both ends
    y = np.stack([np.sin(k + seed) + (k + 1) * s for k in range(4)], axis=1)
    return Demo(t, y)


def test_weights_do_not_depend_on_what_ran_before_or_beside():
    demos = [_demo(n, k) for k, n in enumerate((1000, 300, 1000, 2000))]
    alone = [learn(d, 30).weights for d in demos]
    again = [learn(d, 30).weights for d in reversed(demos)][::-1]
    with ThreadPoolExecutor(4) as pool:
        threaded = list(pool.map(lambda d: learn(d, 30).weights, demos * 3))
    for k, w in enumerate(alone):
        np.testing.assert_array_equal(again[k], w)
        for j in range(3):
            np.testing.assert_array_equal(threaded[k + j * len(demos)], w)


def test_scratch_is_reused_up_to_its_limit():
    a = scratch((100, 50))
    assert scratch((10, 50)).base is a.base  # the same memory, in this thread
    big = scratch((SCRATCH_LIMIT // 10 + 1, 10))
    assert big.base is None or big.base is not a.base
    with ThreadPoolExecutor(1) as pool:
        other = pool.submit(scratch, (100, 50)).result()
    assert other.base is not a.base
