"""Superquadric geometry as pure functions, for numpy and CasADi alike.

A superquadric has size ``a = (a1, a2, a3)`` (metres), shape exponents
``eps = (e1, e2)`` in ``[0.1, 1.9]``, a translation and a rotation matrix (or
quaternion ``(w, x, y, z)`` in :class:`Superquadric`).  In its own frame the
surface is

    r(eta, omega) = (a1 C(eta, e1) C(omega, e2), a2 C(eta, e1) S(omega, e2), a3 S(eta, e1))

with ``C(t, e) = sign(cos t) |cos t|^e`` (likewise ``S``), ``eta`` in
``[-pi/2, pi/2]`` and ``omega`` in ``[-pi, pi]``; the inside-outside function is

    F(x) = (|x/a1|^(2/e2) + |y/a2|^(2/e2))^(e2/e1) + |z/a3|^(2/e1),

1 on the surface and below 1 inside.

Every function that the fitting problems differentiate (``inside_outside``,
``radial_distance``, ``surface``, ``world_to_local``, ``local_to_world``)
is written once against :mod:`sqfit.geometry.backend`, so it takes numpy arrays
(vectorised: parameters of shape ``(m, k)`` with points ``(n, 3)`` give
``(m, n)``) or CasADi symbols.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .backend import NUMPY, TINY, ops_for, spow


# --------------------------------------------------------------------------
# frames
def _split_points(points, ops):
    """Coordinates ``(x, y, z)`` of ``points`` as the backend expects them."""
    if ops.name == "numpy":
        p = np.asarray(points, dtype=float)
        return p[..., 0], p[..., 1], p[..., 2]
    import casadi

    if isinstance(points, np.ndarray):
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return tuple(casadi.DM(p[:, k]) for k in range(3))
    if isinstance(points, (list, tuple)):
        return tuple(points)
    return points[:, 0], points[:, 1], points[:, 2]


def world_to_local(points, translation, R):
    """Coordinates of world ``points`` in the frame of a primitive.

    ``p_local = R^T (p - t)``.  Returns the tuple ``(x, y, z)``.
    """
    coords = tuple(points) if isinstance(points, (list, tuple)) else (points,)
    ops = ops_for(*coords, translation, R)  # a list of CasADi coordinates is symbolic too
    x, y, z = _split_points(points, ops)
    dx = x - ops.param(translation, 0)
    dy = y - ops.param(translation, 1)
    dz = z - ops.param(translation, 2)
    e = ops.entry
    return (
        e(R, 0, 0) * dx + e(R, 1, 0) * dy + e(R, 2, 0) * dz,
        e(R, 0, 1) * dx + e(R, 1, 1) * dy + e(R, 2, 1) * dz,
        e(R, 0, 2) * dx + e(R, 1, 2) * dy + e(R, 2, 2) * dz,
    )


def local_to_world(xyz, translation, R):
    """World coordinates ``R p + t`` of local coordinates ``xyz = (x, y, z)``."""
    x, y, z = xyz
    ops = ops_for(x, y, z, translation, R)
    e = ops.entry
    return (
        e(R, 0, 0) * x + e(R, 0, 1) * y + e(R, 0, 2) * z + ops.param(translation, 0),
        e(R, 1, 0) * x + e(R, 1, 1) * y + e(R, 1, 2) * z + ops.param(translation, 1),
        e(R, 2, 0) * x + e(R, 2, 1) * y + e(R, 2, 2) * z + ops.param(translation, 2),
    )


# --------------------------------------------------------------------------
# implicit form
def inside_outside_local(xyz, size, eps):
    """The inside-outside function F at local coordinates ``xyz``."""
    x, y, z = xyz
    ops = ops_for(x, y, z, size, eps)
    a1, a2, a3 = (ops.param(size, i) for i in range(3))
    e1, e2 = ops.param(eps, 0), ops.param(eps, 1)
    fx = (ops.abs(x / a1) + TINY) ** (2.0 / e2)
    fy = (ops.abs(y / a2) + TINY) ** (2.0 / e2)
    fz = (ops.abs(z / a3) + TINY) ** (2.0 / e1)
    return (fx + fy) ** (e2 / e1) + fz


def inside_outside(points, size, eps, translation, R):
    """F (paper eq. 1) at world ``points``: 1 on the surface, < 1 inside."""
    return inside_outside_local(world_to_local(points, translation, R), size, eps)


def radial_distance_local(xyz, size, eps):
    """EMS radial distance ``|x| |1 - F^(-e1/2)|`` at local coordinates.

    It is the distance from the point to the surface along the ray through the
    primitive's centre: zero on the surface, positive elsewhere.
    """
    x, y, z = xyz
    ops = ops_for(x, y, z, size, eps)
    e1 = ops.param(eps, 0)
    F = inside_outside_local(xyz, size, eps)
    r = ops.sqrt(x * x + y * y + z * z + TINY)
    return r * ops.abs(1.0 - F ** (-e1 / 2.0))


def radial_distance(points, size, eps, translation, R):
    """EMS radial distance at world ``points`` (metres)."""
    return radial_distance_local(world_to_local(points, translation, R), size, eps)


def gradient_local(xyz, size, eps):
    """Gradient of F with respect to local coordinates, as ``(gx, gy, gz)``."""
    x, y, z = xyz
    ops = ops_for(x, y, z, size, eps)
    a1, a2, a3 = (ops.param(size, i) for i in range(3))
    e1, e2 = ops.param(eps, 0), ops.param(eps, 1)
    A = (ops.abs(x / a1) + TINY) ** (2.0 / e2) + (ops.abs(y / a2) + TINY) ** (2.0 / e2)
    k = (2.0 / e1) * A ** (e2 / e1 - 1.0)
    gx = k * spow(ops, x / a1, 2.0 / e2 - 1.0) / a1
    gy = k * spow(ops, y / a2, 2.0 / e2 - 1.0) / a2
    gz = (2.0 / e1) * spow(ops, z / a3, 2.0 / e1 - 1.0) / a3
    return gx, gy, gz


def normals(points, size, eps, translation, R):
    """Outward unit normals (world frame) of F's level set through ``points``.

    numpy only; ``points`` is ``(n, 3)`` and the result ``(n, 3)``.
    """
    g = gradient_local(world_to_local(points, translation, R), size, eps)
    n = np.stack(local_to_world(g, np.zeros(3), R), axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


# --------------------------------------------------------------------------
# explicit form
def surface_local(eta, omega, size, eps):
    """The explicit surface ``r(eta, omega)`` in the primitive's frame."""
    ops = ops_for(eta, omega, size, eps)
    a1, a2, a3 = (ops.param(size, i) for i in range(3))
    e1, e2 = ops.param(eps, 0), ops.param(eps, 1)
    ce = spow(ops, ops.cos(eta), e1)
    return (
        a1 * ce * spow(ops, ops.cos(omega), e2),
        a2 * ce * spow(ops, ops.sin(omega), e2),
        a3 * spow(ops, ops.sin(eta), e1),
    )


