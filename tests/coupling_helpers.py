"""Helpers for the coupling tests: a term that takes the stepper's numpy path."""

from __future__ import annotations

from dataclasses import dataclass

from dmpctl.core.coupling import bind


@dataclass(frozen=True)
class Uncompiled:
    """``term`` without ``compiled()``: the stepper integrates it in numpy, calling
    ``term(x, v, t)`` at every stage (the compiled kernel, run by run)."""

    term: object

    def for_primitive(self, prim) -> Uncompiled:
        own = getattr(self.term, "for_primitive", None)
        return Uncompiled(self.term if own is None else own(prim))

    def bind(self, tau: float) -> Uncompiled:
        return Uncompiled(bind([self.term], tau)[0])

    def __getattr__(self, name: str):
        # The unperturbed reference of a link-avoidance term, kept uncompiled.
        if name == "with_unperturbed" and hasattr(self.term, name):
            return lambda *args: Uncompiled(self.term.with_unperturbed(*args))
        raise AttributeError(name)

    def __call__(self, x, v, t):
        return self.term(x, v, t)
