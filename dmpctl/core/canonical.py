"""The canonical system ``tau ds/dt = -alpha s``: its phase constant.

The phase starts at s(0) = 1 and decays to s(tau) = exp(-alpha). Where it runs
freely it is evaluated in closed form, ``s(t) = exp(-alpha t / tau)``, never
integrated step by step, so it carries no integration error (only phase
stopping, in :mod:`dmpctl.core.coupling.stepper`, integrates it).
"""

from __future__ import annotations

from dmpctl.core.defaults import DEFAULT_ALPHA  # noqa: F401  (public here too)