def surface(eta, omega, size, eps, translation, R):
    """World points of the explicit surface at angles ``(eta, omega)``."""
    return local_to_world(surface_local(eta, omega, size, eps), translation, R)


def normal_local(eta, omega, size, eps):
    """Outward normal (not normalised) of the explicit surface, local frame."""
    ops = ops_for(eta, omega, size, eps)
    a1, a2, a3 = (ops.param(size, i) for i in range(3))
    e1, e2 = ops.param(eps, 0), ops.param(eps, 1)
    ce = spow(ops, ops.cos(eta), 2.0 - e1)
    return (
        ce * spow(ops, ops.cos(omega), 2.0 - e2) / a1,
        ce * spow(ops, ops.sin(omega), 2.0 - e2) / a2,
        spow(ops, ops.sin(eta), 2.0 - e1) / a3,
    )


def angles_local(xyz, size, eps):
    """``(eta, omega)`` of local points: exact on the surface, the angles of
    the radial projection onto it elsewhere (the paper's UV coordinates)."""
    x, y, z = xyz
    ops = ops_for(x, y, z, size, eps)
    a1, a2, a3 = (ops.param(size, i) for i in range(3))
    e1, e2 = ops.param(eps, 0), ops.param(eps, 1)
    omega = ops.atan2(spow(ops, y / a2, 1.0 / e2), spow(ops, x / a1, 1.0 / e2))
    A = (ops.abs(x / a1) + TINY) ** (2.0 / e2) + (ops.abs(y / a2) + TINY) ** (2.0 / e2)
    eta = ops.atan2(spow(ops, z / a3, 1.0 / e1), A ** (e2 / (2.0 * e1)))
    return eta, omega


