"""A primitive parameterized by its task: one DMP per demonstration and a regression over them.

Ude, Gams, Asfour and Morimoto (2010), "Task-specific generalization of discrete
and periodic dynamic movement primitives": every demonstration ``i`` has its own
discrete DMP (weights ``w_i``, with its tail signals' if its gate has them, for a gated
DMP the Pastor signal's weights ``w_p,i``,
duration ``tau_i``, start ``x0_i``, goal ``g_i``, start velocity ``v0_i``) and the query
``q_i`` it was demonstrated for (its goal, or named task parameters). A new query ``q*``
gets parameters of its own::

    (w*, w_p*, log tau*, x0*, g*, v0*) = regression(q*)   (dmpctl.core.parameterized.regression)

Everything else in the demonstrations' DMPs (kernels, gains, alpha, gate, formulation,
dimensions, units, regression) must be the same in all of them and is stored once;
``dt``, the demonstration's sample interval, is stored per demonstration and the
predicted DMP's is their median.

and the DMP with them is rolled out through the discrete kind's own interface
(:class:`dmpctl.core.discrete.model.DMP`): the shape follows the demonstrations
near the query instead of one average shape bent toward the goal. When the
query is the goal, a goal given to a rollout is the query (its query
dimensions) and is reached as given.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from dmpctl.core.discrete.model import DMP
from dmpctl.core.mapping import MappingReader
from dmpctl.core.options import RolloutOption
from dmpctl.core.parameterized.options import ROLLOUT_OPTIONS
from dmpctl.core.parameterized.regression import (
    METHODS,
    GaussianProcess,
    LocallyWeighted,
    Posterior,
    standardize,
)
from dmpctl.core.primitive import (
    BatchRequest,
    BatchRollout,
    Rollout,
    RolloutRequest,
    check_options,
)
from dmpctl.core.trajectory import BatchTrajectory
from dmpctl.core.validation import check_batch, check_vector, finite_rollout
from dmpctl.errors import DataError, DmpctlWarning, UsageError

#: Version 2 stacks ``pastor_weights`` and ``dt`` per demonstration (gated discrete DMPs);
#: version 1 stored them once, from the first demonstration, and is refused (relearn).
MAPPING_VERSION = 2
#: The discrete mapping's keys that differ per demonstration (stored with a leading demo axis);
#: ``pastor_weights`` only in gated (version-2) ones, ``tail_weights`` in those with tail
#: signals (version 3). All other keys must be equal in all demos.
PER_DEMO = ("weights", "pastor_weights", "tail_weights", "x0", "goal", "v0", "tau", "dt")
#: Where the query comes from: the goal's dimensions, or task parameters named per demo.
SOURCES = ("goal", "parameters")
#: A query past the demonstrated range by more than this fraction of it is outside it.
RANGE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Prediction:
    """The regression at n queries: the DMPs' parameters and how far the queries are from data.

    weights (n, n_kernels + n_tails, n_dims) (the DMPs' ``basis_weights``); pastor_weights
    (n, n_dims), or None for ungated DMPs;
    tau, std, nearest (n,); x0, goal, v0 (n, n_dims);
    outside (n,) bool: some query dimension lies outside the demonstrated range.
    (``std`` is NaN for a regression without variance: locally weighted.)
    """

    weights: np.ndarray
    pastor_weights: np.ndarray | None
    tau: np.ndarray
    x0: np.ndarray
    goal: np.ndarray
    v0: np.ndarray
    std: np.ndarray
    nearest: np.ndarray
    outside: np.ndarray

    def info(self, i: int) -> dict[str, Any]:
        return {
            "nearest_demo_distance": float(self.nearest[i]),
            "predicted_std": None if np.isnan(self.std[i]) else float(self.std[i]),
            "outside_range": bool(self.outside[i]),
        }


@dataclass(frozen=True)
class ParameterizedDMP:
    """Discrete DMPs of N demonstrations and the regression from their queries.

    Parameters
    ----------
    demos : tuple of DMP, length N
        One per demonstration, sharing everything but :data:`PER_DEMO` (kernels, gains,
        alpha, gate, formulation, dimensions, units, regression).
    queries : array, shape (N, n_query)
    query_names : tuple of str, length n_query
    source : {"goal", "parameters"}
        ``goal``: the queries are the goals' dimensions ``query_names``.
    model : GaussianProcess or LocallyWeighted
        The regression's fitted hyperparameters.
    """

    kind: ClassVar[str] = "parameterized"
    rollout_options: ClassVar[tuple[RolloutOption, ...]] = ROLLOUT_OPTIONS

    demos: tuple[DMP, ...]
    queries: np.ndarray
    query_names: tuple[str, ...]
    source: str
    model: GaussianProcess | LocallyWeighted
    _posterior: Posterior | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        first = self.demos[0]
        n_q = len(self.query_names)
        if self.queries.shape != (len(self.demos), n_q):
            raise DataError(
                f"queries must have shape ({len(self.demos)}, {n_q}) (one per demonstration), "
                f"got {self.queries.shape}"
            )
        if isinstance(self.model, GaussianProcess) and self.model.length_scales.shape != (n_q,):
            raise DataError(f"gp_length_scales must have {n_q} entries, one per query dimension")
        if self.source not in SOURCES:
            raise DataError(f"unknown query source {self.source!r} (known: {', '.join(SOURCES)})")
        check_shared(self.demos)
        if self.source == "goal":
            missing = [n for n in self.query_names if n not in first.names]
            if missing:
                raise UsageError(f"query: unknown dimension {missing[0]!r}")
        data = standardize(self.queries, outputs_of(self.demos), self.query_names)
        object.__setattr__(self, "_posterior", Posterior(data, self.model))

    # -- the regression -------------------------------------------------------------------

    @property
    def gated(self) -> bool:
        """Whether the DMPs are gated (version 2: they have ``pastor_weights``)."""
        return self.demos[0].pastor_weights is not None

    @property
    def blocks(self) -> tuple[int, ...]:
        """The sizes of :func:`outputs_of`'s parts: weights, Pastor weights, log tau, x0,
        goal, v0 (the Pastor weights' part is empty for ungated DMPs)."""
        d = self.demos[0]
        n_p = d.n_dims if self.gated else 0
        return (d.basis_weights.size, n_p, 1, d.n_dims, d.n_dims, d.n_dims)

    @property
    def query_dims(self) -> np.ndarray:
        """The goal's dimensions that are the query (``source == "goal"``)."""
        return np.array([self.names.index(n) for n in self.query_names], dtype=int)

    @property
    def query(self) -> np.ndarray:
        """The default query (n_query,): the middle of the demonstrated ones (their mean)."""
        return self.queries.mean(axis=0)

    def predict(self, queries: np.ndarray) -> Prediction:
        """The regression's parameters at ``queries`` (n, n_query)."""
        q = np.atleast_2d(np.asarray(queries, dtype=float))
        y, std = self._posterior.predict(q)
        d = self.demos[0]
        nk, nd = d.basis_weights.shape
        parts = np.split(y, np.cumsum(self.blocks)[:-1], axis=1)
        goal = parts[4]
        if self.source == "goal":  # the goal is the query: reached as asked
            goal[:, self.query_dims] = q
        dist = np.linalg.norm(q[:, None, :] - self.queries[None], axis=2).min(axis=1)
        lo, hi = self.queries.min(axis=0), self.queries.max(axis=0)
        tol = RANGE_TOLERANCE * (hi - lo)
        outside = ((q < lo - tol) | (q > hi + tol)).any(axis=1)
        return Prediction(
            weights=parts[0].reshape(-1, nk, nd),
            pastor_weights=parts[1] if self.gated else None,
            tau=np.exp(parts[2][:, 0]),
            x0=parts[3],
            goal=goal,
            v0=parts[5],
            std=std,
            nearest=dist,
            outside=outside,
        )

    def dmp(self, p: Prediction, i: int = 0) -> DMP:
        """The discrete DMP of prediction ``i``: the demonstrations' shared fields, the
        predicted parameters and the median sample interval."""
        return replace(
            self.demos[0].with_basis_weights(p.weights[i]),
            pastor_weights=None if p.pastor_weights is None else p.pastor_weights[i],
            dt=self.dt,
            x0=p.x0[i],
            goal=p.goal[i],
            v0=p.v0[i],
            tau=float(p.tau[i]),
        )

    def queries_of(self, goals: np.ndarray | None, options: Mapping[str, Any]) -> np.ndarray:
        """The queries (n, n_query) of a request's goals (n, n_dims) or its ``query`` option."""
        given = options.get("query")
        if given is not None:
            if self.source == "goal" and goals is not None:
                raise UsageError("give goal or query, not both")
            return check_vector(given, len(self.query_names), "query")[None]
        if self.source == "goal" and goals is not None:
            return np.atleast_2d(goals)[:, self.query_dims]
        return self.query[None]

    # -- the primitive interface ------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        return self.demos[0].names

    @property
    def point_names(self) -> tuple[str, ...]:
        return self.names

    @property
    def units(self) -> tuple[str, ...]:
        return self.demos[0].units

    @property
    def n_dims(self) -> int:
        return self.demos[0].n_dims

    @property
    def n_kernels(self) -> int:
        return self.demos[0].n_kernels

    @property
    def dt(self) -> float:
        """The median of the demonstrations' sample intervals (the default rollout step)."""
        return float(np.median([d.dt for d in self.demos]))

    @property
    def x0(self) -> np.ndarray:
        return self.predict(self.query).x0[0]

    @property
    def goal(self) -> np.ndarray:
        return self.predict(self.query).goal[0]

    @property
    def duration(self) -> float:
        return float(self.predict(self.query).tau[0])

    def _warn_outside(self, p: Prediction) -> None:
        n = int(p.outside.sum())
        if n:
            what = (
                "the query lies" if p.outside.size == 1 else f"{n} of {p.outside.size} queries lie"
            )
            warnings.warn(
                f"{what} outside the demonstrated range of {', '.join(self.query_names)}: "
                "the movement is extrapolated",
                DmpctlWarning,
                stacklevel=3,
            )

    @finite_rollout
    def rollout(self, request: RolloutRequest) -> Rollout:
        """One rollout: the DMP predicted for the request's query, rolled out as asked."""
        check_options(self, request.options)
        goal = None if request.goal is None else check_vector(request.goal, self.n_dims, "goal")
        q = self.queries_of(goal, request.options)
        p = self.predict(q)
        self._warn_outside(p)
        r = self.dmp(p).rollout(replace(request, goal=goal, options={}))
        info = {"query": dict(zip(self.query_names, q[0].tolist(), strict=True)), **p.info(0)}
        return replace(r, info={**r.info, **info})

    def movement_duration(self, request: RolloutRequest) -> float:
        """The requested duration, or the predicted one times ``time_scale``."""
        goal = None if request.goal is None else check_vector(request.goal, self.n_dims, "goal")
        p = self.predict(self.queries_of(goal, request.options))
        return self.dmp(p).movement_duration(replace(request, options={}))

    @finite_rollout
    def rollout_batch(self, request: BatchRequest) -> BatchRollout:
        """Many queries: one predicted DMP per run, all on one grid (runs rest at their goals).

        The grid spans the longest run; ``info`` holds per run ``movement_duration``
        (seconds), ``nearest_demo_distance``, ``predicted_std`` and ``outside_range``
        (1.0: extrapolated; the caller warns once for a whole job, not per batch).
        """
        check_options(self, request.options)
        goals = None if request.goals is None else check_batch(request.goals, self.n_dims, "goals")
        p = self.predict(self.queries_of(goals, request.options))
        n = p.tau.shape[0]
        if goals is None:
            goals = p.goal
        starts = request.starts
        if starts is not None:
            starts = np.broadcast_to(check_batch(starts, self.n_dims, "starts"), (n, self.n_dims))
        one = RolloutRequest(duration=request.duration, time_scale=request.time_scale)
        durations = np.array([self.dmp(p, i).movement_duration(one) for i in range(n)])
        step = self.dt if request.dt is None else request.dt
        t_end = max(float(durations.max()), request.t_end or 0.0)
        grid = np.arange(max(2, int(round(t_end / step)) + 1)) * step
        runs = [
            self.dmp(p, i)
            .rollout(
                RolloutRequest(
                    start=None if starts is None else starts[i],
                    goal=goals[i],
                    duration=float(durations[i]),
                    grid=grid,
                    couplings=request.couplings,
                )
            )
            .traj
            for i in range(n)
        ]
        traj = BatchTrajectory(
            grid,
            np.stack([r.x for r in runs]),
            np.stack([r.v for r in runs]),
            np.stack([r.a for r in runs]),
            self.names,
        )
        info = {
            "movement_duration": durations,
            "nearest_demo_distance": p.nearest,
            "predicted_std": p.std,
            "outside_range": p.outside.astype(float),
        }
        return BatchRollout(traj, path=traj, goals=np.array(goals, dtype=float), info=info)

    #: Where a task's next step starts: as after a discrete primitive (the state at sample k).
    handover = DMP.handover

    def quality(self, demo) -> dict[str, float]:
        """The reproduction error of ``demo`` by the DMP predicted for its query.

        Its query: ``demo.meta["query"]`` (a mapping of the query names), or for a
        goal query its last sample's query dimensions.
        """
        given = demo.meta.get("query")
        if given is not None:
            q = np.array([float(given[n]) for n in self.query_names])
        elif self.source == "goal":
            q = np.asarray(demo.y[-1], dtype=float)[self.query_dims]
        else:
            raise DataError(f"{demo.source}: no query for this demonstration")
        return self.dmp(self.predict(q)).quality(demo)

    def listing(self) -> dict[str, Any]:
        return {
            "duration": self.duration,
            "demos": len(self.demos),
            "query": list(self.query_names),
            "query_regression": self.model.method,
        }

    # -- storage ----------------------------------------------------------------------------

    def to_mapping(self) -> dict:
        """Plain arrays: the per-demo DMPs' mappings stacked (``dmp_<key>``), queries, model."""
        maps = [d.to_mapping() for d in self.demos]
        out: dict[str, Any] = {
            "version": MAPPING_VERSION,
            "source": self.source,
            "queries": np.array(self.queries, dtype=float),
            "query_names": tuple(self.query_names),
            "method": self.model.method,
            "dmp_keys": tuple(maps[0]),
        }
        if isinstance(self.model, GaussianProcess):
            out["gp_constant"] = float(self.model.constant)
            out["gp_length_scales"] = np.array(self.model.length_scales, dtype=float)
            out["gp_noise"] = float(self.model.noise)
        else:
            out["lwr_bandwidth"] = float(self.model.bandwidth)
        for key, value in maps[0].items():
            if key in PER_DEMO:  # check_shared: the other keys are equal in all demos
                value = np.array([np.asarray(m[key], dtype=float) for m in maps])
            out[f"dmp_{key}"] = value
        return out

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any], where: str = "") -> ParameterizedDMP:
        """Rebuild from :meth:`to_mapping`'s output; DataError names what is wrong."""
        r = MappingReader(m, cls.kind, where)
        r.require(["source", "queries", "query_names", "method", "dmp_keys"])
        r.version(MAPPING_VERSION)
        queries = r.array("queries", (None, None))
        n, n_q = queries.shape
        method = r.text("method", METHODS)
        if method == "gp":
            r.require(["gp_constant", "gp_length_scales", "gp_noise"])
            model = GaussianProcess(
                r.number("gp_constant"),
                r.array("gp_length_scales", (n_q,), positive=True),
                r.number("gp_noise"),
            )
        else:
            r.require(["lwr_bandwidth"])
            model = LocallyWeighted(r.number("lwr_bandwidth"))
        keys = r.names("dmp_keys", len(np.atleast_1d(m["dmp_keys"])))
        r.require([f"dmp_{k}" for k in keys])
        stacked = {
            k: r.array(f"dmp_{k}", (n,) + (None,) * (np.ndim(m[f"dmp_{k}"]) - 1))
            for k in keys
            if k in PER_DEMO
        }
        shared = {k: m[f"dmp_{k}"] for k in keys if k not in PER_DEMO}
        demos = tuple(
            DMP.from_mapping(
                {**shared, **{k: v[i] for k, v in stacked.items()}},
                where=f"{where}: demonstration {i + 1}" if where else f"demonstration {i + 1}",
            )
            for i in range(n)
        )
        return cls(
            demos=demos,
            queries=queries,
            query_names=r.names("query_names", n_q),
            source=r.text("source", SOURCES),
            model=model,
        )


