r"""A whole coupled rollout in one compiled loop (numba): RK4 over runs and steps.

The stages and the arithmetic of :func:`dmpctl.core.coupling.stepper.integrate` with
:func:`dmpctl.core.coupling.stepper.rk4_step` on ``y = (x, v)``, one run at a time::

    k1 = (v, a)                                   a = F(u) - K x - D v + phi(x, v, t)
    k2 = f(u + h/2, x + h/2 v,  v + h/2 a)  = (bv, b)
    k3 = f(u + h/2, x + h/2 bv, v + h/2 b)  = (cv, c)
    k4 = f(u + h,   x + h cv,   v + h c)    = (ev, e)
    x += h/6 (v + 2 (bv + cv) + ev),  v += h/6 (a + 2 (b + c) + e)

and each sample's derivative is the next step's ``k1``. ``F`` at the stage times is
computed by the caller (numpy, exact phase); the coupling ``phi`` is evaluated by the
compiled kernels of the terms (:mod:`.kernels`, :mod:`.armkernels`), so a stage never goes
back to Python. A term takes this path when it offers ``compiled()`` (see
:mod:`dmpctl.core.coupling`): a :class:`PointTerm` (an obstacle field on the point the
primitive moves) or an arm term (:mod:`.links`).

Compiled with ``cache=True``: the first process on a machine compiles (a few seconds), the
next load the machine code from numba's cache (``__pycache__`` beside this file, or a user
cache directory where that is read-only; docs/architecture.md).
"""

from __future__ import annotations

import numba
import numpy as np
from numba.core import types
from numba.extending import overload

from dmpctl.core.coupling.armkernels import arm_field, workspace
from dmpctl.core.coupling.kernels import HERE, flush_stale, point_fields


def arm_workspace(arm) -> tuple:
    """:func:`.armkernels.workspace` of ``arm``, or ``()`` for no arm (None)."""
    return () if arm is None else workspace(arm)


@overload(arm_workspace)
def _arm_workspace(arm):
    # chosen by type when compiling: for None the arm's kernels are never compiled
    if isinstance(arm, types.NoneType):
        return lambda arm: ()
    return lambda arm: workspace(arm)


@numba.njit(cache=True, error_model="numpy")
def _acceleration(F, x, v, K, D, t, table, arm, ws, run, phi, out) -> None:
    """``out = F - K x - D v + phi(x, v, t)`` (the order of the numpy path); ``phi`` the
    point fields of ``table`` and then the arm term of ``arm`` (run ``run``)."""
    phi[:] = 0.0
    point_fields(x, v, t, table, ws[-1], phi)
    if arm is not None:  # pruned when compiled for None: the arm's kernels are left out
        arm_field(x, v, t, run, arm, ws, phi)
    for i in range(x.shape[0]):
        out[i] = F[i] - K * x[i] - D * v[i] + phi[i]


@numba.njit(cache=True, error_model="numpy")
def rk4_runs(F0, Fmid, Fend, X0, V0, K, D, h, tau, table, arm, first, X, V, A) -> None:
    """Fill ``X, V, A (R, n, d)`` (x, scaled v, dv/du) from ``X0, V0 (R, d)``.

    ``F0 (R, d)``, ``Fmid, Fend (n - 1, R, d)``: the inputs at ``u = 0``, ``(k + 1/2) h``
    and ``(k + 1) h``; ``h`` the step in normalized time, ``tau`` seconds; ``table`` the
    point fields (:func:`.kernels.point_fields`), ``arm`` the arm term
    (:func:`.armkernels.arm_field`, or None: then the loop is compiled without it), whose
    run ``first + r`` row ``r`` is.
    """
    R, n, d = X.shape
    hh, h6 = 0.5 * h, h / 6.0
    work = np.empty((11, d))  # the stages' states and derivatives
    phi, a, b, c, e, bx, bv = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    cx, cv, ex, ev = work[7], work[8], work[9], work[10]
    ws = arm_workspace(arm) + (np.empty((5, d)),)  # the arm's, then the point fields'
    for r in range(R):
        x, v, run = X0[r].copy(), V0[r].copy(), first + r
        _acceleration(F0[r], x, v, K, D, 0.0, table, arm, ws, run, phi, a)
        X[r, 0], V[r, 0], A[r, 0] = x, v, a
        for k in range(n - 1):
            tm, te = (k + 0.5) * h * tau, (k + 1) * h * tau
            for i in range(d):
                bx[i] = x[i] + hh * v[i]
                bv[i] = v[i] + hh * a[i]
            _acceleration(Fmid[k, r], bx, bv, K, D, tm, table, arm, ws, run, phi, b)
            for i in range(d):
                cx[i] = x[i] + hh * bv[i]
                cv[i] = v[i] + hh * b[i]
            _acceleration(Fmid[k, r], cx, cv, K, D, tm, table, arm, ws, run, phi, c)
            for i in range(d):
                ex[i] = x[i] + h * cv[i]
                ev[i] = v[i] + h * c[i]
            _acceleration(Fend[k, r], ex, ev, K, D, te, table, arm, ws, run, phi, e)
            for i in range(d):
                x[i] = x[i] + h6 * (v[i] + 2.0 * (bv[i] + cv[i]) + ev[i])
                v[i] = v[i] + h6 * (a[i] + 2.0 * (b[i] + c[i]) + e[i])
            _acceleration(Fend[k, r], x, v, K, D, te, table, arm, ws, run, phi, a)
            X[r, k + 1], V[r, k + 1], A[r, k + 1] = x, v, a


flush_stale(globals(), tuple(HERE / n for n in ("kernels.py", "armkernels.py", "compiled.py")))
