"""The Cartesian kind as the registry (:mod:`dmpctl.kinds`) knows it."""

from __future__ import annotations

from dmpctl.core.cartesian.demo import is_pose
from dmpctl.core.cartesian.fit import learn_kind
from dmpctl.core.cartesian.primitive import CartesianDMP
from dmpctl.core.primitive import Kind

KIND = Kind(
    name="cartesian",
    primitive=CartesianDMP,
    learn=learn_kind,
    settings=frozenset({"formulation", "placement", "regression", "K", "alpha", "overlap"}),
    matches=is_pose,
)
