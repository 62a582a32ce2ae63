"""Rotation conversions, named ``<to>_from_<from>``.

Quaternions are scalar first ``(w, x, y, z)``.  The functions used inside the
fitting problems (:func:`matrix_from_quaternion`, :func:`matrix_from_axis_angle`,
:func:`matrix_from_euler_xyz`) accept numpy arrays or CasADi symbols; the others
are numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from .backend import TINY, ops_for


def _components(v, n):
    return [v[i] for i in range(n)]


def matrix_from_quaternion(q):
    """Rotation matrix of a unit quaternion ``(w, x, y, z)``.

    The quaternion is normalised here, so a non-unit quaternion gives the
    rotation of its direction.  Returns ``(3, 3)`` (or ``(..., 3, 3)`` for a
    stack of numpy quaternions of shape ``(..., 4)``).
    """
    ops = ops_for(q)
    if ops.name == "numpy":
        q = np.asarray(q, dtype=float)
        w, x, y, z = (q if q.ndim == 1 else np.moveaxis(q, -1, 0))
    else:
        w, x, y, z = _components(q, 4)
    n = ops.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return ops.matrix3(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        ]
    )


def matrix_from_axis_angle(v):
    """Rotation matrix of a rotation vector ``v`` (axis times angle, radians).

    Rodrigues' formula, written so that its CasADi derivative is finite at
    ``v = 0``.
    """
    ops = ops_for(v)
    if ops.name == "numpy":
        v = np.asarray(v, dtype=float)
        vx, vy, vz = (v if v.ndim == 1 else np.moveaxis(v, -1, 0))
    else:
        vx, vy, vz = _components(v, 3)
    th2 = vx * vx + vy * vy + vz * vz
    th = ops.sqrt(th2 + TINY)
    # sin(t)/t and (1-cos(t))/t^2, both smooth through zero with TINY
    s = ops.sin(th) / th
    c = (1 - ops.cos(th)) / (th2 + TINY)
    return ops.matrix3(
        [
            1 - c * (vy * vy + vz * vz), c * vx * vy - s * vz, c * vx * vz + s * vy,
            c * vx * vy + s * vz, 1 - c * (vx * vx + vz * vz), c * vy * vz - s * vx,
            c * vx * vz - s * vy, c * vy * vz + s * vx, 1 - c * (vx * vx + vy * vy),
        ]
    )


def matrix_from_euler_xyz(angles):
    """``Rx(a) @ Ry(b) @ Rz(c)`` for ``angles = (a, b, c)`` in radians."""
    ops = ops_for(angles)
    if ops.name == "numpy":
        angles = np.asarray(angles, dtype=float)
        a, b, c = (angles if angles.ndim == 1 else np.moveaxis(angles, -1, 0))
    else:
        a, b, c = _components(angles, 3)
    ca_, sa = ops.cos(a), ops.sin(a)
    cb, sb = ops.cos(b), ops.sin(b)
    cc, sc = ops.cos(c), ops.sin(c)
    return ops.matrix3(
        [
            cb * cc, -cb * sc, sb,
            sa * sb * cc + ca_ * sc, -sa * sb * sc + ca_ * cc, -sa * cb,
            -ca_ * sb * cc + sa * sc, ca_ * sb * sc + sa * cc, ca_ * cb,
        ]
    )


def matrix_from_axis_and_angle(axis, angle):
    """Rotation by ``angle`` (radians) about the unit vector ``axis``."""
    ops = ops_for(angle)
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    if ops.name == "numpy":
        return matrix_from_axis_angle(axis * np.asarray(angle, dtype=float)[..., None])
    import casadi

    return matrix_from_axis_angle(casadi.vertcat(*(float(a) * angle for a in axis)))


def matrix_turning(a, b):
    """The smallest rotation that turns the direction ``a`` onto ``b``
    (3-vectors, any length; numpy): about ``a x b``, by the angle between
    them, or half a turn about an axis normal to ``a`` when they are
    opposite."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    axis, c = np.cross(a, b), float(np.clip(a @ b, -1.0, 1.0))
    if np.linalg.norm(axis) < 1e-9:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
    return matrix_from_axis_and_angle(axis, math.acos(c))


def quaternion_from_matrix(R):
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of rotation matrix ``R``."""
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"R must have shape (..., 3, 3), got {R.shape}")
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for k, m in enumerate(flat):
        tr = np.trace(m)
        if tr > 0:
            s = 2.0 * np.sqrt(tr + 1.0)
            q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
        elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
            s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
        elif m[1, 1] > m[2, 2]:
            s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
        q = np.asarray(q)
        q /= np.linalg.norm(q)
        out[k] = q if q[0] >= 0 else -q
    return out.reshape(R.shape[:-2] + (4,))


def axis_angle_from_matrix(R):
    """Rotation vector (axis times angle, radians, angle in [0, pi]) of ``R``."""
    q = quaternion_from_matrix(R)
    w = np.clip(q[..., 0], -1.0, 1.0)
    angle = 2.0 * np.arccos(w)
    s = np.sqrt(np.maximum(1.0 - w * w, 0.0))
    axis = np.where(s[..., None] > 1e-12, q[..., 1:] / np.maximum(s, 1e-12)[..., None], 0.0)
    return axis * angle[..., None]


def quaternion_multiply(q1, q2):
    """Hamilton product ``q1 * q2`` (apply ``q2`` first)."""
    w1, x1, y1, z1 = np.moveaxis(np.asarray(q1, float), -1, 0)
    w2, x2, y2, z2 = np.moveaxis(np.asarray(q2, float), -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def rotation_angle_between(R1, R2):
    """Angle in radians of the relative rotation ``R1^T R2``."""
    R = np.swapaxes(np.asarray(R1, float), -1, -2) @ np.asarray(R2, float)
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def log_haar_density(v):
    """Log density of the uniform (Haar) measure on rotations in rotation-
    vector coordinates ``v`` (..., 3): ``log(2 (1 - cos t) / t**2)`` with
    ``t = |v|``, 0 at ``t = 0`` and ``-inf`` from ``t = 2 pi`` on.

    A flat density over rotation vectors is not flat over rotations; with
    this factor it is, and inside the ball ``t < 2 pi`` every rotation but
    the identity has exactly two rotation vectors (``v`` and ``v - 2 pi
    v / t``), so each is counted equally.

    >>> round(float(log_haar_density(np.zeros(3))), 6), bool(np.isneginf(log_haar_density([0.0, 0.0, 7.0])))
    (0.0, True)
    """
    t = np.linalg.norm(np.asarray(v, float), axis=-1)
    with np.errstate(divide="ignore"):
        # 2 (1 - cos t) / t^2 = (sin(t/2) / (t/2))^2, numpy's sinc(t / 2 pi) squared
        out = 2.0 * np.log(np.abs(np.sinc(t / (2.0 * np.pi))))
    return np.where(t < 2.0 * np.pi, out, -np.inf)


def random_rotation(rng):
    """A rotation matrix drawn uniformly (Haar measure) with generator ``rng``."""
    q = rng.normal(size=4)
    return matrix_from_quaternion(q / np.linalg.norm(q))
