"""CasADi least-squares problems: residual blocks built from the terms on a
symbolic parameter vector, solved with exact CasADi Jacobians by a bounded
trust-region Gauss-Newton method (scipy's ``least_squares``, method "trf").

Building a problem (the symbolic graph and its Jacobian) costs more than
solving it, so a problem is built once per structure (template, free
parameters, terms in use) and reused from image to image.  What changes from
one image to the next enters as :class:`Inputs`:

- numbers (keypoints, contour points, the camera, the floor, parameter values
  held fixed) are CasADi parameters of the compiled functions;
- image maps (the masks' distance transforms) are looked up outside CasADi.
  A lookup in the graph is the linearisation ``d0 + du (u - u0) + dv (v -
  v0)`` whose five coefficients are parameters, filled before every
  evaluation at ``x`` from the bilinear interpolation of the map at the
  current projections ``(u0, v0)``.  At ``x`` its value and its derivative
  are exactly the bilinear map's, so the Jacobian is exact and the map
  never enters the graph.
"""

from __future__ import annotations

import copy
import logging
import threading
import time
from collections import OrderedDict

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

log = logging.getLogger(__name__)


def bilinear(img, u, v):
    """Bilinear interpolation of ``img`` (H, W) at pixel coordinates ``(u,
    v)`` (x right, y down, clamped at the border) and its derivatives:
    returns ``(value, d/du, d/dv)``, arrays shaped like ``u``."""
    img = np.asarray(img, float)
    H, W = img.shape
    u, v = np.asarray(u, float), np.asarray(v, float)
    uc, vc = np.clip(u, 0, W - 1), np.clip(v, 0, H - 1)
    i = np.minimum(np.floor(uc).astype(int), W - 2)
    j = np.minimum(np.floor(vc).astype(int), H - 2)
    fx, fy = uc - i, vc - j
    a, b = img[j, i], img[j, i + 1]
    c, d = img[j + 1, i], img[j + 1, i + 1]
    val = a * (1 - fx) * (1 - fy) + b * fx * (1 - fy) + c * (1 - fx) * fy + d * fx * fy
    du = ((b - a) * (1 - fy) + (d - c) * fy) * ((u >= 0) & (u <= W - 1))
    dv = ((c - a) * (1 - fx) + (d - b) * fx) * ((v >= 0) & (v <= H - 1))
    return val, du, dv


def dt_lookup(dt):
    """A numpy lookup ``(u, v) -> values`` of an (H, W) map, the
    :func:`bilinear` interpolation (for reporting and tests; inside a
    problem, maps enter through :meth:`Inputs.map`)."""

    def lookup(u, v):
        return bilinear(dt, u, v)[0]

    return lookup


class Inputs:
    """The per-image inputs of a problem, declared while it is built and
    given values with :meth:`LeastSquares.bind`."""

    def __init__(self):
        self.arrays = OrderedDict()  # name -> (SX symbol, shape)
        self.lookups = []  # (map name, U, V, (u0, v0, d0, du, dv) symbols)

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

    def map(self, name):
        """A lookup ``(u, v) -> d`` of the image map given as ``name`` at bind
        time (linearised at the current point, see the module's notes)."""

        def lookup(u, v):
            U, V = ca.vertcat(u), ca.vertcat(v)
            n = U.numel()
            k = len(self.lookups)
            syms = tuple(ca.SX.sym(f"{name}_{c}{k}", n) for c in ("u", "v", "d", "du", "dv"))
            self.lookups.append((name, U, V, syms))
            u0, v0, d0, du, dv = syms
            return d0 + du * (U - u0) + dv * (V - v0)

        return lookup

    def map_names(self):
        return sorted({m for m, *_ in self.lookups})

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

    def map(self, name):
        """A numeric lookup ``(u, v) -> d`` of the map ``name``."""
        return dt_lookup(self.maps[name])


class DenseEvaluator:
    """Calls a CasADi function of dense outputs writing straight into numpy
    arrays (``Function.buffer``), the same values to the bit as converting a
    returned ``DM``, which is slower (benchmarks/bench_problems.py).  Returns one
    array, or a tuple for several outputs.  One buffer per thread, since a
    worker may run two fits at once on one cached problem."""

    def __init__(self, f):
        self.f = f
        self.shapes = [f.size_out(i) for i in range(f.n_out())]
        self._local = threading.local()

    def __getstate__(self):
        return {"f": self.f}

    def __setstate__(self, state):
        self.__init__(state["f"])

    def __call__(self, *args):
        loc = self._local
        if not hasattr(loc, "buf"):
            loc.buf, loc.ev = self.f.buffer()
            loc.out = [np.zeros(shape, order="F") for shape in self.shapes]
            for i, o in enumerate(loc.out):
                loc.buf.set_res(i, memoryview(o.reshape(-1, order="F")))
        keep = [np.ascontiguousarray(a, dtype=float).ravel() for a in args]
        for i, a in enumerate(keep):
            loc.buf.set_arg(i, memoryview(a))
        loc.ev()
        outs = [o.copy() for o in loc.out]
        return outs[0] if len(outs) == 1 else tuple(outs)


