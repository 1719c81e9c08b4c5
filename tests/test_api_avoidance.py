"""The Python API's obstacle strength is relative to the movement's size, as on the CLI."""

import numpy as np
import pytest
from cli_helpers import REPO

from dmpctl.catalog import load_primitive
from dmpctl.core.coupling.avoidance import avoidance, relative_lambda
from dmpctl.core.coupling.obstacles import Obstacles, min_clearance
from dmpctl.core.coupling.park import DEFAULT_LAM, DynamicPotentialField
from dmpctl.core.primitive import RolloutRequest
from dmpctl.errors import UsageError
from dmpctl.jobs.avoid import Avoidance
from dmpctl.jobs.rollout import roll
from dmpctl.storage import Library


@pytest.fixture(scope="module")
def s_1():
    return load_primitive(Library(REPO / "library" / "primitives.h5"), "s_1")


def scene(prim):
    """An obstacle 2 mm beside the middle of the learned stroke (a few cm across)."""
    ref = prim.rollout(RolloutRequest()).path
    k = ref.n_steps // 2
    return ref, Obstacles(ref.x[k] + np.array([0.0, 0.002]), 0.002)


def test_api_default_reaches_the_goal_around_the_obstacle(s_1):
    ref, obs = scene(s_1)
    extent = float(np.linalg.norm(np.ptp(ref.x, axis=0)))
    request = RolloutRequest(couplings=(avoidance(obs),), t_end=2 * s_1.duration)
    path = s_1.rollout(request).path
    assert np.abs(path.x[-1] - s_1.goal).max() < 1e-3 * extent
    assert min_clearance(path.x[None], obs, path.t)[0] > 0.0
    assert np.abs(path.a).max() < 2 * np.abs(ref.a).max()
    # the same bits as the command line's avoidance (jobs.avoid.Avoidance)
    cli = roll(s_1, RolloutRequest(t_end=2 * s_1.duration), avoid=Avoidance(obs))
    assert np.array_equal(cli.rollout.path.x, path.x)
    # and the field it used: DEFAULT_LAM times the movement's size squared
    absolute = DynamicPotentialField(obs, lam=relative_lambda(s_1))
    same = s_1.rollout(RolloutRequest(couplings=(absolute,), t_end=2 * s_1.duration)).path
    assert np.array_equal(same.x, path.x)
    assert relative_lambda(s_1) == pytest.approx(DEFAULT_LAM * extent**2, rel=1e-12)


def test_an_absolute_lambda_is_used_as_given(s_1):
    _, obs = scene(s_1)
    given = avoidance(obs, lam=0.5)
    assert given.lam == 0.5 and not given.relative
    assert given.for_primitive(s_1) is given


def test_a_relative_field_is_evaluated_only_for_a_primitive(s_1):
    _, obs = scene(s_1)
    field = avoidance(obs)
    x, v = np.zeros((1, 2)), np.ones((1, 2))
    with pytest.raises(UsageError, match="lam is relative to a movement's size"):
        field(x, v, 0.0)
    assert field.for_primitive(s_1).lam == pytest.approx(relative_lambda(s_1))
