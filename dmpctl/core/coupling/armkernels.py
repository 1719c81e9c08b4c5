r"""The arm's kinematics and the link-avoidance term, compiled (numba), one run at a time.

These kernels ARE :class:`dmpctl.core.coupling.links.LinkAvoidance` (its docstring has the
equations, Maciejewski and Klein 1985) and the arm's forward kinematics: the term's
``__call__`` loops them over runs and the compiled rollout (:mod:`.compiled`) calls them at
every RK4 stage. Imported only where they are evaluated.

The kinematics (``chain``, built from a URDF outside core: :mod:`dmpctl.robot.links`) is a
product along the tree, each joint's frame turned so that its axis is z::

    T_j = T_parent(j) C_j M_j(q_j)       (3 x 4 top rows; T_0 = [I 0])

``M_j`` a rotation about z (columns x, y mixed: ``x' = c x + s y``, ``y' = c y - s x``) or
a translation along it (``t' = t + q z``). A joint's origin and axis are columns 3 and 2 of
``T_parent C_j`` (before its own motion); a control point is ``T_j [p; 1]``, the end
effector ``T_j G``. ``chain = (parents (nj,), constants (nj, 4, 4), prismatic (nj,),
columns (nj,) the joint's index in q or -1 (held at rest), rest (nj,), driven (n,) the
driven joints' model ids, point_joints (m,), point_local (m, 4), ee_joint (1,),
ee_local (4, 4))``; model ids count from 1 (0 is the base).

The kernels that take the arm's and the workspace's tuples at every stage (``arm_field``,
``links_at``, ``_obstacles``, ``_servo``, ``_limits``, and ``frames`` and
``distance_rate``, which take the chain's) are inlined by numba (``inline="always"``) into
the one function that calls them per stage (:func:`dmpctl.core.coupling.compiled.
_acceleration`, itself inlined at the loop's one call): a compiled call counts a
reference to every array of its tuples on entry and exit (atomic operations), which took
38% of a rollout's samples under ``perf``. Inlined once, not at each RK4 stage, which
keeps the first compile of the arm's loop near what it was (about 35 s of CPU time here).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dmpctl.core.coupling.kernels import HERE, flush_stale, park_at


@numba.njit(cache=True, error_model="numpy", inline="always")
def frames(chain, q, before, origins, axes, points, ee):
    """The kinematics at ``q (n,)``: ``origins, axes (n, 3)``, ``points (m, 3)`` and
    ``ee (3, 4)`` (rotation, position), with ``before (nj + 1, 2, 3, 4)`` as work space
    (the frames before and after each joint's motion). Indexed in place, without views
    (each view costs a reference count in the loop)."""
    parents, constants, prismatic, columns, rest, driven, pjoints, plocal, ee_joint, G = chain
    before[0] = 0.0
    for i in range(3):
        before[0, 0, i, i] = before[0, 1, i, i] = 1.0
    for j in range(parents.shape[0]):
        pj = parents[j]
        for r in range(3):
            for c in range(4):
                b = (before[pj, 1, r, 0] * constants[j, 0, c]
                     + before[pj, 1, r, 1] * constants[j, 1, c]
                     + before[pj, 1, r, 2] * constants[j, 2, c]
                     + before[pj, 1, r, 3] * constants[j, 3, c])  # fmt: skip
                before[j + 1, 0, r, c] = before[j + 1, 1, r, c] = b
        qj = q[columns[j]] if columns[j] >= 0 else rest[j]
        if prismatic[j]:
            for r in range(3):
                before[j + 1, 1, r, 3] = before[j + 1, 0, r, 3] + qj * before[j + 1, 0, r, 2]
        else:
            cq, sq = math.cos(qj), math.sin(qj)
            for r in range(3):
                x, y = before[j + 1, 0, r, 0], before[j + 1, 0, r, 1]
                before[j + 1, 1, r, 0] = cq * x + sq * y
                before[j + 1, 1, r, 1] = cq * y - sq * x
    for k in range(driven.shape[0]):
        for r in range(3):
            origins[k, r] = before[driven[k], 0, r, 3]
            axes[k, r] = before[driven[k], 0, r, 2]
    for i in range(pjoints.shape[0]):
        pi = pjoints[i]
        for r in range(3):
            points[i, r] = (before[pi, 1, r, 0] * plocal[i, 0] + before[pi, 1, r, 1] * plocal[i, 1]
                            + before[pi, 1, r, 2] * plocal[i, 2]
                            + before[pi, 1, r, 3] * plocal[i, 3])  # fmt: skip
    e = ee_joint[0]
    for r in range(3):
        for c in range(4):
            ee[r, c] = (before[e, 1, r, 0] * G[0, c] + before[e, 1, r, 1] * G[1, c]
                        + before[e, 1, r, 2] * G[2, c] + before[e, 1, r, 3] * G[3, c])  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def frames_batch(chain, q):
    """:func:`frames` of ``q (R, n)``: origins, axes (R, n, 3), points (R, m, 3), ee (R, 3, 4)."""
    R, n = q.shape
    m = chain[6].shape[0]
    before = np.empty((chain[0].shape[0] + 1, 2, 3, 4))
    origins, axes = np.empty((R, n, 3)), np.empty((R, n, 3))
    points, ee = np.empty((R, m, 3)), np.empty((R, 3, 4))
    for r in range(R):
        frames(chain, q[r], before, origins[r], axes[r], points[r], ee[r])
    return origins, axes, points, ee


@numba.njit(cache=True, error_model="numpy")
def motion_row(axes, origins, k: int, p0: float, p1: float, p2: float, prismatic: bool, out):
    """Joint ``k``'s contribution to the velocity of the point ``p``: ``u_k`` (prismatic)
    or ``u_k x (p - o_k)`` into ``out (3,)`` (rows indexed, not sliced: a view costs a
    reference count)."""
    if prismatic:
        for i in range(3):
            out[i] = axes[k, i]
        return
    d0, d1, d2 = p0 - origins[k, 0], p1 - origins[k, 1], p2 - origins[k, 2]
    out[0] = axes[k, 1] * d2 - axes[k, 2] * d1
    out[1] = axes[k, 2] * d0 - axes[k, 0] * d2
    out[2] = axes[k, 0] * d1 - axes[k, 1] * d0


@numba.njit(cache=True, error_model="numpy")
def ee_jacobian(origins, axes, ee, ee_support, prismatic, J) -> None:
    """``J (6, n)``: the end effector's linear (rows 0-2) and angular (3-5) velocity."""
    row = np.empty(3)
    p0, p1, p2 = ee[0, 3], ee[1, 3], ee[2, 3]
    for k in range(origins.shape[0]):
        if ee_support[k]:
            motion_row(axes, origins, k, p0, p1, p2, prismatic[k], row)
        else:
            row[:] = 0.0
        for i in range(3):
            J[i, k] = row[i]
            J[3 + i, k] = axes[k, i] if ee_support[k] and not prismatic[k] else 0.0


@numba.njit(cache=True, error_model="numpy")
def gram_cholesky(J, damping: float, L, inv) -> None:
    """``L L^T = J J^T + damping^2 I`` of ``J (r, n)``: ``L (r, r)`` lower triangular (the
    matrix is symmetric positive definite for ``damping > 0``), ``inv (r,)`` the reciprocals
    of its diagonal (what the solves multiply by)."""
    r, n = J.shape
    for i in range(r):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += J[i, k] * J[j, k]
            if i == j:
                s += damping * damping
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(s)
                inv[i] = 1.0 / L[i, i]
            else:
                L[i, j] = s * inv[j]


@numba.njit(cache=True, error_model="numpy")
def gram_solve(L, inv, b, y, out) -> None:
    """``out = (L L^T)^-1 b`` (:func:`gram_cholesky`), ``b, out (r,)``; ``y (r,)`` work."""
    r = b.shape[0]
    for i in range(r):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s * inv[i]
    for i in range(r - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, r):
            s -= L[k, i] * out[k]
        out[i] = s * inv[i]


@numba.njit(cache=True, error_model="numpy")
def damped_pinv(J, damping: float, out) -> None:
    """``out (n, r) = J^T (J J^T + damping^2 I)^-1`` of ``J (r, n)``: row c of ``out`` is
    ``(J J^T + damping^2 I)^-1 J[:, c]`` (the matrix is symmetric)."""
    r, n = J.shape
    L, inv, y = np.empty((r, r)), np.empty(r), np.empty(r)
    gram_cholesky(J, damping, L, inv)
    column = np.empty(r)
    for c in range(n):
        for i in range(r):
            column[i] = J[i, c]
        gram_solve(L, inv, column, y, out[c])


@numba.njit(cache=True, error_model="numpy")
def point_distances(points, point_radii, centers, radii, out) -> None:
    """``out (m, k)``: every control point's sphere to every obstacle's surface."""
    for i in range(points.shape[0]):
        for j in range(centers.shape[0]):
            d0 = points[i, 0] - centers[j, 0]
            d1 = points[i, 1] - centers[j, 1]
            d2 = points[i, 2] - centers[j, 2]
            out[i, j] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[j] - point_radii[i]


@numba.njit(cache=True, error_model="numpy")
def point_distances_batch(chain, q, point_radii, centers, radii):
    """:func:`point_distances` at every configuration ``q (R, n)``: (R, m, k)."""
    _, _, points, _ = frames_batch(chain, q)
    out = np.empty((q.shape[0], points.shape[1], centers.shape[0]))
    for r in range(q.shape[0]):
        point_distances(points[r], point_radii, centers, radii, out[r])
    return out


@numba.njit(cache=True, error_model="numpy")
def workspace(arm):
    """Work arrays for :func:`links_at` of ``arm``: the frames (before/after each joint),
    origins, axes, points, ee; J, B^T = (L^-1 J)^T, N; distances (m, k); four (n,)
    vectors, one (3,) row; dq and acc (n,); the Cholesky factor L (6, 6) of ``J J^T +
    lambda^2 I`` and its diagonal's reciprocals (6,); the servo's reference (12,) and three
    (6,) vectors."""
    chain, obstacles = arm[0], arm[2]
    nj, n, m, k = chain[0].shape[0], chain[5].shape[0], chain[6].shape[0], obstacles[0].shape[0]
    mats = (np.empty((nj + 1, 2, 3, 4)), np.empty((n, 3)), np.empty((n, 3)), np.empty((m, 3)))
    more = (np.empty((3, 4)), np.empty((6, n)), np.empty((n, 6)), np.empty((n, n)))
    vectors = (np.empty((m, k)), np.empty(n), np.empty(n), np.empty(n), np.empty(3))
    servo = (np.empty((6, 6)), np.empty(6), np.empty(12), np.empty(6), np.empty(6), np.empty(6))
    return mats + more + vectors + (np.empty(n), np.empty(n)) + servo


@numba.njit(cache=True, error_model="numpy")
def _null_projector(J, L, inv, Bt, N) -> None:
    """``N = I - J^+ J = I - B^T B``, ``B = L^-1 J`` (``J^+ = J^T (L L^T)^-1``,
    :func:`gram_cholesky`); ``Bt (n, r)`` receives ``B^T``. Symmetric by construction."""
    r, n = J.shape
    for c in range(n):
        for i in range(r):
            s = J[i, c]
            for k in range(i):
                s -= L[i, k] * Bt[c, k]
            Bt[c, i] = s * inv[i]
    for i in range(n):
        for j in range(i + 1):
            s = 0.0
            for k in range(r):
                s += Bt[i, k] * Bt[j, k]
            N[i, j] = N[j, i] = (1.0 if i == j else 0.0) - s


@numba.njit(cache=True, error_model="numpy", inline="always")
def distance_rate(layout, origins, axes, points, dist, centers, j: int, row, Jn) -> float:
    """The nearest control point's distance ``d`` to obstacle ``j`` (returned) and the rate
    of that distance ``J_n = n^T J_c`` into ``Jn (n,)``, ``n`` the outward normal."""
    _, support, _, prismatic = layout
    i, best = 0, dist[0, j]  # np.argmin of column j (the first minimum; a NaN is one)
    for c in range(1, dist.shape[0]):
        if best != best:
            break
        if dist[c, j] < best or dist[c, j] != dist[c, j]:
            i, best = c, dist[c, j]
    p0, p1, p2 = points[i, 0], points[i, 1], points[i, 2]
    n0, n1, n2 = p0 - centers[j, 0], p1 - centers[j, 1], p2 - centers[j, 2]
    length = max(math.sqrt(n0 * n0 + n1 * n1 + n2 * n2), 1e-12)
    n0, n1, n2 = n0 / length, n1 / length, n2 / length
    for k in range(Jn.shape[0]):
        if support[i, k]:
            motion_row(axes, origins, k, p0, p1, p2, prismatic[k], row)
            Jn[k] = row[0] * n0 + row[1] * n1 + row[2] * n2
        else:
            Jn[k] = 0.0
    return dist[i, j]


@numba.njit(cache=True, error_model="numpy")
def null_push(Jn, N, a: float, mu: float, gain: float, rN, out) -> None:
    """Add ``gain (J_n N)^+ a = gain N J_n^T a / (J_n N J_n^T + mu^2)`` to ``out (n,)``
    (``N`` symmetric; ``rN (n,)`` work space)."""
    n = Jn.shape[0]
    s_null = 0.0
    for c in range(n):
        s = 0.0
        for k in range(n):
            s += Jn[k] * N[k, c]
        rN[c] = s
        s_null += s * s
    g = a / (s_null + mu * mu)
    for c in range(n):
        out[c] += gain * (rN[c] * g)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _obstacles(arm, ws, dq, acc) -> float:
    """Add the obstacles' joint accelerations (the secondary task) to ``acc (n,)``;
    returns the hand-over ``h = max_j h_j``, or -1 when no point is within the margin
    (then ``N = I - J^+ J`` in ``ws`` is not computed)."""
    layout, (centers, radii), params = arm[1], arm[2], arm[3]
    margin, w, mu, crit = params[0], params[1], params[4], params[5]
    origins, axes, points, J, Bt, N, dist = ws[1], ws[2], ws[3], ws[5], ws[6], ws[7], ws[8]
    Jn, rN, row = ws[9], ws[10], ws[12]
    point_distances(points, layout[0], centers, radii, dist)
    if dist.size == 0 or dist.min() >= margin:
        return -1.0  # no point within the margin (and N not needed)
    _null_projector(J, ws[15], ws[16], Bt, N)
    n, handover, dc = dq.shape[0], 0.0, crit * margin
    for j in range(centers.shape[0]):
        d = distance_rate(layout, origins, axes, points, dist, centers, j, row, Jn)
        inside = max(margin - d, 0.0)
        if inside == 0.0:
            continue  # a = 0: nothing to add, and h = 0 (d >= margin > d_c)
        speed = 0.0
        for k in range(n):
            speed += Jn[k] * dq[k]
        a = w * w * inside + 2.0 * w * max(-speed, 0.0) * min(1.0, 4.0 * inside / margin)
        h = min(max((dc - d) / dc, 0.0), 1.0) if dc > 0 else 0.0
        handover = max(handover, h)
        null_push(Jn, N, a, mu, 1.0 - h, rN, acc)
        s_full = 0.0
        for c in range(n):
            s_full += Jn[c] * Jn[c]
        g_full = a / (s_full + mu * mu)
        for c in range(n):
            acc[c] += h * (Jn[c] * g_full)
    return handover


@numba.njit(cache=True, error_model="numpy")
def _reference(ref, run: int, t: float, dt: float, e, de) -> None:
    """The unperturbed pose and twist at time ``t`` (linear between samples, held past the
    end): ``e = [p_r; R_r (flattened)]`` (12,), ``de = [v_r; w_r]`` (6,)."""
    position, rotation, velocity, omega = ref
    n_t = position.shape[1]
    s = min(max(t / dt, 0.0), n_t - 1.0)
    i = min(int(s), n_t - 2)
    f = s - i
    lo, hi = (1.0, 0.0) if f < 1e-9 else (1.0 - f, f)
    j = i if f < 1e-9 else i + 1
    for c in range(3):
        e[c] = lo * position[run, i, c] + hi * position[run, j, c] if hi else position[run, i, c]
        de[c] = lo * velocity[run, i, c] + hi * velocity[run, j, c] if hi else velocity[run, i, c]
        de[3 + c] = lo * omega[run, i, c] + hi * omega[run, j, c] if hi else omega[run, i, c]
        for r in range(3):
            a, b = rotation[run, i, c, r], rotation[run, j, c, r]
            e[3 + 3 * c + r] = lo * a + hi * b if hi else a


@numba.njit(cache=True, error_model="numpy", inline="always")
def _servo(arm, ws, dq, run: int, t: float, gain: float, acc) -> None:
    """Add ``gain J^+ a_e = gain J^T (J J^T + lambda^2 I)^-1 a_e`` (the primary task,
    closed-loop IK on the reference) to ``acc`` (``ws``: the Cholesky factor of
    :func:`links_at`)."""
    params, ref = arm[3], arm[4]
    k = params[2]
    ee, J, L, inv = ws[4], ws[5], ws[15], ws[16]
    ref_e, de, err, y = ws[17], ws[18], ws[19], ws[20]
    _reference(ref, run, t, params[7], ref_e, de)
    for c in range(3):
        err[c] = ref_e[c] - ee[c, 3]
    # e_rot = 1/2 sum_i r_i x r_ref,i (r_i the rotations' columns)
    for c in range(3):
        err[3 + c] = 0.0
    for i in range(3):
        a0, a1, a2 = ee[0, i], ee[1, i], ee[2, i]
        b0, b1, b2 = ref_e[3 + i], ref_e[6 + i], ref_e[9 + i]
        err[3] += a1 * b2 - a2 * b1
        err[4] += a2 * b0 - a0 * b2
        err[5] += a0 * b1 - a1 * b0
    for c in range(3):
        err[3 + c] *= 0.5
    for i in range(6):
        s = 0.0
        for kk in range(dq.shape[0]):
            s += J[i, kk] * dq[kk]
        de[i] = k * k * err[i] + 2.0 * k * (de[i] - s)
    gram_solve(L, inv, de, y, err)  # err = (J J^T + lambda^2 I)^-1 a_e
    for c in range(dq.shape[0]):
        s = 0.0
        for i in range(6):
            s += J[i, c] * err[i]
        acc[c] += gain * s


@numba.njit(cache=True, error_model="numpy", inline="always")
def _limits(arm, ws, q, dq, have_n: bool, acc) -> None:
    """Add the joint limits' secondary tasks to ``acc``: per joint k inside a band ``b > 0``
    at its limits ``[lo, hi]``, depths ``d_lo = max(lo + b - q, 0)``, ``d_hi = max(q - hi +
    b, 0)`` and the wanted joint acceleration (the obstacles' spring and approach damper)::

        g = w_l^2 (d_lo - d_hi) + 2 w_l (max(-dq, 0) min(1, 4 d_lo / b)
                                        - max(dq, 0) min(1, 4 d_hi / b)),

    reached in the null space as for an obstacle: ``(e_k^T N)^+ g = N e_k g / (N_kk +
    mu^2)`` (:func:`null_push` with ``J_n = e_k``), so the tool's course is kept."""
    lower, upper, band = arm[5]
    wl, mu = arm[3][9], arm[3][4]
    J, Bt, N, e, work = ws[5], ws[6], ws[7], ws[9], ws[11]
    n = q.shape[0]
    for k in range(n):
        b = band[k]
        if b <= 0.0:
            continue
        d_lo, d_hi = max(lower[k] + b - q[k], 0.0), max(q[k] - upper[k] + b, 0.0)
        if d_lo == 0.0 and d_hi == 0.0:
            continue
        if not have_n:
            _null_projector(J, ws[15], ws[16], Bt, N)
            have_n = True
        fade_lo, fade_hi = min(1.0, 4.0 * d_lo / b), min(1.0, 4.0 * d_hi / b)
        damp = max(-dq[k], 0.0) * fade_lo - max(dq[k], 0.0) * fade_hi
        e[:] = 0.0
        e[k] = 1.0
        null_push(e, N, wl * wl * (d_lo - d_hi) + 2.0 * wl * damp, mu, 1.0, work, acc)


@numba.njit(cache=True, error_model="numpy", inline="always")
def links_at(x, v, t, run: int, arm, ws, out) -> None:
    """Add the link-avoidance term ``phi (n,)`` at joints ``x`` and scaled velocities ``v``
    (n,), time ``t`` seconds, of run ``run`` (its reference), to ``out`` (the equations of
    :class:`dmpctl.core.coupling.links.LinkAvoidance`)."""
    chain, (_, _, ee_support, prismatic), params = arm[0], arm[1], arm[3]
    before, origins, axes, points, ee, J = ws[:6]
    tau = params[6]
    n = x.shape[0]
    dq, acc = ws[13], ws[14]
    for k in range(n):
        dq[k] = v[k] / tau
        acc[k] = 0.0
    frames(chain, x, before, origins, axes, points, ee)
    ee_jacobian(origins, axes, ee, ee_support, prismatic, J)
    gram_cholesky(J, params[3], ws[15], ws[16])  # J^+ = J^T (L L^T)^-1, where needed
    handover = _obstacles(arm, ws, dq, acc)
    have_n = handover >= 0.0
    if params[8] > 0.0:
        _servo(arm, ws, dq, run, t, 1.0 - max(handover, 0.0), acc)
    _limits(arm, ws, x, dq, have_n, acc)
    for k in range(n):
        out[k] += acc[k] * (tau * tau)


@numba.njit(cache=True, error_model="numpy")
def tool_at(x, v, t, arm, ws, out) -> None:
    """Add the end-effector-only term ``J_p^+ phi_park(p, J_p v)`` to ``out (n,)``
    (:class:`dmpctl.core.coupling.links.ToolField`: the Park field on the tool point ``p``,
    ``J_p`` its positional Jacobian, damped)."""
    chain, (_, _, ee_support, prismatic), (centers, radii), params = arm[0], arm[1], arm[2], arm[3]
    before, origins, axes, points, ee, J = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    n = x.shape[0]
    frames(chain, x, before, origins, axes, points, ee)
    ee_jacobian(origins, axes, ee, ee_support, prismatic, J)
    Jpos = J[:3].copy()
    p, pv = ee[:, 3].copy(), np.zeros(3)
    for i in range(3):
        for k in range(n):
            pv[i] += Jpos[i, k] * v[k]
    phi = np.zeros(3)
    lam, beta, eps, tau = params[10], params[11], params[12], params[6]
    work = np.empty((4, 3))
    park_at(p, pv, t, centers, np.zeros_like(centers), radii, lam, beta, eps, tau, work, phi)
    pinv = np.empty((n, 3))
    damped_pinv(Jpos, params[3], pinv)
    for k in range(n):
        out[k] += pinv[k, 0] * phi[0] + pinv[k, 1] * phi[1] + pinv[k, 2] * phi[2]


@numba.njit(cache=True, error_model="numpy", inline="always")
def arm_field(x, v, t, run: int, arm, ws, out) -> None:
    """Add the arm term of ``arm`` (kind ``params[13]``: 0 none, 1 links, 2 tool) to ``out``."""
    kind = arm[3][13]
    if kind == 1.0:
        links_at(x, v, t, run, arm, ws, out)
    elif kind == 2.0:
        tool_at(x, v, t, arm, ws, out)


@numba.njit(cache=True, error_model="numpy")
def arm_field_batch(x, v, t, arm):
    """:func:`arm_field` at each of R states ``x, v (R, n)`` (run r, reference r): (R, n)."""
    out = np.zeros(x.shape)
    ws = workspace(arm)
    for r in range(x.shape[0]):
        arm_field(x[r], v[r], t, r, arm, ws, out[r])
    return out


@numba.njit(cache=True, error_model="numpy")
def clearing_step(chain, layout, centers, radii, q, N, margin, gain, mu):
    """``sum_j (J_n,j N)^+ gain max(m - d_j, 0)`` (n,) at ``q (n,)``: the null-space step
    that moves every control point within the margin ``m`` out (:mod:`dmpctl.robot.ik`)."""
    n, m, k = q.shape[0], chain[6].shape[0], centers.shape[0]
    before = np.empty((chain[0].shape[0] + 1, 2, 3, 4))
    origins, axes, points = np.empty((n, 3)), np.empty((n, 3)), np.empty((m, 3))
    ee = np.empty((3, 4))
    frames(chain, q, before, origins, axes, points, ee)
    dist = np.empty((m, k))
    point_distances(points, layout[0], centers, radii, dist)
    out, row, Jn, rN = np.zeros(n), np.empty(3), np.empty(n), np.empty(n)
    for j in range(k):
        d = distance_rate(layout, origins, axes, points, dist, centers, j, row, Jn)
        if d < margin:
            null_push(Jn, N, gain * (margin - d), mu, 1.0, rN, out)
    return out


@numba.njit(cache=True, error_model="numpy")
def ee_jacobians_batch(chain, ee_support, prismatic, q):
    """:func:`frames_batch` at ``q (R, n)`` and the end effector's Jacobians ``J (R, 6, n)``."""
    origins, axes, points, ee = frames_batch(chain, q)
    J = np.empty((q.shape[0], 6, q.shape[1]))
    for r in range(q.shape[0]):
        ee_jacobian(origins[r], axes[r], ee[r], ee_support, prismatic, J[r])
    return origins, axes, points, ee, J


@numba.njit(cache=True, error_model="numpy")
def ee_motion_batch(chain, ee_support, prismatic, q, dq):
    """The end effector's pose and twist at configurations and joint velocities ``q, dq
    (R, n)``: positions (R, 3), rotations (R, 3, 3), linear and angular velocities ``J dq``
    (R, 3) each (:func:`frames`, :func:`ee_jacobian`; give ``chain`` without control
    points, they are not needed)."""
    R, n = q.shape
    before = np.empty((chain[0].shape[0] + 1, 2, 3, 4))
    origins, axes, points = np.empty((n, 3)), np.empty((n, 3)), np.empty((chain[6].shape[0], 3))
    ee, J = np.empty((3, 4)), np.empty((6, n))
    position, rotation = np.empty((R, 3)), np.empty((R, 3, 3))
    velocity, omega = np.empty((R, 3)), np.empty((R, 3))
    for r in range(R):
        frames(chain, q[r], before, origins, axes, points, ee)
        ee_jacobian(origins, axes, ee, ee_support, prismatic, J)
        for i in range(3):
            position[r, i] = ee[i, 3]
            for c in range(3):
                rotation[r, i, c] = ee[i, c]
            lin, ang = 0.0, 0.0
            for k in range(n):
                lin += J[i, k] * dq[r, k]
                ang += J[3 + i, k] * dq[r, k]
            velocity[r, i], omega[r, i] = lin, ang
    return position, rotation, velocity, omega


@numba.njit(cache=True, error_model="numpy")
def damped_pinv_batch(J, damping):
    """:func:`damped_pinv` of each ``J (R, r, n)``: (R, n, r)."""
    out = np.empty((J.shape[0], J.shape[2], J.shape[1]))
    for i in range(J.shape[0]):
        damped_pinv(J[i], damping, out[i])
    return out


flush_stale(globals(), tuple(HERE / name for name in ("kernels.py", "armkernels.py")))
