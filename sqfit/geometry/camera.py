"""Pinhole camera in OpenCV's convention: x right, y down, z forward; pixel
``(x, y)`` with the origin at the centre of the top-left pixel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import constants
from .backend import ops_for


def project_xy(K, x, y, z):
    """Pixel coordinates ``(u, v)`` of camera-frame points (numpy or CasADi)."""
    ops = ops_for(x, y, z)
    zz = ops.maximum(z, 1e-6)
    return K[0][0] * x / zz + K[0][2], K[1][1] * y / zz + K[1][2]


def resized_intrinsics(K, sx, sy):
    """The intrinsics of ``K`` for the image resized by ``sx`` across and
    ``sy`` down, pixel centres kept (``u' + 0.5 = sx (u + 0.5)``).

    >>> resized_intrinsics(np.diag([100.0, 100.0, 1.0]), 0.5, 0.5)[:2].tolist()
    [[50.0, 0.0, -0.25], [0.0, 50.0, -0.25]]
    """
    K = np.array(K, float)
    K[0] *= sx
    K[1] *= sy
    K[0, 2] += 0.5 * sx - 0.5
    K[1, 2] += 0.5 * sy - 0.5
    return K


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: intrinsics ``K`` and image size.

    Use :meth:`default` when the intrinsics are unknown: focal length from a
    50 degree field of view on the longer side, principal point at the image
    centre.  The camera frame has x right, y down and z forward; pixels
    have their origin at the centre of the top-left pixel.

    Parameters
    ----------
    K : (3, 3) float, pixels
        The intrinsic matrix (positive focal lengths).
    width, height : int
        The image size in pixels.

    Examples
    --------
    >>> cam = Camera.default(256, 256)
    >>> round(cam.focal, 1)
    274.5
    >>> cam.project([[0.0, 0.0, 2.0]])
    array([[127.5, 127.5]])
    """

    K: np.ndarray
    width: int
    height: int

    def __post_init__(self):
        K = np.asarray(self.K, dtype=float)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise ValueError(f"K must be a finite (3, 3) matrix, got shape {K.shape}")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError("K must have positive focal lengths K[0, 0] and K[1, 1]")
        if int(self.width) < 1 or int(self.height) < 1:
            raise ValueError(f"width and height must be >= 1, got {self.width} x {self.height}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @classmethod
    def default(cls, width: int, height: int) -> "Camera":
        """The documented default camera for an image of ``width`` x ``height``."""
        f = constants.default_focal(width, height)
        K = np.array([[f, 0, (width - 1) / 2.0], [0, f, (height - 1) / 2.0], [0, 0, 1.0]])
        return cls(K, width, height)

    @property
    def focal(self) -> float:
        """Mean focal length in pixels."""
        return float(0.5 * (self.K[0, 0] + self.K[1, 1]))

    def project(self, points):
        """Pixel coordinates (n, 2) of camera-frame points (n, 3)."""
        p = np.asarray(points, dtype=float)
        u, v = project_xy(self.K, p[..., 0], p[..., 1], p[..., 2])
        return np.stack([u, v], axis=-1)

    def rays(self, xy):
        """Ray directions (n, 3) with z = 1 through pixel centres ``xy`` (n, 2)."""
        xy = np.asarray(xy, dtype=float)
        d = np.empty(xy.shape[:-1] + (3,))
        d[..., 0] = (xy[..., 0] - self.K[0, 2]) / self.K[0, 0]
        d[..., 1] = (xy[..., 1] - self.K[1, 2]) / self.K[1, 1]
        d[..., 2] = 1.0
        return d

    def to_dict(self) -> dict:
        return {"K": self.K.tolist(), "width": self.width, "height": self.height}

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        """A camera from ``{"K": (3, 3), "width": int, "height": int}``;
        ValueError for anything else."""
        if not isinstance(d, dict):
            raise ValueError(f"camera must be a dict with K, width and height, got {type(d).__name__}")
        for key in ("K", "width", "height"):
            if key not in d:
                raise ValueError(f"camera is missing {key!r}")
        try:
            K = np.asarray(d["K"], float)
            size = [d[k] for k in ("width", "height")]
            if any(isinstance(v, bool) or float(v) != int(v) for v in size):
                raise ValueError("width and height must be whole numbers")
            width, height = (int(v) for v in size)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ValueError(f"camera: K must be a (3, 3) matrix and width, height whole numbers: {exc}") from None
        return cls(K, width, height)


def look_at(eye, target, up=(0.0, 1.0, 0.0)):
    """World-to-camera rotation and translation ``(R, t)`` of a camera at
    ``eye`` looking at ``target``, for a y-up world; the camera frame is
    OpenCV's (x right, y down, z forward): ``p_cam = R @ p_world + t``."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)  # right = forward x up for y-up worlds with y-down images
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("eye, target and up must not be collinear")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ eye
