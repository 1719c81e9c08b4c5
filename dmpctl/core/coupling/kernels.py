r"""The obstacle fields' math, compiled (numba): one run at a time, and batched over runs.

These kernels ARE the fields (:mod:`.park`, :mod:`.steering`): the terms' ``__call__``
loops them over runs, and the compiled rollout (:mod:`.compiled`) calls them at every RK4
stage. Imported only where a field is evaluated (``import numba`` costs about 0.4 s).

Both take one obstacle ``j`` as a row: center ``c_j`` and velocity ``w_j`` (per second),
radius ``R_j``; ``a = x - (c_j + w_j t)`` (obstacle to point) and the relative scaled
velocity ``vr = v - tau w_j`` (``tau = 0`` for static obstacles).

Park et al. (2008), per obstacle, with ``r = ||a||``, ``w = max(-a.vr, 0) / (r ||vr||)``
(``-cos theta`` on the active region), ``p = max(r - R, eps)`` and
``q = lambda w^(beta-1) / p``::

    phi = q beta vr / max(r, eps) + q w ||vr|| (beta / max(r, eps) + 1 / p) a / r
    U   = lambda w^beta ||vr|| / p

(``phi = -grad_x U``; the derivation and the singular points are in
:class:`dmpctl.core.coupling.park.DynamicPotentialField`). Obstacles not headed for
(``a.vr >= 0``, so ``w = 0``) add nothing.

Hoffmann et al. (2009), per obstacle, ``ang = atan2(||a x vr||, -a.vr)`` (the angle between
``o - x`` and ``vr``)::

    3-D: phi = -gamma ang exp(-beta ang) ((a x vr) x vr) / ||a x vr||     (0 where a x vr = 0)
    2-D: phi = gamma ang exp(-beta ang) sign(z) (vr_2, -vr_1),  z = a_1 vr_2 - a_2 vr_1

(:class:`dmpctl.core.coupling.steering.SteeringAngle`). No ``fastmath``: IEEE arithmetic in
the order written, so the batched call and the compiled rollout give the same bits.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numba
import numpy as np
from numba.core.registry import CPUDispatcher

from dmpctl.core.coupling.obstacles import PARK


@numba.njit(cache=True, error_model="numpy")
def _relative(x, v, t, c, w, tau, a, vr) -> None:
    """``a = x - (c + w t)`` and ``vr = v - tau w`` into ``a``, ``vr`` (d,)."""
    for i in range(x.shape[0]):
        a[i] = x[i] - (c[i] + w[i] * t)
        vr[i] = v[i] - tau * w[i]


@numba.njit(cache=True, error_model="numpy")
def _park_terms(a, vr, radius: float, eps: float):
    """``r, ||vr||, w, p`` of one obstacle (module docstring)."""
    r2 = a[0] * a[0]
    av = a[0] * vr[0]
    vn2 = vr[0] * vr[0]
    for i in range(1, a.shape[0]):
        r2 += a[i] * a[i]
        av += a[i] * vr[i]
        vn2 += vr[i] * vr[i]
    r = math.sqrt(r2)
    vn = math.sqrt(vn2)
    den = r * vn
    if den == 0.0:
        den = 1.0
    w = max(-av, 0.0) / den
    p = max(r - radius, eps)
    return r, vn, w, p


@numba.njit(cache=True, error_model="numpy")
def _power(w: float, e: float) -> float:
    """``w ** e``, with ``e = 1/2`` as ``sqrt`` (correctly rounded, as numpy takes it)."""
    return math.sqrt(w) if e == 0.5 else w**e


@numba.njit(cache=True, error_model="numpy")
def park_at(x, v, t, centers, velocities, radii, lam, beta, eps, tau, work, out) -> None:
    """Add Park's ``phi`` of every obstacle at one state ``x, v (d,)`` to ``out (d,)``.

    Summed as ``sum_j ca_j a_j + sum_j cv_j vr_j``; for static obstacles (``vr = v``) the
    second sum is ``(sum_j cv_j) v``. ``work (4, d)``: space for a, vr and the two sums.
    """
    d = x.shape[0]
    a, vr, sa, sv = work[0], work[1], work[2], work[3]
    sa[:] = 0.0
    sv[:] = 0.0
    static = True
    for j in range(velocities.shape[0]):
        for i in range(d):
            static = static and velocities[j, i] == 0.0
    cvs = 0.0
    for j in range(centers.shape[0]):
        _relative(x, v, t, centers[j], velocities[j], tau, a, vr)
        r, vn, w, p = _park_terms(a, vr, radii[j], eps)
        if w == 0.0:
            continue  # not headed for: phi = 0
        q = _power(w, beta - 1.0) * lam / p
        cv = q * beta / max(r, eps)
        ca = (q / p + cv) * w * vn / (r if r != 0.0 else 1.0)
        cvs += cv
        for i in range(d):
            sa[i] += ca * a[i]
            sv[i] += cv * vr[i]
    for i in range(d):
        out[i] += sa[i] + (cvs * v[i] if static else sv[i])


@numba.njit(cache=True, error_model="numpy")
def park_potential(x, v, t, centers, velocities, radii, lam, beta, eps, tau):
    """``U`` summed over the obstacles at each of R states ``x, v (R, d)``: (R,)."""
    R, d = x.shape
    out = np.zeros(R)
    a = np.empty(d)
    vr = np.empty(d)
    for n in range(R):
        for j in range(centers.shape[0]):
            _relative(x[n], v[n], t, centers[j], velocities[j], tau, a, vr)
            _, vn, w, p = _park_terms(a, vr, radii[j], eps)
            out[n] += lam * _power(w, beta) * vn / p
    return out


@numba.njit(cache=True, error_model="numpy")
def steering_at(x, v, t, centers, velocities, gamma, beta, tau, work, out) -> None:
    """Add the steering angle's ``phi`` of every obstacle at one state (d = 2 or 3);
    ``work (2, d)``: space for a and vr."""
    d = x.shape[0]
    a, vr = work[0], work[1]
    for j in range(centers.shape[0]):
        _relative(x, v, t, centers[j], velocities[j], tau, a, vr)
        av = a[0] * vr[0]
        for i in range(1, d):
            av += a[i] * vr[i]
        if d == 2:
            z = a[0] * vr[1] - a[1] * vr[0]
            if z == 0.0:
                continue
            ang = math.atan2(abs(z), -av)
            m = math.exp(-beta * ang) * ang * gamma * math.copysign(1.0, z)
            out[0] += m * vr[1]
            out[1] -= m * vr[0]
            continue
        c0 = a[1] * vr[2] - a[2] * vr[1]
        c1 = a[2] * vr[0] - a[0] * vr[2]
        c2 = a[0] * vr[1] - a[1] * vr[0]
        cross_n = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        if cross_n == 0.0:
            continue
        ang = math.atan2(cross_n, -av)
        m = math.exp(-beta * ang) * ang * -gamma / cross_n
        out[0] += m * (c1 * vr[2] - c2 * vr[1])
        out[1] += m * (c2 * vr[0] - c0 * vr[2])
        out[2] += m * (c0 * vr[1] - c1 * vr[0])


@numba.njit(cache=True, error_model="numpy", inline="always")
def point_fields(x, v, t, table, work, out) -> None:
    """Add the terms of a point-field ``table`` at one state ``x, v (d,)`` to ``out (d,)``.

    ``table = (starts (n_terms + 1,), kinds (n_terms,), params (n_terms, 4), centers (k, d),
    velocities (k, d), radii (k,))``: term ``i`` has the obstacles ``starts[i]:starts[i+1]``;
    its params are ``lam, beta, eps, tau`` (PARK) or ``gamma, beta, tau, 0`` (STEERING).
    Each term is summed on its own, then added to ``out`` (the order of a sum of terms).
    ``work (5, d)``: scratch space.
    """
    starts, kinds, params, centers, velocities, radii = table
    one = work[4]
    for i in range(kinds.shape[0]):
        lo, hi = starts[i], starts[i + 1]
        one[:] = 0.0
        p0, p1, p2, p3 = params[i, 0], params[i, 1], params[i, 2], params[i, 3]
        if kinds[i] == PARK:
            c, w, r = centers[lo:hi], velocities[lo:hi], radii[lo:hi]
            park_at(x, v, t, c, w, r, p0, p1, p2, p3, work, one)
        else:
            steering_at(x, v, t, centers[lo:hi], velocities[lo:hi], p0, p1, p2, work, one)
        for k in range(x.shape[0]):
            out[k] += one[k]


@numba.njit(cache=True, error_model="numpy")
def point_fields_batch(x, v, t, table):
    """:func:`point_fields` at each of R states ``x, v (R, d)``: phi (R, d)."""
    out = np.zeros(x.shape)
    work = np.empty((5, x.shape[1]))
    for n in range(x.shape[0]):
        point_fields(x[n], v[n], t, table, work, out[n])
    return out


def flush_stale(namespace: dict, sources: tuple[Path, ...]) -> None:
    """Drop the cached machine code of the kernels in ``namespace`` (a module's globals)
    when one of the files ``sources`` changed since it was cached.

    numba stamps a cache with the source file of its own function only, not with the
    kernels of other files it compiled in: an edited ``kernels.py`` would otherwise leave
    the compiled loop of ``compiled.py`` with the old field. The stamp, a hash of the
    sources, is kept beside the cache (``<module>.sources``).
    """
    digest = hashlib.sha256(b"".join(Path(p).read_bytes() for p in sources)).hexdigest()
    kernels = [f for f in namespace.values() if isinstance(f, CPUDispatcher) and f._cache]
    if not kernels:
        return
    stamp = Path(kernels[0]._cache._cache_path) / f"{namespace['__name__']}.sources"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    for f in kernels:
        f._cache.flush()
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a cache we cannot write: numba recompiles in each process anyway
        pass


#: The kernel modules' files, for :func:`flush_stale`.
HERE = Path(__file__).parent
