"""Exact renderer: the first hit of each pixel's ray against every primitive.

For each primitive the pixels are culled to the projection of its oriented
bounding box, each ray is clipped to that box, the minimum of F along the ray
is found by golden-section search (F is quasi-convex for eps <= 2, so the
minimum is unique), and when it lies inside the surface the entry point is
found by bisection.  The result holds the shaded RGB image, depth, instance
mask, part index and UV (the paper's IUV map).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import superquadric as sq
from ..geometry.camera import Camera
from .scene import SceneArrays, scene_arrays

_GOLD = (np.sqrt(5.0) - 1.0) / 2.0

#: Part colours (RGB, 0-1) for the human (skin tones) and the object.
HUMAN_COLOURS = np.array([[0.86, 0.68, 0.56], [0.80, 0.62, 0.50], [0.74, 0.56, 0.46]])
OBJECT_COLOURS = np.array([[0.55, 0.62, 0.75], [0.80, 0.55, 0.35], [0.45, 0.70, 0.50],
                           [0.75, 0.45, 0.60]])


@dataclass
class Render:
    """Output of :func:`render`; every map is (H, W).

    ``instance``: 0 background, 1 human, 2 object.  ``part``: part index in
    its template, -1 on the background.  ``uv``: (H, W, 2) in [0, 1], u from
    eta and v from omega of the hit point in the part's frame (NaN on the
    background).  ``depth``: metres along z, inf on the background.
    """

    rgb: np.ndarray
    depth: np.ndarray
    instance: np.ndarray
    part: np.ndarray
    uv: np.ndarray
    normal: np.ndarray

    def mask(self, what="human"):
        from .scene import INSTANCE_IDS

        return self.instance == INSTANCE_IDS[what]

    def part_mask(self, what, index):
        from .scene import INSTANCE_IDS

        return (self.instance == INSTANCE_IDS[what]) & (self.part == index)


def _ray_box(o, d, a):
    """Entry and exit ray parameters of the box [-a, a] (local frame)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(d) < 1e-12, 1e-12, d)
        t1 = (-a - o) * inv
        t2 = (a - o) * inv
    tmin = np.max(np.minimum(t1, t2), axis=-1)
    tmax = np.min(np.maximum(t1, t2), axis=-1)
    return np.maximum(tmin, 1e-6), tmax


def _pixel_box(corners, camera):
    if np.any(corners[:, 2] <= 1e-3):
        return 0, camera.width - 1, 0, camera.height - 1
    uv = camera.project(corners)
    x0, y0 = np.floor(uv.min(axis=0)).astype(int)
    x1, y1 = np.ceil(uv.max(axis=0)).astype(int)
    return max(x0, 0), min(x1, camera.width - 1), max(y0, 0), min(y1, camera.height - 1)


def intersect(size, eps, translation, R, dirs, iters=24):
    """Ray parameters ``s`` of the first hit of rays ``s * dirs`` from the
    camera centre with one primitive (inf where the ray misses)."""
    Rt = R.T
    o = -(Rt @ translation)
    d = dirs @ R  # R^T d for each row
    s0, s1 = _ray_box(o, d, size)
    out = np.full(len(dirs), np.inf)
    ok = s1 > s0
    if not np.any(ok):
        return out
    o_, d_, lo, hi = o, d[ok], s0[ok], s1[ok]

    def F(s):
        p = o_ + s[:, None] * d_
        return sq.inside_outside_local((p[:, 0], p[:, 1], p[:, 2]), size, eps)

    a, b = lo.copy(), hi.copy()
    c = b - _GOLD * (b - a)
    e = a + _GOLD * (b - a)
    fc, fe = F(c), F(e)
    for _ in range(iters):
        left = fc < fe
        b = np.where(left, e, b)
        a = np.where(left, a, c)
        e_new = np.where(left, c, a + _GOLD * (b - a))
        c_new = np.where(left, b - _GOLD * (b - a), e)
        fe_new = np.where(left, fc, np.nan)
        fc_new = np.where(left, np.nan, fe)
        need_c = left
        fc_new[need_c] = F(c_new)[need_c] if np.any(need_c) else fc_new[need_c]
        need_e = ~left
        fe_new[need_e] = F(e_new)[need_e] if np.any(need_e) else fe_new[need_e]
        c, e, fc, fe = c_new, e_new, fc_new, fe_new
    smin = 0.5 * (a + b)
    hit = F(smin) < 1.0
    if not np.any(hit):
        return out
    a, b = lo[hit], smin[hit]
    o_, d_ = o, d_[hit]
    for _ in range(iters):
        m = 0.5 * (a + b)
        inside = F(m) < 1.0
        b = np.where(inside, m, b)
        a = np.where(inside, a, m)
    idx = np.flatnonzero(ok)[hit]
    out[idx] = b
    return out