def check_shared(demos: tuple[DMP, ...]) -> None:
    """DataError unless every stored key but :data:`PER_DEMO` is equal in all ``demos``.

    Compared on the discrete kind's own mappings, so that a field the discrete DMP gains
    later is refused until it is either shared or regressed here.
    """
    first = demos[0].to_mapping()
    for i, d in enumerate(demos[1:], start=2):
        m = d.to_mapping()
        keys = sorted((set(first) | set(m)) - set(PER_DEMO))
        for key in keys:
            a, b = first.get(key), m.get(key)
            same = a is not None and b is not None and np.shape(a) == np.shape(b)
            if not (same and np.array_equal(np.asarray(a), np.asarray(b))):
                raise DataError(
                    f"demonstration {i} has other dimensions, kernels or gains than the first "
                    f"({key} differs): a parameterized primitive needs them shared (placement "
                    "time or phase, one kernel count, one gate)"
                )


def outputs_of(demos: tuple[DMP, ...]) -> np.ndarray:
    """The regression's outputs (N, m): per demo its weights, Pastor weights (gated DMPs
    only), log duration, x0, goal, v0 (:attr:`ParameterizedDMP.blocks`)."""
    return np.array(
        [
            np.concatenate(
                [
                    np.ravel(d.basis_weights),
                    [] if d.pastor_weights is None else d.pastor_weights,
                    [np.log(d.tau)],
                    d.x0,
                    d.goal,
                    d.v0,
                ]
            )
            for d in demos
        ]
    )
