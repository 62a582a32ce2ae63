"""Numbers for the least-squares problems: the bilinear interpolation of
image maps with its derivatives, and compiled CasADi functions called
straight into numpy arrays."""

from __future__ import annotations

import threading

import numpy as np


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