class LeastSquares:
    """``min_x sum_k w_k |r_k(x)|^2`` subject to bounds.

    ``blocks`` maps a term name to ``(weight, [residual expressions])``;
    ``inputs`` declares the per-image values the expressions use (a problem
    with inputs is solved through :meth:`bind`).
    """

    def __init__(self, x, blocks, inputs=None):
        self.x = x
        self.inputs = inputs if inputs is not None else Inputs()
        self.names, parts, self.slices = [], [], {}
        start = 0
        for name, (w, res) in blocks.items():
            if not res or w <= 0:
                continue
            r = ca.vertcat(*res) * float(np.sqrt(w))
            parts.append(r)
            self.slices[name] = slice(start, start + r.shape[0])
            start += r.shape[0]
        if not parts:
            raise ValueError("a least-squares problem needs at least one residual")
        r = ca.vertcat(*parts)
        self.n_res = r.shape[0]
        inp = self.inputs
        p = ca.vertcat(*[s for s, _ in inp.arrays.values()]) if inp.arrays else ca.SX(0, 1)
        lk = inp.lookups
        # linearisation parameters, laid out (u0 all, v0 all, d0 all, du all, dv all)
        lin = ca.vertcat(*[syms[c] for c in range(5) for *_, syms in lk]) if lk else ca.SX(0, 1)
        self.n_lookup = sum(U.numel() for _, U, _, _ in lk)
        self._groups = []
        s0 = 0
        for name, U, _, _ in lk:
            self._groups.append((name, slice(s0, s0 + U.numel())))
            s0 += U.numel()
        self.fr = DenseEvaluator(ca.Function("r", [x, p, lin], [ca.densify(r)]))
        # one Jacobian per term: CasADi picks forward or reverse mode for each
        # block's own shape (a few coverage residuals that depend on every
        # sample differentiate faster in reverse), about twice as fast to build
        # as the Jacobian of the stacked residuals (benchmarks/bench_problems.py)
        J = ca.vertcat(*[ca.jacobian(b, x) for b in parts])
        self.fJ = DenseEvaluator(ca.Function("J", [x, p, lin], [ca.densify(J)]))
        if lk:
            self.fuv = DenseEvaluator(ca.Function("uv", [x, p], [ca.densify(ca.vertcat(*[U for _, U, _, _ in lk])),
                                                                ca.densify(ca.vertcat(*[V for _, _, V, _ in lk]))]))
        self._p = None if (inp.arrays or lk) else np.zeros(0)
        self._maps = {}
        self._last = (None, None)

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
        new._last = (None, None)
        return new

    def _params(self, xv):
        if self._p is None:
            raise RuntimeError("this problem has inputs: bind() it to an image first")
        if not self.n_lookup:
            return self._p, np.zeros(0)
        key = np.asarray(xv, float).tobytes()
        if self._last[0] == key:
            return self._p, self._last[1]
        U, V = (np.asarray(a).ravel() for a in self.fuv(xv, self._p))
        D, Du, Dv = np.empty_like(U), np.empty_like(U), np.empty_like(U)
        for name, s in self._groups:
            D[s], Du[s], Dv[s] = bilinear(self._maps[name], U[s], V[s])
        lin = np.concatenate([U, V, D, Du, Dv])
        self._last = (key, lin)
        return self._p, lin

    # evaluation ---------------------------------------------------------------
    def residuals(self, xv):
        return self.fr(xv, *self._params(xv)).ravel()

    def jacobian(self, xv):
        return self.fJ(xv, *self._params(xv))

    def terms(self, xv):
        """Sum of weighted squared residuals per term."""
        r = self.residuals(xv)
        return {k: float(np.sum(r[s] ** 2)) for k, s in self.slices.items()}

    def solve(self, x0, lo, hi, max_nfev=60):
        """Returns ``(x, info)``; never raises for a numerical failure."""
        t = time.perf_counter()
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
#: A built problem holds its compiled functions, about 60 MB for a joint
#: stage: eight of them (the human's three stages and the joint stages of
#: the last few categories; a batch meets the categories one after another)
#: keep a worker well under 1 GB, where all 18 categories took 1.4 GB.
PROBLEMS = ProblemCache(maxsize=8)
