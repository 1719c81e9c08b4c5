"""The parameterized kind as the registry (:mod:`dmpctl.kinds`) knows it.

Learning needs a query per demonstration and fits the regression's
hyperparameters with scikit-learn, outside ``core``
(:func:`dmpctl.learn_parameterized.fit_parameterized`); the registry's
``learn`` refuses plain demonstrations.
"""

from __future__ import annotations

from dmpctl.core.parameterized.model import ParameterizedDMP
from dmpctl.core.primitive import Kind
from dmpctl.errors import UsageError


def learn_kind(demos, settings) -> ParameterizedDMP:
    raise UsageError(
        "parameterized primitives are learned with parameterized = True "
        "(one DMP per demonstration and its query)"
    )


def fit_score(prim: ParameterizedDMP, start, goal) -> dict:
    """The regression's predicted std at the goal's query (LWR: the distance to the nearest
    demonstration over the demonstrated queries' spread); the start is the rollout's."""
    import numpy as np

    p = prim.predict(prim.queries_of(np.asarray(goal, dtype=float)[None], {}))
    info = p.info(0)
    spread = float(np.linalg.norm(prim.queries.std(axis=0)))
    score = info["predicted_std"]
    if score is None:
        score = info["nearest_demo_distance"] / spread
    return {"score": float(score), **info}


KIND = Kind(
    name="parameterized",
    primitive=ParameterizedDMP,
    learn=learn_kind,
    settings=frozenset(),
    matches=None,
    peaks=None,
    fit_score=fit_score,
)
