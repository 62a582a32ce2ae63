"""The registry of terms: each a function ``term(ctx, inputs) -> residuals``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

#: Every registered term by name (filled by the term modules on import).
TERMS: dict = {}


@dataclass(frozen=True)
class Term:
    """A registered term.

    Attributes
    ----------
    name : str
        The name the stage table uses.
    fn : callable
        ``fn(ctx, inputs) -> list`` of residuals (numbers or CasADi).
    numeric : bool
        True for terms evaluated on numbers only (the fast renderer's pixel
        counts): they serve the search, not a CasADi problem.
    """

    name: str
    fn: Callable
    numeric: bool = False

    def __call__(self, ctx, inputs):
        return self.fn(ctx, inputs)


def register(name, numeric=False):
    """Decorator: register ``fn(ctx, inputs) -> residuals`` as term ``name``."""

    def deco(fn):
        if name in TERMS:
            raise ValueError(f"term {name!r} registered twice")
        TERMS[name] = Term(name, fn, numeric)
        return fn

    return deco


def sum_of_squares(residuals) -> float:
    """``sum r^2`` of a list of numeric residuals (a term's unweighted value)."""
    return float(sum(r * r for r in residuals))
