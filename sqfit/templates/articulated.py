"""Named parameters and forward kinematics, for numpy values and CasADi symbols.

A template's pose is described by a :class:`Parameters` set: each parameter
has a value, bounds and a ``vary`` flag; :meth:`Parameters.vector` and
:meth:`Parameters.bounds` give the flat vector and box bounds that CasADi and
NLopt take, and :meth:`Parameters.values` turns a flat vector (numbers or
symbols) back into named values that :func:`pose_object` and
:func:`pose_human` consume.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np

from ..geometry.backend import is_symbolic
from ..geometry.rotations import (
    matrix_from_axis_angle,
    matrix_from_euler_xyz,
)


@dataclass(frozen=True)
class Parameter:
    """One named scalar: value, bounds and whether an optimiser may change it.

    Parameters
    ----------
    name : str
    value : float
        Finite and within ``[min, max]``.
    min, max : float
        Bounds (radians or metres for joints; unbounded by default).
    vary : bool
        False holds the value fixed in a fit.

    Examples
    --------
    >>> Parameter("door.q", 0.5, 0.0, 1.6).vary
    True
    """

    name: str
    value: float
    min: float = -math.inf
    max: float = math.inf
    vary: bool = True

    def __post_init__(self):
        if not (self.min <= self.max):
            raise ValueError(f"parameter {self.name}: min {self.min} > max {self.max}")
        if not math.isfinite(self.value):
            raise ValueError(f"parameter {self.name}: value must be finite, got {self.value}")
        if not (self.min - 1e-12 <= self.value <= self.max + 1e-12):
            raise ValueError(
                f"parameter {self.name}: value {self.value} outside [{self.min}, {self.max}]"
            )


class Parameters:
    """An ordered set of :class:`Parameter`, compiled to a flat vector.

    Only parameters with ``vary=True`` enter the vector; fixed ones keep their
    stored value.  :meth:`vector` and :meth:`bounds` are what CasADi and
    NLopt take; :meth:`values` turns a vector (numbers or CasADi symbols)
    back into named values.

    Parameters
    ----------
    params : iterable of Parameter

    Examples
    --------
    >>> P = Parameters([Parameter("a", 1.0, 0.0, 2.0), Parameter("b", 3.0, vary=False)])
    >>> P.vector(), P.bounds()
    (array([1.]), (array([0.]), array([2.])))
    >>> P.values([1.5])
    {'a': np.float64(1.5), 'b': 3.0}
    """

    def __init__(self, params=()):
        self._p: "OrderedDict[str, Parameter]" = OrderedDict()
        for p in params:
            self.add(p)

    def add(self, p: Parameter) -> None:
        self._p[p.name] = p

    def __getitem__(self, name) -> Parameter:
        try:
            return self._p[name]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}; known: {list(self._p)}") from None

    def __contains__(self, name) -> bool:
        return name in self._p

    def __iter__(self):
        return iter(self._p.values())

    def __len__(self) -> int:
        return len(self._p)

    def names(self, varying_only=True):
        return [p.name for p in self if p.vary or not varying_only]

    def copy(self) -> "Parameters":
        return Parameters(self._p.values())

    def set(self, name, value=None, *, min=None, max=None, vary=None, clip=False) -> None:
        """Change one parameter; ``clip=True`` clips ``value`` into its bounds."""
        p = self[name]
        kw = {}
        if min is not None:
            kw["min"] = float(min)
        if max is not None:
            kw["max"] = float(max)
        if vary is not None:
            kw["vary"] = bool(vary)
        p = replace(p, **kw) if kw else p
        if value is not None:
            v = float(value)
            if clip:
                v = float(np.clip(v, p.min, p.max))
            p = replace(p, value=v)
        self._p[name] = p

    def vector(self) -> np.ndarray:
        """Values of the varying parameters, in order."""
        return np.array([p.value for p in self if p.vary], dtype=float)

    def bounds(self):
        """``(lower, upper)`` arrays of the varying parameters."""
        lo = np.array([p.min for p in self if p.vary], dtype=float)
        hi = np.array([p.max for p in self if p.vary], dtype=float)
        return lo, hi

    def values(self, x=None) -> dict:
        """Named values; the varying ones from the flat vector ``x`` if given
        (numpy or CasADi), the fixed ones from their stored values."""
        if x is None:
            return {p.name: p.value for p in self}
        n = sum(p.vary for p in self)
        if not is_symbolic(x):
            x = np.asarray(x, dtype=float).ravel()
            if x.shape != (n,):
                raise ValueError(f"x must have {n} entries (the varying parameters), got {x.shape}")
        out, k = {}, 0
        for p in self:
            if p.vary:
                out[p.name] = x[k]
                k += 1
            else:
                out[p.name] = p.value
        return out

    def updated(self, x) -> "Parameters":
        """A copy with the varying values replaced by the numeric vector ``x``."""
        new = self.copy()
        for name, v in self.values(np.asarray(x, dtype=float)).items():
            new.set(name, v)
        return new

    def to_dict(self) -> dict:
        return {
            p.name: {"value": p.value, "min": p.min, "max": p.max, "vary": p.vary} for p in self
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Parameters":
        return cls(Parameter(k, float(v["value"]), float(v["min"]), float(v["max"]), bool(v["vary"]))
                   for k, v in d.items())

    def __repr__(self) -> str:
        return f"Parameters({len(self)} parameters, {sum(p.vary for p in self)} varying)"


# --------------------------------------------------------------------------
# small linear algebra that works for numpy and CasADi
def _vec(values):
    if is_symbolic(*values):
        import casadi

        return casadi.vertcat(*values)
    return np.array([float(v) for v in values])


def matmul(A, B):
    """3x3 product for numpy arrays and CasADi matrices alike."""
    if is_symbolic(A, B):
        import casadi

        return casadi.mtimes(casadi.DM(A) if isinstance(A, np.ndarray) else A,
                             casadi.DM(B) if isinstance(B, np.ndarray) else B)
    return np.asarray(A) @ np.asarray(B)


def matvec(A, v):
    """Matrix times a 3-vector, numpy or CasADi."""
    if is_symbolic(A, v):
        import casadi

        A = casadi.DM(A) if isinstance(A, np.ndarray) else A
        v = casadi.DM(np.asarray(v, float)) if isinstance(v, np.ndarray) else v
        return casadi.mtimes(A, v)
    return np.asarray(A) @ np.asarray(v)


def _rotvec(values, prefix):
    return _vec([values[f"{prefix}_x"], values[f"{prefix}_y"], values[f"{prefix}_z"]])


def _scale(values, part):
    return _vec([values[f"{part}.sx"], values[f"{part}.sy"], values[f"{part}.sz"]])


def _mul(a, b):
    """Elementwise product of two 3-vectors."""
    if is_symbolic(a, b):
        import casadi

        a = casadi.DM(np.asarray(a, float)) if isinstance(a, np.ndarray) else a
        b = casadi.DM(np.asarray(b, float)) if isinstance(b, np.ndarray) else b
    return a * b


# --------------------------------------------------------------------------
# forward kinematics
def leaf_point_transform(part, root_scale, leaf_scale, q):
    """Function mapping a rest point (root frame) attached to leaf ``part`` to
    its posed position in the root frame, and the leaf's posed rotation.

    The pivot follows the root's per-axis scale, the leaf's offset from its
    pivot follows the leaf's own scale (in the leaf's frame), and the joint
    turns about (revolute) or slides along (prismatic) the axis.
    """
    j = part.joint
    Rj = part.matrix
    pivot = _mul(root_scale, j.pivot)
    if j.type == "revolute":
        Rq = matrix_from_axis_angle(_vec([j.axis[0] * q, j.axis[1] * q, j.axis[2] * q]))
        Rpose = matmul(Rq, Rj)
    else:
        Rq = None
        Rpose = Rj

    def transform(point_rest):
        d_local = Rj.T @ (np.asarray(point_rest, float) - j.pivot)
        d = matvec(Rj, _mul(matvec(np.abs(Rj.T), leaf_scale), d_local))
        if Rq is not None:
            return pivot + matvec(Rq, d)
        return pivot + d + _vec([j.axis[0] * q, j.axis[1] * q, j.axis[2] * q])

    return transform, Rpose


def pose_object(template, values):
    """Posed primitives of an object template.

    Returns ``{part: (size, eps, translation, R)}`` in the camera frame, the
    entries numpy arrays or CasADi expressions.  Also usable for any rest
    point on a part through :func:`object_point`.
    """
    R0 = matrix_from_axis_angle(_rotvec(values, "rot"))
    t0 = _vec([values["tx"], values["ty"], values["tz"]])
    root = template.root
    s_root = _scale(values, root.name)
    # the root's scale acts along the template axes; its size is along the
    # part's own axes (a permutation of them for the axis-aligned rest
    # rotations templates use)
    perm = np.abs(root.matrix.T)
    out = {root.name: (_mul(matvec(perm, s_root), root.size), root.eps, t0, matmul(R0, root.matrix))}
    for part in template.leaves:
        s = _scale(values, part.name)
        transform, Rp = leaf_point_transform(part, s_root, s, values[f"{part.name}.q"])
        c = transform(part.translation)
        s_local = matvec(np.abs(part.matrix.T), s)
        out[part.name] = (_mul(s_local, part.size), part.eps, matvec(R0, c) + t0, matmul(R0, Rp))
    return out


def object_point(template, values, part_name, point_rest):
    """World position of a rest point (root frame) rigidly attached to a part."""
    R0 = matrix_from_axis_angle(_rotvec(values, "rot"))
    t0 = _vec([values["tx"], values["ty"], values["tz"]])
    s_root = _scale(values, template.root.name)
    part = template.part(part_name)
    if part.parent is None:
        return matvec(R0, _mul(s_root, np.asarray(point_rest, float))) + t0
    transform, _ = leaf_point_transform(part, s_root, _scale(values, part.name), values[f"{part.name}.q"])
    return matvec(R0, transform(point_rest)) + t0


def human_transforms(template, values, only=None):
    """Global rigid transforms ``{part: (R, t)}`` of the human's parts, so that
    a rest point ``x`` of part ``k`` is posed at ``R_k x + t_k``.  With
    ``only`` (a part name), just that part's chain from the root."""
    R0 = matrix_from_axis_angle(_rotvec(values, "rot"))
    t0 = _vec([values["tx"], values["ty"], values["tz"]])
    scale = values.get("scale", 1.0)
    out = {}
    parts = template.parts
    if only is not None:
        chain, p = [], template.part(only)
        while p is not None:
            chain.append(p)
            p = template.part(p.parent) if p.parent is not None else None
        parts = chain[::-1]
    for part in parts:  # parents come first
        j = np.asarray(part.joint.center, float)
        if part.parent is None:
            R = R0
            t = t0 - matvec(R0, j * 1.0) * scale
            out[part.name] = (R, t)
            continue
        Rp, tp = out[part.parent]
        L = matrix_from_euler_xyz(_vec([values[f"{part.name}.rx"], values[f"{part.name}.ry"],
                                         values[f"{part.name}.rz"]]))
        R = matmul(Rp, L)
        t = matvec(Rp, (j - matvec(L, j)) * scale) + tp
        out[part.name] = (R, t)
    return out


def pose_human(template, values):
    """Posed primitives ``{part: (size, eps, translation, R)}`` of the human."""
    scale = values.get("scale", 1.0)
    T = human_transforms(template, values)
    out = {"__transforms__": T}
    for part in template.parts:
        R, t = T[part.name]
        c = matvec(R, np.asarray(part.translation, float) * scale) + t
        out[part.name] = (np.asarray(part.size) * scale, part.eps, c, matmul(R, part.matrix))
    return out


def human_point(template, values, part_name, point_rest, transforms=None):
    """World position of a rest point rigidly attached to a human part
    (``transforms``: those of :func:`human_transforms`, if already known)."""
    scale = values.get("scale", 1.0)
    T = transforms if transforms is not None else human_transforms(template, values, only=part_name)
    R, t = T[part_name]
    return matvec(R, np.asarray(point_rest, float) * scale) + t
