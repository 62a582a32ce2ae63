"""CasADi least-squares problems: residual blocks built from the terms on a
symbolic parameter vector, solved with exact CasADi Jacobians by a bounded
trust-region Gauss-Newton method (scipy's ``least_squares``, method "trf").

Building a problem (the symbolic graph and its Jacobian) costs more than
solving it, so a problem is built once per structure (template, free
parameters, terms in use) and reused from image to image.  What changes from
one image to the next enters as :class:`Inputs`: numbers (keypoints, contour
points, the camera, the floor, parameter values held fixed) are CasADi
parameters of the compiled functions, and image maps (the masks' distance
transforms) are looked up outside CasADi.

A block is either a list of expressions in the graph or a
:class:`~sqfit.fit.pointwise.Pointwise` block, the rows of one small compiled
formula (every surface sample against a map, every contour point against
the samples), whose Jacobian is chained with the Jacobian of its inputs in
numpy (see :mod:`sqfit.fit.pointwise`).
"""

from __future__ import annotations

import copy
import logging
import time
from collections import OrderedDict

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from .dense import DenseEvaluator, bilinear, dt_lookup  # noqa: F401  (bilinear, dt_lookup: re-exported)
from .pointwise import Pointwise, evaluate

log = logging.getLogger(__name__)


class Inputs:
    """The per-image inputs of a problem, declared while it is built and
    given values with :meth:`LeastSquares.bind`."""

    def __init__(self):
        self.arrays = OrderedDict()  # name -> (SX symbol, shape)
        self.maps = set()  # the names of the image maps pointwise blocks look up

    def array(self, name, shape):
        """A parameter array: an object array of CasADi scalars of ``shape``
        that term functions index like numbers (the same symbols each time a
        term asks for ``name``)."""
        shape = tuple(int(s) for s in np.atleast_1d(shape)) if np.ndim(shape) else (int(shape),)
        if name in self.arrays:
            s, known = self.arrays[name]
            if known != shape:
                raise ValueError(f"input {name!r} declared as {known} and as {shape}")
        else:
            s = ca.SX.sym(name, int(np.prod(shape)))
            self.arrays[name] = (s, shape)
        return np.array([s[k] for k in range(s.numel())], dtype=object).reshape(shape)

    def pointwise(self, fn, z, rows=None, index=None, lookup=None):
        """A :class:`~sqfit.fit.pointwise.Pointwise` block of residuals
        ``fn(z, row[, lookup])``, one per row, evaluated outside the graph;
        ``lookup`` names the image map (given at bind time) ``fn`` looks up.
        ``rows`` may hold declared inputs, and ``fn`` may use others."""
        if lookup is not None:
            self.maps.add(lookup)
        return Pointwise(fn, z, rows, index, lookup)

    def map_names(self):
        return sorted(self.maps)

    def pack(self, values):
        """The numeric parameter vector of ``values`` (every declared array)."""
        missing = [k for k in self.arrays if k not in values]
        if missing:
            raise ValueError(f"inputs missing: {missing}")
        out = []
        for name, (s, shape) in self.arrays.items():
            a = np.asarray(values[name], float)
            if a.size != s.numel():
                raise ValueError(f"input {name!r} must have shape {shape}, got {a.shape}")
            out.append(a.ravel())
        return np.concatenate(out) if out else np.zeros(0)


class NumericInputs:
    """The inputs of a term evaluated on numbers (the search, the posterior,
    tests): the interface of :class:`Inputs` over given ``values`` and
    ``maps``."""

    def __init__(self, values=None, maps=None):
        self.values = dict(values or {})
        self.maps = dict(maps or {})

    def array(self, name, shape=None):
        """The value of ``name`` (reshaped to ``shape`` when given)."""
        try:
            a = self.values[name]
        except KeyError:
            raise KeyError(f"input {name!r} not given; given: {sorted(self.values)}") from None
        return a if shape is None or a is None else np.asarray(a, float).reshape(shape)

    def pointwise(self, fn, z, rows=None, index=None, lookup=None):
        """The residuals of the pointwise block on numbers (a list)."""
        return evaluate(fn, z, rows, index, dt_lookup(self.maps[lookup]) if lookup is not None else None)


