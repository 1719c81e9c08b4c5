"""The stage table of a coupled rollout: the primitive's own drive at every RK4 stage."""

from __future__ import annotations

import numpy as np
import pytest

import dmpctl
from dmpctl.core.coupling.stepper import stage_drive
from tests.cli_helpers import REPO


def _primitive(which: str):
    if which == "shipped":  # gated (linear_tail, with tails), 50 kernels, 7 joints
        from dmpctl.cli.options import load_primitive

        return load_primitive(str(REPO / "library" / "primitives.h5"), "arm_reach")
    t = np.linspace(0.0, 1.0, 400)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    return dmpctl.learn(dmpctl.Demo(t, np.stack([s, 0.2 * s + 0.1 * np.sin(np.pi * s)], 1)), 25)


@pytest.mark.parametrize("which", ["shipped", "learned"])
def test_the_stage_table_is_the_primitives_drive_at_every_stage_time(which):
    dmp = _primitive(which)
    h, n = 0.004 / dmp.tau, 1001
    fine, coarse = stage_drive(dmp, h, n, 4), stage_drive(dmp, h, n, 2)
    assert fine[1].shape == (4 * n - 3, dmp.n_dims) and coarse[1].shape == (2 * n - 1, dmp.n_dims)
    u = np.arange(4 * n - 3) * h / 4  # the reference's stages: start, quarter steps
    z, f = dmp.drive(np.exp(-dmp.alpha * u))
    scale = np.abs(f).max()
    np.testing.assert_allclose(fine[0], z, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(fine[1], f, rtol=0.0, atol=1e-12 * scale)
    # the rollout's stages are the reference's even ones, at the same times
    np.testing.assert_array_equal(coarse[0], fine[0][::2])
    np.testing.assert_allclose(coarse[1], fine[1][::2], rtol=0.0, atol=1e-14 * scale)
