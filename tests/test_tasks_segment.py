"""Segmentation of a long demonstration at its rests, and the task that reproduces it."""

import numpy as np
import pytest
from cli_helpers import SAMPLES

from dmpctl.core.demo import Demo
from dmpctl.core.discrete.fit import learn
from dmpctl.errors import DataError, UsageError
from dmpctl.tasks.segment import parse_segment, segment_at, segment_auto
from dmpctl.tasks.sequence import compose

# sample_data/README.md, "The pouring demonstration": movements between rests
POUR_MOVES = [(0.5, 2.1), (2.5, 3.1), (3.6, 4.6), (4.9, 6.3), (6.8, 8.0), (8.3, 9.5)]
#: Stated reproduction error of the composed task on sample_data/pour.csv (rad); measured
#: RMSE 2.4e-4 and max 1.9e-3 with the defaults (50 kernels per segment).
POUR_RMSE = 5e-4
POUR_MAX = 4e-3


@pytest.fixture(scope="module")
def pour():
    from dmpctl.io import read_demos

    return read_demos(SAMPLES / "pour.csv")[0]


def test_pour_is_cut_at_its_rests(pour):
    seg = segment_auto(pour)
    moves = [(pour.t[a], pour.t[b]) for a, b in seg.bounds]
    assert len(moves) == 6
    for (a, b), (ea, eb) in zip(moves, POUR_MOVES, strict=True):
        assert a == pytest.approx(ea, abs=0.03) and b == pytest.approx(eb, abs=0.03)
    # wait + movements + holds = the whole demonstration
    total = seg.wait + sum(
        pour.t[b] - pour.t[a] + h for (a, b), h in zip(seg.bounds, seg.holds, strict=True)
    )
    assert total == pytest.approx(pour.duration)
    assert seg.wait == pytest.approx(0.5, abs=0.03) and seg.holds[-1] == pytest.approx(
        0.5, abs=0.03
    )
    assert seg.threshold == pytest.approx(
        0.02 * np.linalg.norm(np.gradient(pour.y, pour.t, axis=0), axis=1).max()
    )
    parts = seg.segments(pour)
    assert [p.n_steps for p in parts] == [b - a + 1 for a, b in seg.bounds]
    assert parts[0].meta["segment"]["index"] == 1 and "pour.csv [" in parts[0].source


def test_composing_the_segments_reproduces_the_demonstration(pour):
    seg = segment_auto(pour)
    names = [f"pour.{k + 1}" for k in range(len(seg.bounds))]
    prims = {n: learn(d, 50) for n, d in zip(names, seg.segments(pour), strict=True)}
    c = compose(seg.task(names), prims)
    tr = c.trajectory
    assert tr.n_steps == pour.n_steps and np.allclose(tr.t, pour.t, atol=1e-9)
    err = tr.x - pour.y
    assert np.sqrt(np.mean(err**2)) < POUR_RMSE
    assert np.abs(err).max() < POUR_MAX
    for b in c.boundaries:
        assert b.jump_pos == 0 and b.jump_vel < 1e-12


def test_rest_thresholds_are_settable(pour):
    # a rest must last 0.45 s: only the longer rests cut (0.4 s ones join their movements)
    seg = segment_auto(pour, rest_time=0.45)
    assert len(seg.bounds) < 6
    with pytest.raises(UsageError, match=r"^rest_speed must be a fraction"):
        segment_auto(pour, rest_speed=1.5)
    with pytest.raises(UsageError, match=r"^rest_time must be positive"):
        segment_auto(pour, rest_time=0)


def test_noisy_rests_are_found():
    rng = np.random.default_rng(0)
    t = np.arange(0, 4.0, 0.01)
    s = np.clip((t - 0.5) / 1.2, 0, 1)
    s2 = np.clip((t - 2.3) / 1.2, 0, 1)
    mj = lambda u: 10 * u**3 - 15 * u**4 + 6 * u**5  # noqa: E731
    y = np.stack([0.3 * mj(s) - 0.2 * mj(s2), 0.1 * mj(s) + 0.2 * mj(s2)], axis=1)
    y += rng.normal(0, 2e-5, y.shape)
    seg = segment_auto(Demo(t, y, names=("x", "y")))
    assert len(seg.bounds) == 2
    cut = t[seg.bounds[0][1]], t[seg.bounds[1][0]]
    assert 1.6 < cut[0] < 1.9 and 2.1 < cut[1] < 2.4


def test_no_rest_to_cut_at():
    t = np.linspace(0, 2, 201)
    demo = Demo(t, np.stack([np.sin(t), np.cos(t)], axis=1), names=("x", "y"), source="a.csv")
    with pytest.raises(DataError) as info:
        segment_auto(demo)
    assert str(info.value).startswith(
        "a.csv: found no rest to cut at: no run of at least 0.2 s slower than 0.02 of the peak "
        "speed ("
    )
    still = Demo(t, np.ones((201, 2)), names=("x", "y"), source="b.csv")
    with pytest.raises(DataError, match="^b.csv: cannot segment: the demonstration does not move$"):
        segment_auto(still)


def test_cuts_at_given_times(pour):
    seg = segment_at(pour, [2.3, 4.75])
    assert [(pour.t[a], pour.t[b]) for a, b in seg.bounds] == [
        (0.0, 2.3),
        (2.3, 4.75),
        (4.75, 10.0),
    ]
    assert seg.holds == (0.0, 0.0, 0.0) and seg.wait == 0.0
    with pytest.raises(UsageError, match=r"times must increase, got 3 then 2"):
        segment_at(pour, [3, 2])
    with pytest.raises(UsageError, match=r"12 s is not inside the demonstration \(0 to 10 s\)"):
        segment_at(pour, [12])
    with pytest.raises(DataError, match=r"segment 2 \(2\.000-2\.020 s\) has 3 samples"):
        segment_at(pour, [2.0, 2.02])


def test_segment_option():
    assert parse_segment("auto") == ("auto", [])
    assert parse_segment("at=1.5, 3") == ("at", [1.5, 3.0])
    with pytest.raises(UsageError, match=r"^segment must be 'auto' or 'at=T1,T2,...', got 'x'$"):
        parse_segment("x")
    with pytest.raises(UsageError, match=r"'y' is not a number"):
        parse_segment("at=1,y")