def render(models, camera: Camera, background=None, light=(0.3, -0.6, -0.75), colours=None) -> Render:
    """Render posed models exactly.

    Parameters
    ----------
    models : dict or SceneArrays
        ``{"human": PosedModel, "object": PosedModel}`` (either optional), or
        the arrays of :func:`~sqfit.render.scene_arrays`.
    camera : Camera
    background : (H, W, 3) uint8, optional
        Image behind the models; mid grey if None.
    light : (3,) float
        Direction towards the light in the camera frame.
    colours : (m, 3) float in [0, 1], optional
        One colour per primitive; per-part defaults if None.
    """
    scene = models if isinstance(models, SceneArrays) else scene_arrays(models)
    H, W = camera.height, camera.width
    depth = np.full((H, W), np.inf)
    instance = np.zeros((H, W), np.int16)
    part = np.full((H, W), -1, np.int16)
    uv = np.full((H, W, 2), np.nan)
    normal = np.zeros((H, W, 3))
    prim = np.full((H, W), -1, np.int32)
    for k in range(len(scene)):
        size, eps, t, R = scene.size[k], scene.eps[k], scene.translation[k], scene.R[k]
        x0, x1, y0, y1 = _pixel_box(sq.box_corners(size, t, R), camera)
        if x1 < x0 or y1 < y0:
            continue
        ys, xs = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
        xy = np.stack([xs.ravel(), ys.ravel()], axis=-1).astype(float)
        dirs = camera.rays(xy)
        s = intersect(size, eps, t, R, dirs)
        front = s < depth[ys.ravel(), xs.ravel()]
        if not np.any(front):
            continue
        py, px = ys.ravel()[front], xs.ravel()[front]
        p = dirs[front] * s[front, None]
        local = sq.world_to_local(p, t, R)
        eta, omega = sq.angles_local(local, size, eps)
        g = np.stack(sq.gradient_local(local, size, eps), axis=-1) @ R.T
        g /= np.linalg.norm(g, axis=-1, keepdims=True) + 1e-12
        depth[py, px] = s[front]  # rays have z = 1, so s is the depth
        instance[py, px] = scene.instance[k]
        part[py, px] = scene.part[k]
        uv[py, px, 0] = (eta + np.pi / 2) / np.pi
        uv[py, px, 1] = (omega + np.pi) / (2 * np.pi)
        normal[py, px] = g
        prim[py, px] = k
    if colours is None:
        colours = np.array([
            (HUMAN_COLOURS if scene.instance[k] == 1 else OBJECT_COLOURS)[
                scene.part[k] % (3 if scene.instance[k] == 1 else 4)]
            for k in range(len(scene))
        ])
    L = np.asarray(light, float)
    L = L / np.linalg.norm(L)
    hit = prim >= 0
    shade = np.clip(normal @ L, 0.0, 1.0) * 0.75 + 0.25
    rgb = np.empty((H, W, 3))
    if background is None:
        rgb[:] = 0.5
    else:
        bg = np.asarray(background)
        if bg.shape != (H, W, 3):
            raise ValueError(f"background must have shape {(H, W, 3)}, got {bg.shape}")
        rgb[:] = bg / 255.0
    rgb[hit] = np.asarray(colours)[prim[hit]] * shade[hit, None]
    return Render((np.clip(rgb, 0, 1) * 255).round().astype(np.uint8), depth, instance, part, uv, normal)
