"""The reproduction error is the error of the rollout a user gets (``rollout``), computed
for the one start and goal instead of from the superposed kernel responses."""

import numpy as np
import pytest

from dmpctl.core.demo import Demo
from dmpctl.core.derivatives import start_velocity
from dmpctl.core.discrete.fit import learn
from dmpctl.core.discrete.quality import reproduction_residual
from dmpctl.core.discrete.rollout import rollout


def _demo(n: int, uniform: bool = True) -> Demo:
    rng = np.random.default_rng(n)
    t = np.linspace(0.0, 1.3, n) if uniform else np.sort(rng.uniform(0, 1.3, n))
    t[0], t[-1] = 0.0, 1.3
    u = t / t[-1]
    s = u * u * u * (10 - 15 * u + 6 * u * u)
    y = np.stack([0.3 * np.sin(4 * u) + s, 2.0 * s - 0.5 * np.sin(3 * u) ** 2], axis=1)
    return Demo(t, y)


@pytest.mark.parametrize(
    "options",
    [{}, {"regression": "lwr"}, {"formulation": "ijspeert"}, {"gate": "phase"}],
)
@pytest.mark.parametrize(("n", "uniform"), [(1500, True), (61, True), (400, False)])
def test_residual_is_that_of_the_users_rollout(options, n, uniform):
    demo = _demo(n, uniform)
    dmp = learn(demo, 25, **options)
    t = demo.t - demo.t[0]
    T = float(t[-1])
    v0 = np.gradient(demo.y, t, axis=0, edge_order=2)[0]
    traj = rollout(dmp, x0=demo.y[0], goal=demo.y[-1], duration=T, dt=T / (n - 1), v0=v0)
    x = np.stack([np.interp(t, traj.t, traj.x[:, i]) for i in range(2)], axis=1)
    got = reproduction_residual(dmp, demo)
    extent = np.ptp(demo.y, axis=0).max()
    np.testing.assert_allclose(got, demo.y - x, rtol=0, atol=1e-11 * extent)
    assert np.abs(got).max() < 0.05 * extent  # and it is a reproduction, not noise


@pytest.mark.parametrize("uniform", [True, False])
def test_start_velocity_is_numpys_first_gradient_row_to_the_bit(uniform):
    demo = _demo(300, uniform)
    np.testing.assert_array_equal(
        start_velocity(demo.t, demo.y), np.gradient(demo.y, demo.t, axis=0, edge_order=2)[0]
    )
