"""The canonical system ``tau ds/dt = -alpha s``: its phase constant.

The phase starts at s(0) = 1 and decays to s(tau) = exp(-alpha). Where it runs
freely it is evaluated in closed form, ``s(t) = exp(-alpha t / tau)``, never
integrated step by step, so it carries no integration error (only phase
stopping, in :mod:`dmpctl.core.coupling.stepper`, integrates it).
"""

from __future__ import annotations

#: Default phase constant. With the Pastor formulation a goal shift dg leaves
#: ``K dg s`` pulling the system back and the critically damped transformation
#: system lags its input; at t = tau the remaining error after a unit goal shift
#: is 2.5e-2 for s(tau) = 0.01 (alpha = 4.6), 8.6e-4 for alpha = 10 and 2.0e-4
#: for alpha = 15 (K = 156.25, D = 25, measured with a 1e-12 ODE solver). 15
#: keeps the final error well inside 1e-3 of the movement's extent for goal
#: shifts of up to several extents.
DEFAULT_ALPHA = 15.0
