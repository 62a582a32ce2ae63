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


def _hull_masks(scene, camera, margin=2):
    """Per primitive, a conservative pixel mask of its silhouette: the fast
    renderer's convex hull of projected surface samples, dilated by
    ``margin`` pixels (the hull lies inside the true silhouette, within about
    a pixel).  None for primitives at or behind the camera."""
    import cv2

    from .fast import projected_samples

    uv, z = projected_samples(scene, camera, (16, 32))
    kernel = np.ones((2 * margin + 1, 2 * margin + 1), np.uint8)
    out = []
    for k in range(len(scene)):
        if np.any(z[k] <= 1e-3) or np.abs(uv[k]).max() > 1e6:
            out.append(None)
            continue
        m = np.zeros((camera.height, camera.width), np.uint8)
        hull = cv2.convexHull(uv[k].astype(np.float32))[:, 0, :]
        cv2.fillConvexPoly(m, np.round(hull * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4)
        out.append(cv2.dilate(m, kernel).astype(bool))
    return out


def intersect(size, eps, translation, R, dirs, iters=20, root_iters=10):
    """Ray parameters ``s`` of the first hit of rays ``s * dirs`` from the
    camera centre with one primitive (inf where the ray misses).

    Golden-section search for a point inside (F < 1), stopping per ray as soon
    as one is found, then the entry point between the box entry and that
    point by the Illinois method on ``F^(e1/2) - 1`` (nearly linear along a
    ray, since it scales linearly with distance from the centre)."""
    o = -(R.T @ translation)
    d = dirs @ R  # R^T d for each row
    s0, s1 = _ray_box(o, d, size)
    out = np.full(len(dirs), np.inf)
    idx = np.flatnonzero(s1 > s0)
    if len(idx) == 0:
        return out

    def F(s, rows):
        p = o + s[:, None] * d[rows]
        return sq.inside_outside_local((p[:, 0], p[:, 1], p[:, 2]), size, eps)

    s_in = _point_inside(F, idx, s0[idx], s1[idx], iters)
    hit = np.flatnonzero(np.isfinite(s_in))
    if len(hit) == 0:
        return out
    rows = idx[hit]
    e1 = float(eps[0])
    out[rows] = _entry(lambda s: F(s, rows) ** (e1 / 2.0) - 1.0, s0[idx][hit], s_in[hit], root_iters)
    return out


def _point_inside(F, idx, a, b, iters):
    """Per ray ``idx[i]``, a parameter in ``[a[i], b[i]]`` where ``F < 1``
    (inside), by golden-section search on ``F``, each ray stopped once one
    is found (nan where none is found in ``iters`` steps)."""
    s_in = np.full(len(idx), np.nan)
    live = np.arange(len(idx))
    a, b = a.copy(), b.copy()
    c = b - _GOLD * (b - a)
    e = a + _GOLD * (b - a)
    fc, fe = F(c, idx), F(e, idx)
    for _ in range(iters):
        ic, ie = fc < 1.0, fe < 1.0
        found = ic | ie
        if np.any(found):
            s_in[live[found]] = np.where(ic, c, e)[found]
            keep = ~found
            live, a, b, c, e, fc, fe = (v[keep] for v in (live, a, b, c, e, fc, fe))
        if len(live) == 0:
            break
        left = fc < fe
        # keep [a, e] when the minimum is left of e, else [c, b]
        b = np.where(left, e, b)
        a = np.where(left, a, c)
        new = np.where(left, b - _GOLD * (b - a), a + _GOLD * (b - a))
        fnew = F(new, idx[live])
        c, e, fc, fe = (np.where(left, new, e), np.where(left, c, new),
                        np.where(left, fnew, fe), np.where(left, fc, fnew))
    return s_in


def _secant(a, b, ga, gb, fallback):
    """The secant's zero between ``(a, ga)`` and ``(b, gb)`` (``fallback``
    where the two values are equal), clipped to ``[a, b]``."""
    denom = gb - ga
    return np.clip(np.where(np.abs(denom) > 1e-15, b - gb * (b - a) / np.where(denom == 0, 1, denom), fallback),
                   a, b)


def _entry(g, lo, s_in, root_iters):
    """The first zero of ``g`` (positive outside) between the box entries
    ``lo`` and the inside points ``s_in`` by the Illinois method; a ray
    already inside at its box entry hits there."""
    a, b = lo, s_in
    ga, gb = g(a), g(b)
    outside_at_entry = ga > 0
    side = np.zeros(len(a), int)  # +1: a was replaced last, -1: b was
    for _ in range(root_iters):
        m = _secant(a, b, ga, gb, 0.5 * (a + b))
        gm = g(m)
        pos = gm > 0
        # Illinois: when the same end is kept twice in a row, halve its value
        ga, gb = (np.where(pos, gm, np.where(side == -1, ga / 2, ga)),
                  np.where(pos, np.where(side == 1, gb / 2, gb), gm))
        a, b = np.where(pos, m, a), np.where(pos, b, m)
        side = np.where(pos, 1, -1)
    return np.where(outside_at_entry, _secant(a, b, ga, gb, b), lo)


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
    buf = {"depth": np.full((H, W), np.inf), "instance": np.zeros((H, W), np.int16),
           "part": np.full((H, W), -1, np.int16), "uv": np.full((H, W, 2), np.nan), "normal": np.zeros((H, W, 3)),
           "prim": np.full((H, W), -1, np.int32)}
    # near to far, so that pixels already covered by something nearer than a
    # primitive's bounding box are skipped before any ray is marched
    corners = [sq.box_corners(scene.size[k], scene.translation[k], scene.R[k]) for k in range(len(scene))]
    order = np.argsort([c[:, 2].min() for c in corners])
    hulls = _hull_masks(scene, camera)
    for k in order:
        ys, xs = _candidates(buf["depth"], corners[k], None if hulls is None else hulls[k], camera)
        if len(ys):
            _draw(buf, scene, k, ys, xs, camera)
    if colours is None:
        colours = np.array([
            (HUMAN_COLOURS if scene.instance[k] == 1 else OBJECT_COLOURS)[
                scene.part[k] % (3 if scene.instance[k] == 1 else 4)]
            for k in range(len(scene))
        ])
    rgb = _shaded(buf["prim"], buf["normal"], colours, light, background, H, W)
    return Render(rgb, buf["depth"], buf["instance"], buf["part"], buf["uv"], buf["normal"])


def _candidates(depth, corners, hull, camera):
    """The pixels a primitive may draw: inside its box's image (and its
    hull's, when there is one) and not covered by anything nearer than its
    box.  Returns ``(ys, xs)``."""
    x0, x1, y0, y1 = _pixel_box(corners, camera)
    if x1 < x0 or y1 < y0:
        return np.empty(0, int), np.empty(0, int)
    ys, xs = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
    cand = depth[y0 : y1 + 1, x0 : x1 + 1] > max(corners[:, 2].min(), 0.0)
    if hull is not None:
        cand &= hull[y0 : y1 + 1, x0 : x1 + 1]
    return ys[cand], xs[cand]


def _draw(buf, scene, k, ys, xs, camera):
    """March the rays of pixels ``(ys, xs)`` to primitive ``k`` and write
    its hits nearer than what ``buf`` holds: depth, instance, part, UV,
    normal and primitive index."""
    size, eps, t, R = scene.size[k], scene.eps[k], scene.translation[k], scene.R[k]
    dirs = camera.rays(np.stack([xs, ys], axis=-1).astype(float))
    s = intersect(size, eps, t, R, dirs)
    front = s < buf["depth"][ys, xs]
    if not np.any(front):
        return
    py, px = ys[front], xs[front]
    local = sq.world_to_local(dirs[front] * s[front, None], t, R)
    eta, omega = sq.angles_local(local, size, eps)
    g = np.stack(sq.gradient_local(local, size, eps), axis=-1) @ R.T
    g /= np.linalg.norm(g, axis=-1, keepdims=True) + 1e-12
    buf["depth"][py, px] = s[front]  # rays have z = 1, so s is the depth
    buf["instance"][py, px] = scene.instance[k]
    buf["part"][py, px] = scene.part[k]
    buf["uv"][py, px, 0] = (eta + np.pi / 2) / np.pi
    buf["uv"][py, px, 1] = (omega + np.pi) / (2 * np.pi)
    buf["normal"][py, px] = g
    buf["prim"][py, px] = k


def _shaded(prim, normal, colours, light, background, H, W):
    """The image: each hit pixel its primitive's colour, Lambert-shaded
    toward ``light`` (a quarter ambient), over ``background`` or mid grey."""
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
    return (np.clip(rgb, 0, 1) * 255).round().astype(np.uint8)
