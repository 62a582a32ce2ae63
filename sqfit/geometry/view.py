"""An upright object's rotation as it is seen along its viewing ray: a yaw
about its up axis and the camera's elevation above its ground plane.

The rotation search and the regressor describe an object's rotation
(template frame to camera) as ``R = ray_rotation(ray) @ elevation_view(e) @
yaw(theta)``:

- ``ray_rotation(ray)`` turns the optical axis onto the ray through the
  object (a pan then a tilt, so the image's horizon stays level);
- ``elevation_view(e)`` is a camera ``e`` radians above the object's ground
  plane, looking at it;
- ``yaw(theta)`` turns the object about its up axis (template +y): at
  ``theta = 0`` its front (template +z) faces the camera, at ``pi`` it faces
  away (the front/back flip).

Described along its own ray, an object's appearance depends on ``(theta,
e)`` alone, wherever it is in the image.
"""

from __future__ import annotations

import math

import numpy as np

from .camera import look_at
from .placement import yaw as yaw_matrix


def ray_rotation(ray):
    """The rotation (3, 3) taking the optical axis (0, 0, 1) to ``ray``, its
    columns the ray's right, down and forward directions."""
    z = np.asarray(ray, float)
    z = z / np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    n = np.linalg.norm(x)
    if n < 1e-9:
        raise ValueError(f"ray must not be vertical, got {ray!r}")
    x /= n
    return np.stack([x, np.cross(z, x), z], axis=1)


def elevation_view(elevation):
    """World-to-camera rotation of a camera ``elevation`` radians above the
    ground plane, looking at the origin (y-up world)."""
    return look_at(np.array([0.0, math.sin(elevation), math.cos(elevation)]), np.zeros(3))[0]


def view_rotation(theta, elevation, ray=(0.0, 0.0, 1.0)):
    """The object rotation (template to camera) of yaw ``theta`` seen from
    ``elevation`` along ``ray`` (radians)."""
    return ray_rotation(ray) @ elevation_view(elevation) @ yaw_matrix(theta)


def view_angles(R, ray=(0.0, 0.0, 1.0)):
    """``(theta, elevation)`` of an object rotation ``R`` seen along ``ray``:
    the inverse of :func:`view_rotation` for an upright object (a tilted one
    gets the angles of its up axis and of its front about it).

    Examples
    --------
    >>> theta, e = view_angles(view_rotation(2.0, 0.3, [0.2, -0.1, 1.0]), [0.2, -0.1, 1.0])
    >>> round(theta, 6), round(e, 6)
    (2.0, 0.3)
    """
    A = ray_rotation(ray).T @ np.asarray(R, float)
    e = math.asin(float(np.clip(-A[2, 1], -1.0, 1.0)))
    M = elevation_view(e).T @ A
    return math.atan2(M[0, 2], M[2, 2]), e