class LeastSquares:
    """``min_x sum_k w_k |r_k(x)|^2`` subject to bounds.

    ``blocks`` maps a term name to ``(weight, residuals)``: a list of
    expressions, a :class:`~sqfit.fit.pointwise.Pointwise` block, or a list
    of expressions and pointwise blocks; ``inputs`` declares the per-image
    values they use (a problem with inputs is solved through :meth:`bind`).
    """

    def __init__(self, x, blocks, inputs=None):
        self.x = x
        self.inputs = inputs if inputs is not None else Inputs()
        graph, pointwise, rows = self._split(blocks)
        if not graph and not pointwise:
            raise ValueError("a least-squares problem needs at least one residual")
        inp = self.inputs
        p = ca.vertcat(*[s for s, _ in inp.arrays.values()]) if inp.arrays else ca.SX(0, 1)
        r = ca.vertcat(*graph) if graph else ca.SX(0, 1)
        self.fr = DenseEvaluator(ca.Function("r", [x, p], [ca.densify(r)]))
        # one Jacobian per term: CasADi picks forward or reverse mode for each
        # block's own shape, about twice as fast to build as the Jacobian of
        # the stacked residuals (benchmarks/bench_problems.py)
        J = ca.vertcat(*[ca.jacobian(b, x) for b in graph]) if graph else ca.SX(0, x.numel())
        self.fJ = DenseEvaluator(ca.Function("J", [x, p], [ca.densify(J)]))
        self._pointwise, z0, zs = [], 0, []  # zs: the distinct z, (expression, its slice)
        for scale, pw in pointwise:
            same = [sl for z, sl in zs if z.shape == pw.z.shape and ca.is_equal(z, pw.z)]
            if not same:  # blocks on the same samples share their z and its Jacobian
                same = [slice(z0, z0 + pw.z.numel())]
                zs.append((pw.z, same[0]))
                z0 += pw.z.numel()
            self._pointwise.append((same[0], pw.compile(p, scale)))
        if zs:
            Z = ca.vertcat(*[z for z, _ in zs])
            self.fz = DenseEvaluator(ca.Function("z", [x, p], [ca.densify(Z), ca.densify(ca.jacobian(Z, x))]))
        self.slices = {name: np.asarray(ix, int) for name, ix in rows.items()}
        self.n_res = int(sum(len(ix) for ix in rows.values()))
        self._p = None if (inp.arrays or inp.maps) else np.zeros(0)
        self._maps = {}
        self._rows = [] if self._p is None else [c.rows(self._p).ravel(order="F") for _, c in self._pointwise]
        self._last = (None, None)

    @staticmethod
    def _split(blocks):
        """The weighted graph expressions (one column a term), the weighted
        pointwise blocks, and each term's rows in the stacked residuals
        (graph rows first, then the pointwise blocks in order)."""
        graph, pointwise, rows, start = [], [], {}, 0
        later = []
        for name, (w, res) in blocks.items():
            if w <= 0:
                continue
            items = [res] if isinstance(res, Pointwise) else list(res)
            expr = [e for e in items if not isinstance(e, Pointwise)]
            pws = [e for e in items if isinstance(e, Pointwise)]
            if not expr and not pws:
                continue
            rows[name] = []
            if expr:
                graph.append(ca.vertcat(*expr) * float(np.sqrt(w)))
                rows[name] += range(start, start + graph[-1].shape[0])
                start += graph[-1].shape[0]
            later += [(name, float(np.sqrt(w)), pw) for pw in pws]
        for name, scale, pw in later:
            rows[name] += range(start, start + len(pw))
            start += len(pw)
            pointwise.append((scale, pw))
        return graph, pointwise, rows

    # inputs -----------------------------------------------------------------
    def bind(self, maps=None, **values):
        """A copy of this problem bound to one image's inputs: ``values`` for
        the declared arrays, ``maps`` ``{name: (H, W) array}`` for the maps
        (the compiled functions are shared, not copied)."""
        maps = dict(maps or {})
        missing = [m for m in self.inputs.map_names() if m not in maps]
        if missing:
            raise ValueError(f"maps missing: {missing}")
        new = copy.copy(self)
        new._p = self.inputs.pack(values)
        new._maps = {k: np.asarray(v, float) for k, v in maps.items()}
        new._rows = [c.rows(new._p).ravel(order="F") for _, c in self._pointwise]
        new._last = (None, None)
        return new

    def _at(self, xv):
        """The pointwise blocks' arguments and ``z``'s Jacobian at ``xv``
        (kept for the Jacobian that follows the residuals at the same point)."""
        key = np.asarray(xv, float).tobytes()
        if self._last[0] != key:
            z, Jz = self.fz(xv, self._p)
            z = z.ravel()
            args = [c.arguments(z[zs], rows, self._p, self._maps) for (zs, c), rows in zip(self._pointwise, self._rows)]
            self._last = (key, (args, Jz))
        return self._last[1]

    # evaluation ---------------------------------------------------------------
    def _require_bound(self):
        if self._p is None:
            raise RuntimeError("this problem has inputs: bind() it to an image first")

    def residuals(self, xv):
        self._require_bound()
        r = self.fr(xv, self._p).ravel()
        if not self._pointwise:
            return r
        args, _ = self._at(xv)
        return np.concatenate([r] + [c.residuals(a) for (_, c), a in zip(self._pointwise, args)])

    def jacobian(self, xv):
        self._require_bound()
        J = self.fJ(xv, self._p)
        if not self._pointwise:
            return J
        args, Jz = self._at(xv)
        return np.vstack([J] + [c.jacobian(a, Jz[zs]) for (zs, c), a in zip(self._pointwise, args)])

    def terms(self, xv):
        """Sum of weighted squared residuals per term."""
        r = self.residuals(xv)
        return {k: float(np.sum(r[s] ** 2)) for k, s in self.slices.items()}

    def solve(self, x0, lo, hi, max_nfev=60):
        """Returns ``(x, info)``; never raises for a numerical failure."""
        t = time.perf_counter()
        # a start on a bound stalls the trust region's step in that variable
        # (its scaling shrinks steps by the square root of the distance to the
        # bound): a leaf the search left at its limit stays there, which the
        # development log found better for part states than freeing it
        x0 = np.clip(np.asarray(x0, float), lo + 1e-9, hi - 1e-9)
        try:
            res = least_squares(self.residuals, x0, jac=self.jacobian, bounds=(lo, hi), method="trf",
                                max_nfev=max_nfev, x_scale="jac")
            x, ok, msg, nfev = res.x, bool(res.status > 0 or res.status == 0), res.message, res.nfev
            if not np.all(np.isfinite(x)):
                x, ok, msg = x0, False, "non-finite solution"
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:  # numerical trouble
            x, ok, msg, nfev = x0, False, f"least squares failed: {exc}", 0
        return x, {"success": ok, "message": msg, "evaluations": nfev, "seconds": time.perf_counter() - t,
                   "cost": float(np.sum(self.residuals(x) ** 2))}


