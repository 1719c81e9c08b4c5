r"""A whole coupled rollout in one compiled loop (numba): RK4 over runs and steps.

The stages and the arithmetic of :func:`dmpctl.core.coupling.stepper.integrate` with
:func:`dmpctl.core.coupling.stepper.rk4_step` on ``y = (x, v)``, one run at a time::

    k1 = (v, a)                                   a = F(u) - K x - D v + phi(x, v, t)
    k2 = f(u + h/2, x + h/2 v,  v + h/2 a)  = (bv, b)
    k3 = f(u + h/2, x + h/2 bv, v + h/2 b)  = (cv, c)
    k4 = f(u + h,   x + h cv,   v + h c)    = (ev, e)
    x += h/6 (v + 2 (bv + cv) + ev),  v += h/6 (a + 2 (b + c) + e)

and each sample's derivative is the next step's ``k1``. ``F`` at the stage times is
computed by the caller (numpy, exact phase, once per rollout:
:func:`dmpctl.core.coupling.stepper.stage_drive`); the coupling ``phi`` is evaluated by the
compiled kernels of the terms (:mod:`.kernels`, :mod:`.armkernels`), so a stage never goes
back to Python. A term takes this path when it offers ``compiled()`` (see
:mod:`dmpctl.core.coupling`): a :class:`PointTerm` (an obstacle field on the point the
primitive moves) or an arm term (:mod:`.links`).

The stages run as one loop with one call of ``_acceleration`` (inlined there once, with
the arm's kernels it calls: :mod:`.armkernels`). Compiled with ``cache=True``: the first
process on a machine compiles (seconds; half a minute and more with an arm term), the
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


@numba.njit(cache=True, error_model="numpy", inline="always")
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
        # Stage j of step k: the midpoint from (v, a), from (bv, b), the end from (cv, c),
        # then the step's end (its derivative: the next step's k1); first the start's
        # derivative (i = 0: k = -1, j = 3). One call of _acceleration, which numba inlines.
        for i in range(4 * n - 3):
            k, j = (i - 1) // 4, (i - 1) % 4
            if j == 0:
                for q in range(d):
                    bx[q] = x[q] + hh * v[q]
                    bv[q] = v[q] + hh * a[q]
                sx, sv, out = bx, bv, b
            elif j == 1:
                for q in range(d):
                    cx[q] = x[q] + hh * bv[q]
                    cv[q] = v[q] + hh * b[q]
                sx, sv, out = cx, cv, c
            elif j == 2:
                for q in range(d):
                    ex[q] = x[q] + h * cv[q]
                    ev[q] = v[q] + h * c[q]
                sx, sv, out = ex, ev, e
            else:
                for q in range(d if k >= 0 else 0):
                    x[q] = x[q] + h6 * (v[q] + 2.0 * (bv[q] + cv[q]) + ev[q])
                    v[q] = v[q] + h6 * (a[q] + 2.0 * (b[q] + c[q]) + e[q])
                sx, sv, out = x, v, a
            F = Fmid[k, r] if j < 2 else (Fend[k, r] if k >= 0 else F0[r])
            t = (k + 0.5) * h * tau if j < 2 else (k + 1) * h * tau
            _acceleration(F, sx, sv, K, D, t, table, arm, ws, run, phi, out)
            if j == 3:
                X[r, k + 1], V[r, k + 1], A[r, k + 1] = x, v, a


flush_stale(globals(), tuple(HERE / n for n in ("kernels.py", "armkernels.py", "compiled.py")))
