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


KIND = Kind(
    name="parameterized",
    primitive=ParameterizedDMP,
    learn=learn_kind,
    settings=frozenset(),
    matches=None,
    peaks=None,
)
