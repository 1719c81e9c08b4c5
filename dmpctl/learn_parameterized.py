"""Learning a parameterized primitive: one DMP per demonstration and the regression over them.

The per-demonstration DMPs are the discrete kind's own (:func:`dmpctl.learning.fit`
with ``kind = discrete``); the queries are the demonstrations' goals (their
dimensions ``query``, default all) or rows of a query file; the regression's
hyperparameters are fitted here, once: a Gaussian process's by scikit-learn
(imported in :func:`fit_gaussian_process` only), a locally weighted regression's
bandwidth by leave-one-out. Rolling out needs numpy only
(:mod:`dmpctl.core.parameterized`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, UsageError
from dmpctl.learning import Learned, LearnOptions, as_learned, fit

#: Bounds of the fitted hyperparameters (standardized queries, scaled residuals). A length
#: scale is at least the demonstrations' median spacing (nearest neighbours): shorter, the
#: regression would know nothing between two demonstrations and call their differences noise.
CONSTANT_BOUNDS = (1e-3, 1e3)
LENGTH_SCALE_MAX = 1e2
NOISE_BOUNDS = (1e-8, 1.0)
RESTARTS = 8


@dataclass(frozen=True)
class QuerySpec:
    """What a demonstration's query is.

    dims : the goal's dimensions that vary (None: all of them), or
    file : a CSV file with a header of task parameter names and one row per
        demonstration, in the order the demonstrations are read;
    method : ``gp`` (Gaussian process) or ``lwr`` (locally weighted regression).
    """

    dims: tuple[str, ...] | None = None
    file: str | None = None
    method: str = "gp"


def read_query_file(path: str, n_demos: int) -> tuple[tuple[str, ...], np.ndarray]:
    """``(names, queries (n_demos, n_query))`` from a query file; DataError names the line."""
    import csv

    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = [
                (i + 1, r)
                for i, r in enumerate(csv.reader(fh))
                if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")
            ]
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise DataError(f"{path}: cannot read the query file ({e})") from None
    if not rows:
        raise DataError(f"{path}: no queries in the file")
    names = tuple(c.strip() for c in rows[0][1])
    if len(set(names)) != len(names) or not all(names):
        raise DataError(f"{path}: line {rows[0][0]}: the header must name each query once")
    values = []
    for line, row in rows[1:]:
        if len(row) != len(names):
            raise DataError(f"{path}: line {line}: expected {len(names)} values, got {len(row)}")
        try:
            values.append([float(c) for c in row])
        except ValueError:
            raise DataError(f"{path}: line {line}: not a number in {row!r}") from None
        if not np.isfinite(values[-1]).all():
            raise DataError(f"{path}: line {line}: values must be finite")
    if len(values) != n_demos:
        raise DataError(
            f"{path}: {len(values)} queries for {n_demos} demonstrations "
            "(one row per demonstration)"
        )
    return names, np.array(values, dtype=float)


def demo_queries(demos: Sequence[Demo], spec: QuerySpec) -> tuple[tuple[str, ...], np.ndarray, str]:
    """``(query names, queries (N, n_query), source)`` of ``demos`` by ``spec``."""
    if spec.file is not None:
        if spec.dims is not None:
            raise UsageError("give query dimensions or a query file, not both")
        names, q = read_query_file(spec.file, len(demos))
        return names, q, "parameters"
    dims = demos[0].names
    names = dims if spec.dims is None else tuple(spec.dims)
    unknown = [n for n in names if n not in dims]
    if unknown:
        raise UsageError(f"query: unknown dimension {unknown[0]!r} (dimensions: {', '.join(dims)})")
    idx = [dims.index(n) for n in names]
    return names, np.array([np.asarray(d.y[-1], dtype=float)[idx] for d in demos]), "goal"


def fit_gaussian_process(u: np.ndarray, residual: np.ndarray):
    """The Gaussian process's hyperparameters fitted on ``(u, residual)`` by scikit-learn.

    ``C * RBF(l per query dimension) + White``, maximum marginal likelihood (length
    scales from the demonstrations' median spacing up) with
    :data:`RESTARTS` seeded restarts (the same hyperparameters on every run).
    Returns ``(GaussianProcess, the fitted GaussianProcessRegressor)``; the
    hyperparameters are kept to 6 significant digits.
    """
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    from dmpctl.core.parameterized.regression import JITTER, GaussianProcess

    d = np.linalg.norm(u[:, None] - u[None], axis=2) + np.diag(np.full(u.shape[0], np.inf))
    shortest = float(np.median(d.min(axis=1)))
    rbf = RBF(np.full(u.shape[1], max(1.0, shortest)), (shortest, LENGTH_SCALE_MAX))
    kernel = ConstantKernel(1.0, CONSTANT_BOUNDS) * rbf + WhiteKernel(1e-3, NOISE_BOUNDS)
    gpr = GaussianProcessRegressor(
        kernel, alpha=JITTER, normalize_y=False, n_restarts_optimizer=RESTARTS, random_state=0
    )
    import warnings

    with warnings.catch_warnings():  # a bound reached is a result here, not a problem
        warnings.simplefilter("ignore")
        gpr.fit(u, residual)
    k = gpr.kernel_
    # to 6 significant digits: finer than the optimizer's tolerance means, but coarse
    # enough that a rebuild on another BLAS stores the same values (what is stored is
    # what predicts: the rollout uses these numbers, not the optimizer's)
    model = GaussianProcess(
        float(f"{k.k1.k1.constant_value:.6g}"),
        np.array([float(f"{v:.6g}") for v in np.atleast_1d(k.k1.k2.length_scale)]),
        float(f"{k.k2.noise_level:.6g}"),
    )
    return model, gpr


def trajectory_measure(dmps) -> np.ndarray:
    """``T`` (m, m'): residuals ``R`` (N, m) as the trajectory deviations they cause, ``R @ T``.

    The regression's outputs are weights, for gated DMPs the Pastor signal's
    weights, a log duration, a start, a goal and a start velocity
    (:func:`~dmpctl.core.parameterized.outputs_of`); compared as they are, the
    weights of neighbouring kernels, which vary from one demonstration to the
    next in opposite directions and move the trajectory little, would drown the
    shape's trend with the query. Positions are linear in the weights,
    ``x(t) = Phi(t) [w; w_p]`` (per dimension, at fixed start and goal), so the
    weights count as ``|Phi [w; w_p]| / sqrt(n_samples)`` (through ``Phi = Q Rq``,
    ``Rq`` measures them), a log duration as the movement's extent times it, the
    start and goal as they are, a start velocity times the duration: each in
    metres (or the dimensions' unit) of trajectory. ``Phi`` comes from rolling out
    the first demonstration's DMP with one kernel's weight (or ``w_p``) at a time
    (the discrete kind's own rollout).
    """
    from dmpctl.core.primitive import RolloutRequest

    d0 = dmps[0]
    nk, nd = d0.basis_weights.shape  # the kernels', then the tail signals'
    gated = d0.pastor_weights is not None
    tau = float(np.median([d.tau for d in dmps]))
    zero = np.zeros(nd)
    base = replace(
        d0.with_basis_weights(np.zeros((nk, nd))),
        pastor_weights=zero if gated else None,
        x0=zero,
        goal=np.ones(nd),
        v0=zero,
    )
    request = RolloutRequest(duration=tau)
    x_rest = base.rollout(request).traj.x[:, 0]
    eye = np.eye(nk)
    units = [base.with_basis_weights(eye[:, k : k + 1].repeat(nd, axis=1)) for k in range(nk)]
    if gated:
        units.append(replace(base, pastor_weights=np.ones(nd)))
    phi = np.column_stack([u.rollout(request).traj.x[:, 0] - x_rest for u in units])
    rq = np.linalg.qr(phi, mode="r") / np.sqrt(phi.shape[0])
    extent = float(np.max([np.abs(d.goal - d.x0).max() for d in dmps]))
    lo = nk * nd + (nd if gated else 0)  # the log duration's column
    m = lo + 1 + 3 * nd
    t = np.zeros((m, m))
    for d in range(nd):  # weights (k, d) are stored k-major: column k * nd + d; w_p[d] after
        idx = np.arange(nk) * nd + d
        if gated:
            idx = np.append(idx, nk * nd + d)
        t[np.ix_(idx, idx)] = rq.T
    t[lo, lo] = max(extent, 1e-12)
    t[lo + 1 : lo + 1 + 2 * nd, lo + 1 : lo + 1 + 2 * nd] = np.eye(2 * nd)
    t[lo + 1 + 2 * nd :, lo + 1 + 2 * nd :] = tau * np.eye(nd)
    return t


def fit_parameterized(demos: Sequence[Demo], opts: LearnOptions, spec: QuerySpec):
    """The :class:`~dmpctl.core.parameterized.ParameterizedDMP` of ``demos`` (one DMP each).

    The hyperparameters are fitted on the residuals measured as trajectory
    deviations (:func:`trajectory_measure`), scaled to unit root mean square.
    """
    from dmpctl.core.parameterized import ParameterizedDMP, outputs_of
    from dmpctl.core.parameterized.regression import check_method, choose_bandwidth, standardize

    check_method(spec.method)
    if len(demos) < 2:
        raise UsageError(
            f"a parameterized primitive needs at least 2 demonstrations, got {len(demos)}"
        )
    from dmpctl.core.discrete.model import DMP
    from dmpctl.learning import resolve_kind

    kind = resolve_kind(demos, opts)
    if kind != DMP.kind:
        raise UsageError(f"parameterized primitives are made of discrete DMPs, not {kind} ones")
    names, queries, source = demo_queries(demos, spec)
    one = replace(opts, kind=DMP.kind)
    dmps = tuple(fit([d], one) for d in demos)
    data = standardize(queries, outputs_of(dmps), names)
    measured = data.residual @ trajectory_measure(dmps)
    rms = float(np.sqrt(np.mean(measured**2)))
    data = replace(data, residual=measured / (rms if rms > 0 else 1.0))
    if spec.method == "gp":
        model, _ = fit_gaussian_process(data.u, data.residual)
    else:
        model = choose_bandwidth(data)
    return ParameterizedDMP(dmps, queries, names, source, model)


def learned_parameterized(
    name: str, demos: Sequence[Demo], opts: LearnOptions, spec: QuerySpec, *, tags=(), created=""
) -> Learned:
    """Fit, measure and wrap one parameterized primitive as a library record.

    Each demonstration keeps its query in its ``meta`` for the fit's quality
    (the reproduction of each demonstration by the regression at its query).
    """
    prim = fit_parameterized(demos, opts, spec)
    tagged = [
        replace(d, meta={**d.meta, "query": dict(zip(prim.query_names, q.tolist(), strict=True))})
        for d, q in zip(demos, prim.queries, strict=True)
    ]
    options = {
        **opts.record_options(),
        "parameterized": True,
        "query_regression": spec.method,
        **({"query": list(spec.dims)} if spec.dims else {}),
        **({"query_file": spec.file} if spec.file else {}),
    }
    return as_learned(name, prim, tagged, options, tags=tags, created=created)
