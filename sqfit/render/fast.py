"""Fast approximate silhouettes and part masks for use inside optimisation.

Each primitive is represented by a fixed grid of surface samples; its
projection's convex hull is filled, far to near, so nearer primitives
overwrite farther ones.  A superquadric with e1, e2 <= 2 is convex, so the
hull of its projected samples approximates its silhouette from inside; the
grid is fine enough that the error is about a pixel at 256 px (see the test
comparing it with the exact renderer).
"""

from __future__ import annotations

import cv2
import numpy as np

from .. import constants
from ..geometry import superquadric as sq
from ..geometry.camera import Camera
from .scene import SceneArrays, scene_arrays

_SHIFT = 4  # sub-pixel bits for cv2.fillConvexPoly


def _unit_grid(n_eta, n_omega):
    eta = np.linspace(-np.pi / 2, np.pi / 2, n_eta)
    omega = np.linspace(-np.pi, np.pi, n_omega, endpoint=False)
    E, W = np.meshgrid(eta, omega, indexing="ij")
    return E.ravel(), W.ravel()


_GRID = {}


def projected_samples(scene: SceneArrays, camera: Camera, grid=None):
    """Pixel coordinates (m, k, 2) of the sample grid and the depths (m, k)."""
    grid = grid or constants.FAST_RENDER_SAMPLES
    if grid not in _GRID:
        _GRID[grid] = _unit_grid(*grid)
    eta, omega = _GRID[grid]
    x, y, z = sq.surface(eta, omega, scene.size, scene.eps, scene.translation, scene.R)
    K = camera.K
    zz = np.maximum(z, 1e-6)
    uv = np.stack([K[0, 0] * x / zz + K[0, 2], K[1, 1] * y / zz + K[1, 2]], axis=-1)
    return uv, z


def render_labels(models, camera: Camera, labels=None, grid=None) -> np.ndarray:
    """Label image (H, W) int32: 0 background, else ``labels[k]`` of the
    nearest primitive (default ``k + 1``)."""
    scene = models if isinstance(models, SceneArrays) else scene_arrays(models)
    m = len(scene)
    labels = np.arange(1, m + 1) if labels is None else np.asarray(labels)
    uv, z = projected_samples(scene, camera, grid)
    img = np.zeros((camera.height, camera.width), np.int32)
    order = np.argsort(-scene.translation[:, 2])  # far to near, by centre depth
    scale = float(1 << _SHIFT)
    for k in order:
        if np.any(z[k] <= 1e-3):
            continue  # behind or at the camera: not drawn
        pts = np.round(uv[k] * scale).astype(np.int32)
        lim = 1 << 30
        if np.abs(pts).max() > lim >> _SHIFT:
            continue
        hull = cv2.convexHull(pts)
        cv2.fillConvexPoly(img, hull, int(labels[k]), lineType=cv2.LINE_8, shift=_SHIFT)
    return img


def render_masks(models, camera: Camera, grid=None) -> dict:
    """Instance masks ``{"human": bool, "object": bool}`` and part masks
    ``{("object", part_index): bool, ...}`` from one fast render."""
    scene = models if isinstance(models, SceneArrays) else scene_arrays(models)
    img = render_labels(scene, camera, grid=grid)
    out = {}
    for key, iid in (("human", 1), ("object", 2)):
        ks = np.flatnonzero(scene.instance == iid)
        if len(ks):
            out[key] = np.isin(img, ks + 1)
            for k in ks:
                out[(key, int(scene.part[k]))] = img == k + 1
    return out
