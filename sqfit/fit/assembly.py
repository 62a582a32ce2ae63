"""Assembling a stage's least-squares problem: the free parameters of a
:class:`~sqfit.templates.articulated.Parameters` set, the stage table's
terms, and the image's inputs bound to a built (or cached) problem."""

from __future__ import annotations

from . import evidence
from .problem import PROBLEMS
from .terms import TERMS


def free_params(P, names):
    """A copy of ``P`` with only ``names`` varying (and with room to vary)."""
    Q = P.copy()
    for p in list(Q):
        Q.set(p.name, vary=p.name in names and p.max > p.min)
    return Q


def restore_vary(Q, template):
    """Give ``Q`` the template's free/fixed flags again."""
    default = template.parameters()
    for p in list(Q):
        Q.set(p.name, vary=default[p.name].vary)


def open_values(Q, x, inputs, name):
    """Named values of ``Q``: the varying ones from ``x``, the fixed ones
    from the input ``name``, so one built problem serves any fixed values."""
    values = Q.values(x)
    fixed = [p.name for p in Q if not p.vary]
    for k, s in zip(fixed, inputs.array(name, (len(fixed),)) if fixed else ()):
        values[k] = s
    return values


def structure(Q):
    """What a problem built on ``Q`` depends on: its parameters and which vary."""
    return tuple((p.name, p.vary) for p in Q) if Q is not None else None


def blocks(uses, ctx, inputs, weights):
    """``{term: (weight, residuals)}`` of the active uses, in the table's order."""
    return {u.term: (getattr(weights, u.weight), TERMS[u.term](ctx, inputs)) for u in uses}


def bound_problem(key, build, ev):
    """The problem of ``key`` (built once, from the cache after) bound to
    this image's inputs."""
    prob = PROBLEMS.get(key, build)
    inp = prob.inputs
    return prob.bind(maps=evidence.maps(inp.map_names(), ev), **evidence.arrays(list(inp.arrays), ev))
