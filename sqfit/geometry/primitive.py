"""The :class:`Superquadric` object: validated parameters in front of the pure
functions of :mod:`sqfit.geometry.superquadric`."""

from __future__ import annotations

import numpy as np

from . import constants
from . import superquadric as sq
from .backend import is_symbolic
from .rotations import matrix_from_quaternion, quaternion_from_matrix


def _vector(value, n, name):
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_size(size, name="size"):
    """``size`` as a (3,) float array, raising ValueError unless all > 0."""
    arr = _vector(size, 3, name)
    if np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0 in every axis (metres), got {arr.tolist()}")
    return arr


def check_eps(eps, name="eps"):
    """``eps`` as a (2,) float array, raising ValueError outside [0.1, 1.9]."""
    arr = _vector(eps, 2, name)
    if np.any(arr < constants.EPS_MIN) or np.any(arr > constants.EPS_MAX):
        raise ValueError(
            f"{name} must lie in [{constants.EPS_MIN}, {constants.EPS_MAX}], got {arr.tolist()}"
        )
    return arr


def check_quaternion(q, name="rotation"):
    """``q`` normalised to a unit quaternion (w, x, y, z); zero raises."""
    arr = _vector(q, 4, name)
    n = np.linalg.norm(arr)
    if n < 1e-12:
        raise ValueError(f"{name} must be a non-zero quaternion (w, x, y, z), got {arr.tolist()}")
    return arr / n


def check_points(points, name="points"):
    """``points`` as an (n, 3) float array of finite values."""
    arr = np.asarray(points, dtype=float)
    if arr.ndim == 1 and arr.shape == (3,):
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


class Superquadric:
    """One superquadric primitive.

    Parameters
    ----------
    size : (3,) float, metres
        Semi-axes ``(a1, a2, a3)``, all > 0.
    eps : (2,) float
        Shape exponents ``(e1, e2)`` in ``[0.1, 1.9]``.
    translation : (3,) float, metres
        Centre in the world (camera) frame: x right, y down, z forward.
    rotation : (4,) float
        Quaternion ``(w, x, y, z)`` from the primitive's frame to the world.
        A non-unit quaternion is normalised; a zero one raises ValueError.

    Examples
    --------
    >>> box = Superquadric((0.1, 0.2, 0.3), (0.1, 0.1))
    >>> float(box.implicit([[0.0, 0.0, 0.3]])[0])  # doctest: +ELLIPSIS
    1.0...
    """

    def __init__(self, size, eps, translation=(0.0, 0.0, 0.0), rotation=(1.0, 0.0, 0.0, 0.0)):
        self.size = check_size(size)
        self.eps = check_eps(eps)
        self.translation = _vector(translation, 3, "translation")
        self.rotation = check_quaternion(rotation)
        self.matrix = matrix_from_quaternion(self.rotation)

    @classmethod
    def from_matrix(cls, size, eps, translation, matrix):
        """A primitive from a rotation matrix.

        With CasADi inputs the result is symbolic: it holds the expressions
        unchecked and only the formula methods (``implicit``,
        ``radial_distance``, ``surface``) may be used on it.
        """
        if is_symbolic(size, eps, translation, matrix):
            obj = cls.__new__(cls)
            obj.size, obj.eps, obj.translation, obj.matrix = size, eps, translation, matrix
            obj.rotation = None
            return obj
        R = np.asarray(matrix, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-5):
            raise ValueError("matrix must be a (3, 3) rotation matrix")
        return cls(size, eps, translation, quaternion_from_matrix(R))

    @property
    def symbolic(self) -> bool:
        """True when the parameters are CasADi expressions."""
        return self.rotation is None

    # formulas ---------------------------------------------------------------
    def _pts(self, points):
        return points if self.symbolic or is_symbolic(points) else check_points(points)

    def implicit(self, points):
        """Inside-outside function F at world ``points`` (n, 3): 1 on the
        surface, < 1 inside, > 1 outside."""
        return sq.inside_outside(self._pts(points), self.size, self.eps, self.translation, self.matrix)

    def radial_distance(self, points):
        """Distance (metres) from ``points`` to the surface along the ray
        through the centre (the EMS residual)."""
        return sq.radial_distance(self._pts(points), self.size, self.eps, self.translation, self.matrix)

    def normals(self, points):
        """Outward unit normals (n, 3) at world ``points``."""
        return sq.normals(check_points(points), self.size, self.eps, self.translation, self.matrix)

    def surface(self, eta, omega):
        """World points of the explicit surface r(eta, omega), shape (..., 3)."""
        out = sq.surface(eta, omega, self.size, self.eps, self.translation, self.matrix)
        return out if self.symbolic else np.stack(out, axis=-1)

    def sample(self, n, rng=None):
        """``n`` points close to uniform in surface area.

        Returns ``(points (n, 3), eta_omega (n, 2))``.
        """
        if int(n) < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        return sq.sample_surface(int(n), self.size, self.eps, self.translation, self.matrix, rng)

    def to_trimesh(self, n_eta=24, n_omega=48):
        """A closed, watertight :class:`trimesh.Trimesh` of the surface."""
        import trimesh

        v, f = sq.mesh_arrays(self.size, self.eps, self.translation, self.matrix, n_eta, n_omega)
        return trimesh.Trimesh(v, f, process=True)

    def corners(self):
        """Corners (8, 3) of the oriented bounding box."""
        return sq.box_corners(self.size, self.translation, self.matrix)

    @property
    def volume(self) -> float:
        """Closed-form volume (m^3) from the beta-function formula."""
        from scipy.special import beta

        a1, a2, a3 = self.size
        e1, e2 = self.eps
        return float(
            2 * a1 * a2 * a3 * e1 * e2 * beta(e1 / 2 + 1, e1) * beta(e2 / 2, e2 / 2)
        )

    # records ----------------------------------------------------------------
    def to_record(self, name=None) -> dict:
        """The primitive record shared by templates, ground truth and results."""
        rec = {
            "size": self.size.tolist(),
            "eps": self.eps.tolist(),
            "translation": self.translation.tolist(),
            "rotation": self.rotation.tolist(),
        }
        if name is not None:
            rec = {"name": name, **rec}
        return rec

    @classmethod
    def from_record(cls, rec: dict) -> "Superquadric":
        """Inverse of :meth:`to_record` (the ``name`` key is ignored)."""
        for key in ("size", "eps", "translation", "rotation"):
            if key not in rec:
                raise ValueError(f"primitive record is missing {key!r}: {sorted(rec)}")
        return cls(rec["size"], rec["eps"], rec["translation"], rec["rotation"])

    def __repr__(self) -> str:
        if self.symbolic:
            return "Superquadric(<symbolic>)"
        f = lambda a: "(" + ", ".join(f"{v:.4g}" for v in a) + ")"  # noqa: E731
        return (
            f"Superquadric(size={f(self.size)}, eps={f(self.eps)}, "
            f"translation={f(self.translation)}, rotation={f(self.rotation)})"
        )