# --------------------------------------------------------------------------
# grids, sampling and meshes (numpy)
def _dense_quadrant(e, dense):
    """Angles in [0, pi/2] that resolve the superellipse of exponent ``e``:
    uniform in the angle and uniform in each coordinate (for small ``e`` the
    flat sides are squeezed into a sliver of angles)."""
    u = np.linspace(0.0, 1.0, dense)
    return np.unique(np.concatenate([
        np.linspace(0.0, np.pi / 2, dense),
        np.arccos(np.clip(u ** (1.0 / e), 0.0, 1.0)),
        np.arcsin(np.clip(u ** (1.0 / e), 0.0, 1.0)),
    ]))


def equal_distance_angles(e, a, b, n, lo, hi, dense=1024):
    """``n`` angles in ``[lo, hi]`` equally spaced in arc length along the
    superellipse ``(a C(t, e), b S(t, e))`` (equal-distance sampling).
    ``[lo, hi]`` is ``[-pi/2, pi/2]`` or ``[-pi, pi]``."""
    q = _dense_quadrant(e, dense)
    half = np.concatenate([-q[::-1], q[1:]])  # [-pi/2, pi/2]
    if hi - lo > np.pi + 1e-9:
        t = np.concatenate([half - np.pi, half[1:], half[1:] + np.pi])
        t = t[(t >= -np.pi - 1e-12) & (t <= np.pi + 1e-12)]
    else:
        t = half
    t = np.unique(np.clip(t, lo, hi))
    px = a * spow(NUMPY, np.cos(t), e)
    py = b * spow(NUMPY, np.sin(t), e)
    seg = np.hypot(np.diff(px), np.diff(py))
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.linspace(lo, hi, n)
    return np.interp(np.linspace(0.0, s[-1], n), s, t)


def angle_grid(size, eps, n_eta, n_omega):
    """Equal-distance ``eta`` (``n_eta`` values, poles included) and ``omega``
    (``n_omega`` values over ``[-pi, pi)``) for one primitive."""
    a1, a2, a3 = (float(v) for v in size)
    e1, e2 = (float(v) for v in eps)
    eta = equal_distance_angles(e1, 0.5 * (a1 + a2), a3, n_eta, -np.pi / 2, np.pi / 2)
    omega = equal_distance_angles(e2, a1, a2, n_omega + 1, -np.pi, np.pi)[:-1]
    return eta, omega


