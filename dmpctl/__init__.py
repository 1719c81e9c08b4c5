"""dmpctl: learn Dynamic Movement Primitives from demonstrations and manage them.

The public Python API (see README.md, "Python API")::

    import dmpctl
    demo = dmpctl.Demo(t, y, names=("x", "y"))
    dmp = dmpctl.learn(demo, n_kernels=50)
    traj = dmpctl.rollout(dmp, goal=[1.0, 2.0])

Submodules are imported lazily so that ``import dmpctl`` stays cheap.
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

__version__ = "0.1.0"

_LAZY = {
    "Demo": "dmpctl.core.demo",
    "DMP": "dmpctl.core.discrete.model",
    "Trajectory": "dmpctl.core.trajectory",
    "BatchTrajectory": "dmpctl.core.trajectory",
    "learn": "dmpctl.core.discrete.fit",
    "rollout": "dmpctl.core.discrete.rollout",
    "rollout_batch": "dmpctl.core.discrete.rollout",
    "DMPStepper": "dmpctl.core.coupling.stepper",
    "DmpctlError": "dmpctl.errors",
    "DataError": "dmpctl.errors",
    "LibraryError": "dmpctl.errors",
    "NotFoundError": "dmpctl.errors",
    "UsageError": "dmpctl.errors",
}

__all__ = ["__version__", *_LAZY]

__getattr__, __dir__ = lazy_exports(globals(), _LAZY)
