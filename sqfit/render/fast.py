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

from ..geometry import constants
from ..geometry import superquadric as sq
from ..geometry.camera import Camera
from .scene import SceneArrays, scene_arrays

_SHIFT = 4  # sub-pixel bits for cv2.fillConvexPoly
#: cv2.fillConvexPoly also fills pixels whose centres lie on or just outside
#: the polygon's edges; moving every edge inward by this much (pixels) makes
#: the filled area match the exact coverage of pixel centres.
_INSET = 0.45


def inset_convex(polys, d):
    """Move every edge of each convex polygon inward by ``d`` pixels (miter
    offset), for a list of (k_i, 2) polygons of either orientation, in one
    vectorised pass."""
    sizes = np.array([len(p) for p in polys])
    if len(polys) == 0:
        return []
    P = np.concatenate(polys).astype(float)
    start = np.repeat(np.cumsum(sizes) - sizes, sizes)
    local = np.arange(len(P)) - start
    n = np.repeat(sizes, sizes)
    nxt = start + (local + 1) % n
    prv = start + (local - 1) % n
    ex = P[nxt, 0] - P[:, 0]
    ey = P[nxt, 1] - P[:, 1]
    L = np.sqrt(ex * ex + ey * ey) + 1e-12
    cross = P[:, 0] * P[nxt, 1] - P[nxt, 0] * P[:, 1]
    area2 = np.add.reduceat(cross, np.cumsum(sizes) - sizes)
    sgn = np.repeat(np.where(area2 >= 0, 1.0, -1.0), sizes)
    nx, ny = -ey / L * sgn, ex / L * sgn  # inward normal of the edge after each vertex
    px, py = nx[prv], ny[prv]  # ... and of the edge before
    f = d / np.maximum(1.0 + nx * px + ny * py, 0.1)
    f = np.where(n >= 3, f, 0.0)
    P[:, 0] += f * (nx + px)
    P[:, 1] += f * (ny + py)
    return np.split(P, np.cumsum(sizes)[:-1])


def unit_grid(n_eta, n_omega):
    """Angles of ``n_eta - 2`` rings of ``n_omega`` samples plus the two poles."""
    eta = np.linspace(-np.pi / 2, np.pi / 2, n_eta)[1:-1]
    omega = np.linspace(-np.pi, np.pi, n_omega, endpoint=False)
    E, W = np.meshgrid(eta, omega, indexing="ij")
    return np.r_[E.ravel(), -np.pi / 2, np.pi / 2], np.r_[W.ravel(), 0.0, 0.0]


_GRID = {}


def projected_samples(scene: SceneArrays, camera: Camera, grid=None):
    """Pixel coordinates (m, k, 2) of the sample grid and the depths (m, k)."""
    grid = grid or constants.FAST_RENDER_SAMPLES
    if grid not in _GRID:
        _GRID[grid] = unit_grid(*grid)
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
    order = [k for k in np.argsort(-scene.translation[:, 2])  # far to near, by centre depth
             if np.all(z[k] > 1e-3) and np.abs(uv[k]).max() < 1e6]  # in front of the camera
    uv32 = uv.astype(np.float32)
    hulls = inset_convex([cv2.convexHull(uv32[k])[:, 0, :] for k in order], _INSET)
    scale = float(1 << _SHIFT)
    for k, hull in zip(order, hulls):
        pts = np.round(hull * scale).astype(np.int32)
        cv2.fillConvexPoly(img, pts, int(labels[k]), lineType=cv2.LINE_8, shift=_SHIFT)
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


#: The four corners of each face of the unit box, in order around the face:
#: faces +x, -x, +y, -y, +z, -z (the face's axis and sign), (6, 4, 3).
_BOX_FACES = np.array([[[s, -1, -1], [s, 1, -1], [s, 1, 1], [s, -1, 1]] for s in (1, -1)]
                      + [[[-1, s, -1], [1, s, -1], [1, s, 1], [-1, s, 1]] for s in (1, -1)]
                      + [[[-1, -1, s], [1, -1, s], [1, 1, s], [-1, 1, s]] for s in (1, -1)], float)
_AXIS = np.array([0, 0, 1, 1, 2, 2])  # each face's axis ...
_SIGN = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])  # ... and side


def visible_faces(size, R, t):
    """The faces of primitives' bounding boxes that face the camera (at the
    origin), for ``m`` primitives: ``size`` (m, 3) half-extents, ``R`` (m,
    3, 3), ``t`` (m, 3), camera frame.  Returns ``(corners (k, 4, 3),
    centres (k, 3), index (k,))`` of the k such faces, ``index`` being ``6
    i + f`` for face ``f`` (+x, -x, +y, -y, +z, -z of its own axes) of
    primitive ``i``."""
    size, R, t = (np.asarray(a, float) for a in (size, R, t))
    m = len(size)
    Rt = np.transpose(R, (0, 2, 1))
    corners = (_BOX_FACES.reshape(1, 24, 3) * size[:, None, :]) @ Rt + t[:, None, :]
    normals = Rt[:, _AXIS] * _SIGN[None, :, None]  # row k of R^T is the primitive's axis k
    centres = normals * size[:, _AXIS, None] + t[:, None, :]
    facing = np.sum(normals * centres, axis=2) < 0.0
    return corners.reshape(m, 6, 4, 3)[facing], centres[facing], np.flatnonzero(facing)


def render_faces(scene: SceneArrays, camera: Camera) -> np.ndarray:
    """Face labels (H, W) int32 of the primitives' bounding boxes: 0
    background, else ``6 k + f + 1`` for face ``f`` (as in
    :func:`visible_faces`) of primitive ``k``, the faces that face the
    camera filled far to near by their centres' depth.  Under one light a
    box's faces have different brightness, so the regions say where the
    image's shading should change (render on a coarser camera for speed)."""
    img = np.zeros((camera.height, camera.width), np.int32)
    corners, centres, index = visible_faces(scene.size, scene.R, scene.translation)
    front = np.all(corners[..., 2] > 1e-3, axis=1)
    if not front.any():
        return img
    q, K = corners[front], camera.K
    uv = np.stack([K[0, 0] * q[..., 0] / q[..., 2] + K[0, 2], K[1, 1] * q[..., 1] / q[..., 2] + K[1, 2]], axis=-1)
    pts = np.round(np.clip(uv, -1e6, 1e6) * float(1 << _SHIFT)).astype(np.int32)
    labels = index[front] + 1
    for j in np.argsort(-centres[front, 2]):
        cv2.fillConvexPoly(img, pts[j], int(labels[j]), lineType=cv2.LINE_8, shift=_SHIFT)
    return img
