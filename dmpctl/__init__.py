"""dmpctl: learn Dynamic Movement Primitives from demonstrations and manage them.

The public Python API (see README.md, "Python API")::

    import dmpctl
    demo = dmpctl.Demo(t, y, names=("x", "y"))
    dmp = dmpctl.learn(demo, n_kernels=50)
    traj = dmpctl.rollout(dmp, goal=[1.0, 2.0])
    prim = dmpctl.load("arm_reach")  # a stored primitive of any kind

Submodules are imported lazily so that ``import dmpctl`` stays cheap.
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports
from dmpctl.version import __version__

#: module (absolute, or a submodule of this package) -> the names it exports here
_EXPORTS = {
    "dmpctl.core.demo": "Demo",
    "dmpctl.core.discrete.model": "DMP",
    "dmpctl.core.trajectory": "Trajectory BatchTrajectory",
    "dmpctl.core.discrete.fit": "learn",
    "dmpctl.core.discrete.rollout": "rollout rollout_batch",
    "dmpctl.core.coupling.stepper": "DMPStepper",
    "dmpctl.core.primitive": "RolloutRequest State",
    "dmpctl.storage.library": "Library",
    "errors": "DmpctlError DataError LibraryError NotFoundError UsageError",
}


__getattr__, __dir__, _names = lazy_exports(globals(), _EXPORTS)
__all__ = ["__version__", "load", *_names]


def load(name: str, library=None):
    """The primitive stored as ``name``, of whatever kind (a Primitive: ``.rollout(request)``).

    ``library``: a path or a :class:`Library`; default the library in effect
    (``$DMPCTL_LIBRARY``, else ``library/primitives.h5``).
    """
    from dmpctl.catalog import load_primitive
    from dmpctl.storage.library import Library

    return load_primitive(library if isinstance(library, Library) else Library(library), name)
