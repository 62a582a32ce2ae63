"""Appearance of synthetic scenes: backgrounds, materials and lighting.

Object parts share one material, so colour alone does not separate them;
seams are darkened where two object parts meet, as on real furniture.
"""

from __future__ import annotations

import cv2
import numpy as np

#: scikit-image sample images that ship with the package (no download).
SKIMAGE_BACKGROUNDS = ("astronaut", "brick", "camera", "chelsea", "coffee", "coins", "grass",
                       "gravel", "hubble_deep_field", "immunohistochemistry", "moon", "rocket",
                       "text", "clock", "horse", "page")
_CACHE: dict = {}


def _skimage_image(name):
    if name not in _CACHE:
        import skimage.data

        im = getattr(skimage.data, name)()
        if im.ndim == 2:
            im = np.stack([im] * 3, axis=-1)
        im = im[..., :3]
        if im.dtype != np.uint8:
            im = (255 * (im.astype(float) / max(im.max(), 1))).astype(np.uint8)
        _CACHE[name] = im
    return _CACHE[name]


def value_noise(shape, rng, octaves=4, base=4):
    """Smooth multi-octave noise in [0, 1] of ``shape`` (H, W)."""
    H, W = shape
    out = np.zeros((H, W))
    amp, total = 1.0, 0.0
    for o in range(octaves):
        n = base * 2**o
        small = rng.random((n, n)).astype(np.float32)
        out += amp * cv2.resize(small, (W, H), interpolation=cv2.INTER_CUBIC)
        total += amp
        amp *= 0.5
    out /= total
    return np.clip((out - out.min()) / max(np.ptp(out), 1e-9), 0, 1)


def background(size, rng):
    """An (H, W, 3) uint8 background: a crop of a scikit-image sample image
    (60%) or a procedural texture (noise, gradient or stripes)."""
    H, W = size
    kind = rng.random()
    if kind < 0.6:
        im = _skimage_image(SKIMAGE_BACKGROUNDS[rng.integers(len(SKIMAGE_BACKGROUNDS))])
        h, w = im.shape[:2]
        s = rng.uniform(0.4, 1.0)
        ch, cw = max(int(h * s), 8), max(int(w * s), 8)
        y0, x0 = rng.integers(0, h - ch + 1), rng.integers(0, w - cw + 1)
        crop = im[y0 : y0 + ch, x0 : x0 + cw]
        if rng.random() < 0.5:
            crop = crop[:, ::-1]
        out = cv2.resize(crop, (W, H), interpolation=cv2.INTER_AREA).astype(float)
        out = out * rng.uniform(0.6, 1.2) + rng.uniform(-20, 20, 3)
        return np.clip(out, 0, 255).astype(np.uint8)
    c1, c2 = rng.uniform(0, 255, 3), rng.uniform(0, 255, 3)
    if kind < 0.8:
        t = value_noise((H, W), rng)[..., None]
    elif kind < 0.9:
        yy, xx = np.mgrid[0:H, 0:W] / max(H, W)
        a = rng.uniform(0, 2 * np.pi)
        t = ((np.cos(a) * xx + np.sin(a) * yy) % 1.0)[..., None]
    else:
        yy, xx = np.mgrid[0:H, 0:W]
        a = rng.uniform(0, np.pi)
        f = rng.uniform(4, 20) / max(H, W)
        t = (0.5 + 0.5 * np.sin(2 * np.pi * f * (np.cos(a) * xx + np.sin(a) * yy)))[..., None]
    out = c1 * (1 - t) + c2 * t + rng.normal(0, 6, (H, W, 1))
    return np.clip(out, 0, 255).astype(np.uint8)


def human_albedo(part_names, rng):
    """Per-part RGB albedo in [0, 1]: skin, a shirt, trousers and shoes."""
    skin = np.array([0.85, 0.65, 0.52]) * rng.uniform(0.45, 1.1)
    shirt, trousers, shoes = rng.uniform(0.05, 0.95, 3), rng.uniform(0.05, 0.7, 3), rng.uniform(0.02, 0.4, 3)
    long_sleeves = rng.random() < 0.5
    out = []
    for n in part_names:
        if n in ("head", "neck") or n.endswith("_hand"):
            out.append(skin)
        elif n.endswith("_forearm"):
            out.append(shirt if long_sleeves else skin)
        elif n.endswith(("_foot",)):
            out.append(shoes)
        elif n.endswith(("_thigh", "_shin")) or n == "pelvis":
            out.append(trousers)
        else:
            out.append(shirt)
    return np.clip(np.array(out), 0, 1)


def shade(render, albedo_human, albedo_object, bg, rng, albedo_furniture=None):
    """Compose the final RGB image from an exact render's maps.

    ``albedo_*`` are per-part colours; one procedural pattern in UV space
    modulates the object's material (shared by all its parts); Lambert plus
    ambient shading with a random light; seams darkened between object parts;
    sensor noise and a slight blur.
    """
    H, W = render.part.shape
    inst, part, uv = render.instance, render.part.astype(int), np.nan_to_num(render.uv)
    albedo = np.zeros((H, W, 3))
    hum, obj = inst == 1, inst == 2
    albedo[hum] = albedo_human[np.clip(part[hum], 0, len(albedo_human) - 1)]
    albedo[obj] = albedo_object[np.clip(part[obj], 0, len(albedo_object) - 1)]
    # one material for every object part: a grain pattern in UV space
    k = rng.uniform(4, 14, 2)
    grain = 1 + 0.06 * np.sin(2 * np.pi * (k[0] * uv[..., 0] + k[1] * uv[..., 1]))
    albedo[obj] *= grain[obj, None]
    if albedo_furniture is not None:  # furniture (instance 3): one plain material
        albedo[inst == 3] = albedo_furniture
    light = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-1.0, -0.2), rng.uniform(-1.0, -0.3)])
    light /= np.linalg.norm(light)
    ambient, diffuse = rng.uniform(0.25, 0.45), rng.uniform(0.5, 0.85)
    tint = rng.uniform(0.9, 1.1, 3)
    lam = np.clip(render.normal @ light, 0, 1)
    shading = (ambient + diffuse * lam)[..., None] * tint
    img = bg.astype(float) / 255.0
    fg = inst > 0
    img[fg] = (albedo * shading)[fg]
    # seams: object pixels next to another object part
    seam = np.zeros((H, W), bool)
    for dy, dx in ((0, 1), (1, 0)):
        a, b = part[: H - dy, : W - dx], part[dy:, dx:]
        oa, ob = obj[: H - dy, : W - dx], obj[dy:, dx:]
        s = oa & ob & (a != b)
        seam[: H - dy, : W - dx] |= s
        seam[dy:, dx:] |= s
    img[seam] *= rng.uniform(0.45, 0.7)
    img += rng.normal(0, rng.uniform(0.005, 0.02), img.shape)
    img = np.clip(img * 255, 0, 255).astype(np.uint8)
    if rng.random() < 0.5:
        img = cv2.GaussianBlur(img, (3, 3), 0.6)
    return img
