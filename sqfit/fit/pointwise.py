"""Residual blocks evaluated outside a problem's symbolic graph.

Many of the fit's residuals share one structure: a small formula applied to
each row of a long list (each surface sample against an image map, each
contour point against all the projected samples).  Inlined into the
problem's graph, the Jacobian of such a block is differentiated entry by
entry and dominates the problem's build: the coverage rows depend on every
sample, and the silhouette samples each repeat the projection's chain rule.

A :class:`Pointwise` block instead compiles its formula once, for one row,
as a small CasADi function of ``(z, row, lin, p)`` and its gradient in
``z``, and maps both over the rows.  ``z`` is a vector of expressions of
the problem's variables (the projected samples): the problem computes it
and its Jacobian once per point, for every pointwise block, and the block's
Jacobian is the gradient chained with it in numpy.  The result is the
exact Jacobian of the same formula, built in milliseconds.

Image maps enter as in the graph before: a lookup ``(u, v) -> d`` inside
the formula is the linearisation ``d0 + du (u - u0) + dv (v - v0)`` at the
current ``(u0, v0)``, whose coefficients ``lin`` come from the bilinear
interpolation of the map before each evaluation, so its value and derivative
are the bilinear map's.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .dense import DenseEvaluator, bilinear


class Pointwise:
    """The residuals ``fn(z, row[, lookup])`` of a term, one per row.

    Parameters
    ----------
    fn : callable
        The formula of one row.  ``z`` is a CasADi column (numbers when
        evaluated numerically): all of the block's ``z`` when ``index`` is
        None, else the row's ``z[index[i]]``.  ``row`` is a list of the
        row's inputs.  With ``lookup``, ``fn`` gets a third argument, a
        lookup ``(u, v) -> d`` of that map, which it calls once.
    z : list
        Expressions of the problem's variables (and inputs).
    rows : array_like of shape (m, kr), optional
        Each row's inputs (declared inputs, or numbers); none by default.
    index : array_like of int, shape (m, k), optional
        The entries of ``z`` each row depends on.
    lookup : str, optional
        The name of the image map ``fn`` looks up.
    """

    def __init__(self, fn, z, rows=None, index=None, lookup=None):
        self.z = ca.vertcat(*z)
        self.index = None if index is None else np.asarray(index, int)
        m = len(rows) if rows is not None else (len(self.index) if self.index is not None else 0)
        rows = np.zeros((m, 0)) if rows is None else np.asarray(rows, dtype=object)
        if rows.ndim != 2 or not len(rows) or (self.index is not None and self.index.shape[0] != len(rows)):
            raise ValueError(f"pointwise rows must be a non-empty (m, k) array matching index, got shape {rows.shape}")
        self.m = len(rows)
        self.rows = ca.horzcat(*[ca.vertcat(*[ca.SX(e) for e in r]) for r in rows])  # (kr, m)
        k = self.z.numel() if self.index is None else self.index.shape[1]
        zs, rs = ca.SX.sym("pw_z", k), ca.SX.sym("pw_row", rows.shape[1])
        ls = ca.SX.sym("pw_lin", 5 if lookup else 0)
        self.lookup, self._uv = lookup, []
        args = (zs, [rs[i] for i in range(rows.shape[1])]) + ((self._linearised(ls),) if lookup else ())
        self.symbols = (zs, rs, ls)
        self.residual = fn(*args)
        if lookup and len(self._uv) != 1:
            raise ValueError(f"a pointwise formula must look up its map once, not {len(self._uv)} times")

    def _linearised(self, ls):
        def lookup(u, v):
            self._uv.append((u, v))
            u0, v0, d0, du, dv = (ls[i] for i in range(5))
            return d0 + du * (u - u0) + dv * (v - v0)

        return lookup

    def __len__(self):
        return self.m

    def compile(self, p, scale):
        """The :class:`Compiled` block, its residuals times ``scale``."""
        return Compiled(self, p, scale)


class Compiled:
    """A :class:`Pointwise` block's mapped functions, for one built problem."""

    def __init__(self, pw, p, scale):
        zs, rs, ls = pw.symbols
        r = pw.residual * scale
        shared = [0, 3] if pw.index is None else [3]  # z (all of it) and p are the same for every row
        args = [zs, rs, ls, p]

        def mapped(name, out):
            f = ca.Function(name, args, out)
            return DenseEvaluator(f.map(name + "_map", "serial", pw.m, shared, []))

        self.value = mapped("pw", [r])
        self.grad = mapped("pw_grad", [ca.densify(ca.gradient(r, zs))])
        self.uv = mapped("pw_uv", [ca.densify(ca.vertcat(*pw._uv[0]))]) if pw.lookup else None
        self.rows = DenseEvaluator(ca.Function("rows", [p], [ca.densify(pw.rows)]))
        self.index, self.lookup, self.m = pw.index, pw.lookup, pw.m

    def arguments(self, z, rows, p, maps):
        """The numeric ``(z, rows, lin, p)`` of the mapped functions at the
        block's ``z``: ``rows`` as :meth:`rows` gave it (flat, column-major)."""
        zz = z if self.index is None else z[self.index].ravel()
        lin = np.zeros(0)
        if self.lookup:
            u0, v0 = self.uv(zz, rows, np.zeros(5 * self.m), p).reshape(2, self.m, order="F")
            d, du, dv = bilinear(maps[self.lookup], u0, v0)
            lin = np.column_stack([u0, v0, d, du, dv]).ravel()
        return zz, rows, lin, p

    def residuals(self, args):
        return self.value(*args).ravel()

    def jacobian(self, args, Jz):
        """The block's Jacobian: its gradients in ``z`` chained with ``Jz``."""
        G = self.grad(*args)  # (k, m)
        if self.index is None:
            return G.T @ Jz
        return np.einsum("ic,icj->ij", G.T, Jz[self.index])


def evaluate(fn, z, rows=None, index=None, lookup=None):
    """The residuals of :class:`Pointwise` ``(fn, z, rows, index, lookup)`` on
    numbers (``lookup`` a numeric ``(u, v) -> d``), a row at a time, as a
    list (for reports and tests: a problem evaluates the compiled block)."""
    z = np.asarray(z, float)
    extra = (lookup,) if lookup is not None else ()
    m = len(rows) if rows is not None else len(index)
    rows = np.zeros((m, 0)) if rows is None else np.asarray(rows, dtype=object)
    index = None if index is None else np.asarray(index, int)
    return [float(fn(z if index is None else z[index[i]], list(rows[i]), *extra)) for i in range(m)]


def concat(*blocks):
    """Pointwise blocks and lists of residuals as one list (a term with
    several blocks: blocks when building a problem, numbers otherwise)."""
    out = []
    for b in blocks:
        out += [b] if isinstance(b, Pointwise) else list(b)
    return out
