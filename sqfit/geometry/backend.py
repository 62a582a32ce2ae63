"""One set of elementary operations for numpy arrays and CasADi symbols.

Every formula in :mod:`sqfit.geometry` is written once against the small
namespace returned by :func:`ops_for`, so the same code evaluates numpy arrays
(vectorised over points and primitives) and builds CasADi expressions that the
fitting engine differentiates.  Nothing here knows about superquadrics.
"""

from __future__ import annotations

import types

import numpy as np

try:  # casadi is a runtime dependency, but geometry stays importable without it
    import casadi as _ca

    _CASADI_TYPES: tuple = (_ca.SX, _ca.MX, _ca.DM)
except ImportError:  # pragma: no cover - exercised only without casadi
    _ca = None
    _CASADI_TYPES = ()

#: Added under square roots and to bases of fractional powers so that CasADi
#: derivatives stay finite where a coordinate is exactly zero.
TINY = 1e-12


def is_symbolic(*values) -> bool:
    """True when any value is a CasADi SX, MX or DM."""
    return any(isinstance(v, _CASADI_TYPES) for v in values)


def _np_param(a, i):
    a = np.asarray(a, dtype=float)
    if a.ndim <= 1:
        return a[i]
    return a[..., i, None]


def _np_entry(R, i, j):
    R = np.asarray(R, dtype=float)
    if R.ndim == 2:
        return R[i, j]
    return R[..., i, j, None]


def _np_matrix3(entries):
    if all(np.ndim(e) == 0 for e in entries):  # one matrix: the common, fast case
        return np.array(entries, dtype=float).reshape(3, 3)
    entries = [np.asarray(e, dtype=float) for e in entries]
    shape = np.broadcast_shapes(*(e.shape for e in entries))
    out = np.empty(shape + (3, 3))
    for k, e in enumerate(entries):
        out[..., k // 3, k % 3] = e
    return out


NUMPY = types.SimpleNamespace(
    name="numpy",
    abs=np.abs,
    sqrt=np.sqrt,
    sin=np.sin,
    cos=np.cos,
    atan2=np.arctan2,
    sign=np.sign,
    exp=np.exp,
    log=np.log,
    maximum=np.maximum,
    minimum=np.minimum,
    total=np.sum,
    param=_np_param,
    entry=_np_entry,
    matrix3=_np_matrix3,
)

if _ca is not None:

    def _ca_param(a, i):
        return a[i]

    def _ca_entry(R, i, j):
        return R[i, j]

    def _ca_matrix3(entries):
        rows = [_ca.horzcat(*entries[3 * r : 3 * r + 3]) for r in range(3)]
        return _ca.vertcat(*rows)

    CASADI = types.SimpleNamespace(
        name="casadi",
        abs=_ca.fabs,
        sqrt=_ca.sqrt,
        sin=_ca.sin,
        cos=_ca.cos,
        atan2=_ca.atan2,
        sign=_ca.sign,
        exp=_ca.exp,
        log=_ca.log,
        maximum=_ca.fmax,
        minimum=_ca.fmin,
        total=lambda a: _ca.sum1(_ca.vec(a)),
        param=_ca_param,
        entry=_ca_entry,
        matrix3=_ca_matrix3,
    )
else:  # pragma: no cover
    CASADI = None


def ops_for(*values):
    """The operation namespace that suits ``values`` (CasADi if any is symbolic)."""
    return CASADI if is_symbolic(*values) else NUMPY


def spow(ops, base, exponent):
    """Signed power ``sign(b) * |b| ** e``, the building block of superquadrics."""
    return ops.sign(base) * (ops.abs(base) + TINY) ** exponent