def sample_surface(n, size, eps, translation, R, rng=None, grid=(48, 96)):
    """``n`` surface points close to uniform in area, with their ``(eta, omega)``.

    An equal-distance angle grid cuts the surface into small triangles; a
    triangle is drawn with probability proportional to its area, a point
    uniformly inside it, and the point is moved radially onto the surface
    (area-weighted resampling of a fine polyhedral approximation; the radial
    move distorts areas only to second order in the cell size).
    Returns ``(points (n, 3), eta_omega (n, 2))``.
    """
    rng = np.random.default_rng(rng)
    tris, twice_area = _grid_triangles(size, eps, grid)
    area = 0.5 * np.concatenate(twice_area)
    k = rng.choice(len(tris), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    T = tris[k]
    p = T[:, 0] + u[:, None] * (T[:, 1] - T[:, 0]) + v[:, None] * (T[:, 2] - T[:, 0])
    xyz = (p[:, 0], p[:, 1], p[:, 2])
    F = inside_outside_local(xyz, size, eps)
    p = p * (F ** (-float(eps[0]) / 2.0))[:, None]
    e, w = angles_local((p[:, 0], p[:, 1], p[:, 2]), size, eps)
    pts = np.stack(surface(e, w, size, eps, translation, R), axis=-1)
    return pts, np.stack([e, w], axis=-1)


def mesh_arrays(size, eps, translation, R, n_eta=24, n_omega=48):
    """Vertices ``(v, 3)`` and faces ``(f, 3)`` of a closed, outward-facing
    triangle mesh of one superquadric (rings of equal-distance angles and one
    vertex at each pole)."""
    eta, omega = angle_grid(size, eps, n_eta + 2, n_omega)
    eta = eta[1:-1]
    E, W = np.meshgrid(eta, omega, indexing="ij")
    ring = np.stack(surface_local(E.ravel(), W.ravel(), size, eps), axis=-1)
    a3 = float(size[2])
    verts = np.vstack([[[0.0, 0.0, -a3]], ring, [[0.0, 0.0, a3]]])
    nr, nw = len(eta), len(omega)
    idx = 1 + np.arange(nr * nw).reshape(nr, nw)
    nxt = np.roll(idx, -1, axis=1)
    faces = []
    # bottom cap (eta = -pi/2), rings, top cap; winding gives outward normals
    faces.append(np.stack([np.zeros(nw, int), nxt[0], idx[0]], axis=1))
    for r in range(nr - 1):
        faces.append(np.stack([idx[r], nxt[r], nxt[r + 1]], axis=1))
        faces.append(np.stack([idx[r], nxt[r + 1], idx[r + 1]], axis=1))
    top = len(verts) - 1
    faces.append(np.stack([np.full(nw, top), idx[-1], nxt[-1]], axis=1))
    faces = np.vstack(faces)
    world = np.stack(local_to_world(tuple(verts.T), translation, R), axis=-1)
    return world, faces


def box_corners(size, translation, R):
    """The 8 corners ``(8, 3)`` of the primitive's oriented bounding box."""
    s = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    local = s * np.asarray(size, float)
    return local @ np.asarray(R, float).T + np.asarray(translation, float)


def surface_area(size, eps, grid=(48, 96)):
    """Surface area (m^2) from the fine polyhedral approximation that
    :func:`sample_surface` draws from (within about 0.5% of the true area)."""
    a, b = _grid_triangles(size, eps, grid)[1]
    return float(0.5 * (a.sum() + b.sum()))


def _grid_triangles(size, eps, grid):
    """:func:`_grid_cells` of plain arrays (cached: sampling a primitive
    first asks its area, then draws from the same triangles)."""
    return _grid_cells(tuple(float(v) for v in size), tuple(float(v) for v in eps), tuple(grid))


@lru_cache(maxsize=64)
def _grid_cells(size, eps, grid):
    """The fine polyhedral approximation of one primitive (local frame):
    the equal-distance angle grid's cells cut into two triangles each.
    Returns ``(triangles (m, 3, 3), (twice the areas of the first halves,
    of the second halves))``, the halves in the order of the triangles."""
    eta, omega = angle_grid(size, eps, grid[0], grid[1])
    omega = np.concatenate([omega, [omega[0] + 2 * np.pi]])
    E, W = np.meshgrid(eta, omega, indexing="ij")
    P = np.stack(surface_local(E, W, size, eps), axis=-1)
    p00, p01, p10, p11 = P[:-1, :-1], P[:-1, 1:], P[1:, :-1], P[1:, 1:]
    tri_a = np.stack([p00, p01, p10], axis=-2).reshape(-1, 3, 3)
    tri_b = np.stack([p11, p10, p01], axis=-2).reshape(-1, 3, 3)
    twice = tuple(np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=-1) for t in (tri_a, tri_b))
    tris = np.concatenate([tri_a, tri_b])
    for a in (tris, *twice):
        a.flags.writeable = False
    return tris, twice