class ProblemCache:
    """Built problems by structure key, least recently used dropped first."""

    def __init__(self, maxsize=8):
        self.maxsize = maxsize
        self._d = OrderedDict()
        self.hits = self.misses = 0
        self.build_seconds = {}  # key -> seconds its build took

    def get(self, key, build):
        """The problem of ``key``, from ``build()`` the first time."""
        if key in self._d:
            self._d.move_to_end(key)
            self.hits += 1
            return self._d[key]
        self.misses += 1
        t = time.perf_counter()
        value = build()
        self.build_seconds[key] = time.perf_counter() - t
        self._d[key] = value
        while len(self._d) > self.maxsize:
            self._d.popitem(last=False)
        return value

    def items(self):
        """``(key, problem)`` pairs, least recently used first."""
        return list(self._d.items())

    def clear(self):
        self._d.clear()
        self.build_seconds.clear()
        self.hits = self.misses = 0


#: The process-wide cache of built stage problems (:mod:`sqfit.fit.pipeline`).
#: A built problem holds its compiled functions, a few MB for a joint stage:
#: 24 of them hold the human's three stages and the joint stage of every
#: category, and a process that fitted all 18 categories peaked at 377 MB
#: (benchmarks/bench_memory.py, in docs/benchmarks.md).
PROBLEMS = ProblemCache(maxsize=24)
