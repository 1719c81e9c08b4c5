"""Preprocessing: resampling, rest trimming, smoothing, quaternion signs, repeated times."""

from __future__ import annotations

import re

import numpy as np
import pytest

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, UsageError
from dmpctl.io.common import POSE_NAMES
from dmpctl.io.preprocess import (
    drop_repeated_times,
    make_quaternions_continuous,
    prepare,
    quaternion_continuity,
    resample_uniform,
    smooth,
    trim_rest,
)


def exact(message: str) -> str:
    return "^" + re.escape(message) + "$"


def minjerk(s):
    s = np.clip(s, 0, 1)
    return s**3 * (10 - 15 * s + 6 * s**2)


def jittered(n=200, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01 + np.concatenate([[0], rng.uniform(-0.003, 0.003, n - 2), [0]])
    y = np.column_stack([np.sin(2 * t), np.cos(3 * t)])
    return Demo(t, y, ("a", "b"), source="jit.csv")


def test_resample_default_dt_is_median_and_ends_are_kept():
    d = jittered()
    r = resample_uniform(d)
    med = np.median(np.diff(d.t))
    n = round(1.99 / med) + 1
    assert r.n_steps == n
    assert r.t[0] == d.t[0] and r.t[-1] == d.t[-1]
    np.testing.assert_allclose(np.diff(r.t), 1.99 / (n - 1), rtol=1e-9)
    truth = np.column_stack([np.sin(2 * r.t), np.cos(3 * r.t)])
    np.testing.assert_allclose(r.y, truth, atol=1e-6)  # cubic: accurate on smooth data
    assert r.meta["preprocess"] == [f"resample_uniform(dt={1.99 / (n - 1):.9g}, cubic)"]


def test_resample_explicit_dt_and_linear():
    d = jittered()
    r = resample_uniform(d, dt=0.005, kind="linear")
    assert r.n_steps == 399
    np.testing.assert_allclose(r.y[:, 0], np.interp(r.t, d.t, d.y[:, 0]))
    with pytest.raises(DataError, match=exact("jit.csv: dt must be positive, got -1.0")):
        resample_uniform(d, dt=-1)
    with pytest.raises(
        DataError,
        match=exact("jit.csv: dt = 1.0 s leaves 3 samples over 1.99 s; at least 5 are needed"),
    ):
        resample_uniform(d, dt=1.0)
    with pytest.raises(UsageError, match="interpolation must be 'cubic' or 'linear'"):
        resample_uniform(d, kind="quadratic")


def test_resample_uniform_input_is_returned_as_is():
    t = np.arange(10) * 0.1
    d = Demo(t, t**2)
    assert resample_uniform(d) is d


def _rest_move_rest():
    t = np.arange(301) * 0.01  # 1 s rest, 1 s move, 1 s rest
    y = np.column_stack([minjerk(t - 1.0), 2 * minjerk(t - 1.0)])
    return Demo(t, y, ("x", "y"), source="r.csv")


def test_trim_rest():
    d = _rest_move_rest()
    r = trim_rest(d)
    speed = np.linalg.norm(np.gradient(d.y, d.t, axis=0), axis=1)
    moving = np.flatnonzero(speed >= 0.02 * speed.max())
    assert r.t[0] == d.t[moving[0] - 1] and r.t[-1] == d.t[moving[-1] + 1]
    assert 1.0 < r.t[0] + 0.1 and r.t[-1] < 2.1
    assert r.meta["preprocess"][0].startswith("trim_rest(fraction=0.02, kept samples ")
    assert trim_rest(r, 0.02).n_steps == r.n_steps  # nothing more to cut


def test_trim_rest_errors():
    flat = Demo(np.arange(10.0), np.ones(10), source="f.csv")
    with pytest.raises(
        DataError, match=exact("f.csv: cannot trim rest: the demonstration does not move")
    ):
        trim_rest(flat)
    step = np.repeat([0.0, 1.0], 10)
    with pytest.raises(
        DataError, match=exact("s.csv: trimming rest leaves 4 samples; at least 5 are needed")
    ):
        trim_rest(Demo(np.arange(20.0), step, source="s.csv"))
    with pytest.raises(UsageError, match="trim fraction must be below 1"):
        trim_rest(_rest_move_rest(), 1.5)


def test_smooth_reduces_noise_and_keeps_signal():
    t = np.arange(501) * 0.01
    clean = np.column_stack([minjerk(t / 5), np.sin(t)])
    rng = np.random.default_rng(1)
    d = Demo(t, clean + rng.normal(0, 0.002, clean.shape))
    s = smooth(d)
    assert s.meta["preprocess"] == ["smooth(window=11, order=3)"]
    err_before = np.abs(d.y - clean).std()
    err_after = np.abs(s.y - clean).std()
    assert err_after < 0.5 * err_before
    s2 = smooth(d, window=31)
    assert np.abs(s2.y - clean).max() < 0.004


def test_smooth_errors():
    with pytest.raises(
        DataError, match=exact("jit.csv: smoothing needs uniform samples; resample first")
    ):
        smooth(jittered())
    d = Demo(np.arange(20.0), np.arange(20.0))
    with pytest.raises(UsageError, match="smoothing window must be odd"):
        smooth(d, window=10)
    with pytest.raises(UsageError, match="smoothing window must be odd"):
        smooth(d, window=3)


def _pose_with_flip(n=50):
    t = np.arange(n) * 0.02
    th = np.linspace(0, np.deg2rad(300), n)
    q = np.column_stack([np.cos(th / 2), 0 * th, 0 * th, np.sin(th / 2)])
    q[q[:, 0] < 0] *= -1  # a recorder keeping w >= 0
    y = np.column_stack([t, 0 * t, 0 * t, q])
    return Demo(t, y, POSE_NAMES, source="p.mcap"), th


def test_make_quaternions_continuous():
    d, _ = _pose_with_flip()
    q = d.y[:, 3:]
    assert (np.einsum("ij,ij->i", q[1:], q[:-1]) < 0).sum() == 1
    fixed = make_quaternions_continuous(q)
    assert (np.einsum("ij,ij->i", fixed[1:], fixed[:-1]) > 0).all()
    np.testing.assert_array_equal(fixed[0], q[0])
    np.testing.assert_array_equal(np.abs(fixed), np.abs(q))
    with pytest.raises(
        DataError, match=re.escape("quaternions must have shape (n, 4), got (5, 3)")
    ):
        make_quaternions_continuous(np.ones((5, 3)))
    # several flips in a row
    many = np.tile([1.0, 0, 0, 0], (6, 1)) * np.array([1, -1, -1, 1, -1, 1])[:, None]
    np.testing.assert_array_equal(
        make_quaternions_continuous(many), np.tile([1.0, 0, 0, 0], (6, 1))
    )


def test_quaternion_continuity_on_demo_and_resampling_through_a_flip():
    d, th = _pose_with_flip()
    c = quaternion_continuity(d)
    assert c.meta["preprocess"] == ["quaternion_continuity(sign changes=1)"]
    assert quaternion_continuity(c) is c
    r = resample_uniform(d, dt=0.005)  # interpolating across the flip would pass near zero
    q = r.y[:, 3:]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-12)
    assert (np.einsum("ij,ij->i", q[1:], q[:-1]) > 0).all()
    truth = np.interp(r.t, d.t, th)
    np.testing.assert_allclose(np.abs(q[:, 0]), np.abs(np.cos(truth / 2)), atol=1e-5)


def test_drop_repeated_times():
    t, y, dropped = drop_repeated_times([0, 1, 1, 2, 2, 2, 3], np.arange(7.0)[:, None])
    np.testing.assert_array_equal(t, [0, 1, 2, 3])
    np.testing.assert_array_equal(y[:, 0], [0, 1, 3, 6])
    assert dropped == 3


def test_prepare_chains_the_steps():
    t = np.arange(301) * 0.01 + np.r_[0, np.full(299, 0.002), 0]
    y = np.column_stack([minjerk(t - 1.0), minjerk(t - 1.0)])
    d = Demo(t, y, ("x", "y"))
    p = prepare(d, trim=True, smoothing=True)
    steps = [s.split("(")[0] for s in p.meta["preprocess"]]
    assert steps == ["resample_uniform", "smooth", "trim_rest"]
    assert p.n_steps < 150
