import numpy as np
import pytest
from core_demos import smooth_demo

import dmpctl
from dmpctl.core.batch import PEAK_RTOL, Limits
from dmpctl.errors import DataError, UsageError
from dmpctl.jobs.generalize import Sweep, summarize


def summarize_batch(
    dmp, *, starts=None, goals=None, durations=None, limits=None, fit_limits=False, chunk=64
):
    """The one summarizer (jobs.generalize.summarize) with this module's arguments."""
    goals = dmp.goal[None] if goals is None else np.atleast_2d(goals)
    if starts is not None:
        starts = np.atleast_2d(starts)
    if durations is not None:
        durations = np.broadcast_to(np.asarray(durations, dtype=float), goals.shape[:1])
    sweep = Sweep(
        starts=starts,
        goals=goals,
        durations=durations,
        limits=limits or Limits.from_values(dmp.n_dims),
        fit_limits=fit_limits,
        chunk=chunk,
    )
    return summarize(dmp, sweep)


@pytest.fixture(scope="module")
def dmp():
    return dmpctl.learn(smooth_demo(3, seed=2), 30)


def test_summary_matches_full_rollouts(dmp):
    rng = np.random.default_rng(0)
    goals = dmp.goal + rng.normal(0, 0.3, (150, 3))
    starts = dmp.x0 + rng.normal(0, 0.1, (150, 3))
    s = summarize_batch(dmp, starts=starts, goals=goals, durations=1.5, chunk=64)
    b = dmpctl.rollout_batch(dmp, x0=starts, goals=goals, duration=1.5)
    # Peaks bound the continuous trajectory: at least the sampled maximum, barely more.
    for got, arr in ((s.peak_vel, b.v), (s.peak_acc, b.a)):
        sampled = np.abs(arr).max(axis=1)
        assert (got >= sampled).all()
        np.testing.assert_allclose(got, sampled, rtol=1e-2)
    for i in (15, 16):  # at least the peak of a 1e-5 s grid, and within PEAK_RTOL of it
        dense = dmpctl.rollout(dmp, x0=starts[i], goal=goals[i], duration=1.5, dt=1e-5)
        for got, arr in ((s.peak_vel[i], dense.v), (s.peak_acc[i], dense.a)):
            true = np.abs(arr).max(axis=0)
            assert (got >= true).all() and (got <= true * (1 + PEAK_RTOL)).all()
    np.testing.assert_allclose(
        s.final_error, np.abs(b.x[:, -1] - goals).max(axis=1), rtol=0, atol=1e-12
    )
    assert s.within_limits.all()


def test_mixed_durations_are_grouped(dmp):
    goals = np.stack([dmp.goal, dmp.goal + 0.1, dmp.goal - 0.1])
    s = summarize_batch(dmp, goals=goals, durations=[1.0, 2.0, 1.0])
    one = dmpctl.rollout(dmp, goal=goals[1], duration=2.0)
    np.testing.assert_allclose(s.peak_vel[1], np.abs(one.v).max(axis=0), rtol=1e-4)
    assert list(s.duration) == [1.0, 2.0, 1.0]


def test_limits_flag_runs_that_break_them(dmp):
    base = summarize_batch(dmp)
    lim = Limits.from_values(3, max_vel=0.5 * base.peak_vel.max())
    s = summarize_batch(
        dmp, goals=np.stack([dmp.goal] * 2), durations=[dmp.tau, 3 * dmp.tau], limits=lim
    )
    assert list(s.within_limits) == [False, True]


def test_fit_limits_gives_the_shortest_duration_within_limits(dmp):
    rng = np.random.default_rng(3)
    goals = dmp.goal + rng.normal(0, 0.5, (10, 3))
    vmax, amax = 0.4, 2.0
    lim = Limits.from_values(3, max_vel=vmax, max_acc=amax)
    s = summarize_batch(dmp, goals=goals, durations=1.0, limits=lim, fit_limits=True)
    assert (s.duration >= 1.0).all() and s.within_limits.all()
    for i in range(10):
        tr = dmpctl.rollout(dmp, goal=goals[i], duration=s.duration[i], dt=0.001)
        v, a = np.abs(tr.v).max(), np.abs(tr.a).max()
        assert v <= vmax and a <= amax
        if s.duration[i] > 1.0:  # the binding limit is reached (to 0.5%)
            assert max(v / vmax, a / amax) > 0.995
        # and a slightly shorter duration breaks it
        if s.duration[i] > 1.0:
            tr = dmpctl.rollout(dmp, goal=goals[i], duration=s.duration[i] * 0.99, dt=0.001)
            assert np.abs(tr.v).max() > vmax or np.abs(tr.a).max() > amax


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"max_vel": [1, 2]}, UsageError, "max_vel needs 1 or 3 values, got 2"),
        ({"max_acc": -1}, UsageError, "max_acc must be positive"),
    ],
)
def test_bad_limits(kwargs, error, message):
    with pytest.raises(error, match=message):
        Limits.from_values(3, **kwargs)


def test_bad_durations(dmp):
    with pytest.raises(DataError, match="duration of run 1 must be positive, got -1.0"):
        summarize_batch(dmp, goals=np.zeros((2, 3)), durations=[1.0, -1.0])
    with pytest.raises(UsageError, match="2 starts for 3 goals"):
        summarize_batch(dmp, goals=np.zeros((3, 3)), starts=np.zeros((2, 3)))


def test_a_runs_numbers_do_not_depend_on_its_batch(dmp):
    rng = np.random.default_rng(5)
    goals = dmp.goal + rng.normal(0, 0.3, (4, 3))
    starts = dmp.x0 + rng.normal(0, 0.1, (4, 3))
    alone = dmpctl.rollout_batch(dmp, x0=starts[:1], goals=goals[:1])
    mixed = dmpctl.rollout_batch(dmp, x0=starts, goals=goals)
    same_start = dmpctl.rollout_batch(dmp, x0=starts[0], goals=goals)
    assert np.array_equal(alone.x[0], mixed.x[0]) and np.array_equal(alone.a[0], mixed.a[0])
    assert np.array_equal(alone.x[0], same_start.x[0])
    s1 = summarize_batch(dmp, starts=starts, goals=goals, chunk=1)
    s4 = summarize_batch(dmp, starts=starts, goals=goals, chunk=4)
    for field in ("final_error", "peak_vel", "peak_acc"):
        assert np.array_equal(getattr(s1, field), getattr(s4, field))
    assert np.array_equal(s4.final_error, np.abs(mixed.x[:, -1] - goals).max(axis=1))


def test_fit_limits_leaves_runs_within_limits_alone(dmp):
    lim = Limits.from_values(3, max_vel=1e6, max_acc=1e6)
    s = summarize_batch(dmp, goals=dmp.goal, durations=1.25, limits=lim, fit_limits=True)
    assert s.duration[0] == 1.25
