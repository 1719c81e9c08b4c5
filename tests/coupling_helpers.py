"""Helpers for the coupling tests: a term that takes the stepper's vectorized path."""

from __future__ import annotations

from dataclasses import dataclass

from dmpctl.core.coupling import bind


@dataclass(frozen=True)
class NoOneRun:
    """``term`` without its one-run evaluation: the stepper's vectorized path, one run too."""

    term: object

    def for_primitive(self, prim) -> NoOneRun:
        own = getattr(self.term, "for_primitive", None)
        return NoOneRun(self.term if own is None else own(prim))

    def bind(self, tau: float) -> NoOneRun:
        return NoOneRun(bind([self.term], tau)[0])

    def __call__(self, x, v, t):
        return self.term(x, v, t)
