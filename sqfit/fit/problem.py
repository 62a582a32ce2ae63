"""CasADi least-squares problems: residual blocks built from the terms on a
symbolic parameter vector, solved with exact CasADi Jacobians by a bounded
trust-region Gauss-Newton method (scipy's ``least_squares``, method "trf")."""

from __future__ import annotations

import logging
import time

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

log = logging.getLogger(__name__)


class LeastSquares:
    """``min_x sum_k w_k |r_k(x)|^2`` subject to bounds.

    ``blocks`` maps a term name to ``(weight, [residual expressions])``.
    """

    def __init__(self, x, blocks):
        self.x = x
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
        self.fr = ca.Function("r", [x], [r])
        self.fJ = ca.Function("J", [x], [ca.jacobian(r, x)])

    def residuals(self, xv):
        return np.asarray(self.fr(xv)).ravel()

    def jacobian(self, xv):
        return np.asarray(self.fJ(xv))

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


def dt_lookup(dt, symbolic):
    """A bilinear lookup of an (H, W) map at pixel ``(u, v)``: a CasADi
    interpolant or a numpy function, clamped at the image border."""
    H, W = dt.shape
    if symbolic:
        f = ca.interpolant("dt", "linear", [np.arange(W, dtype=float), np.arange(H, dtype=float)],
                           np.asarray(dt, float).ravel(order="C"))

        def lookup(u, v):
            uu = ca.fmin(ca.fmax(u, 0), W - 1)
            vv = ca.fmin(ca.fmax(v, 0), H - 1)
            out = []
            n = uu.numel() if hasattr(uu, "numel") else 1
            for i in range(n):
                out.append(f(ca.vertcat(uu[i], vv[i])))
            return ca.vertcat(*out)

        return lookup
    from scipy.ndimage import map_coordinates

    def lookup_np(u, v):
        return map_coordinates(dt, [np.clip(v, 0, H - 1), np.clip(u, 0, W - 1)], order=1, mode="nearest")

    return lookup_np
