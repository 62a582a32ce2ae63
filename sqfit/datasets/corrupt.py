"""Observations as a detector and a 2D pose estimator give them.

The synthetic benchmark never hands the clean render to a method: masks get
boundary noise, dilation or erosion, holes and occasional missing chunks;
keypoints get pixel noise, confidences, drops and left/right swaps.  The
rates are the fields of :class:`NoiseModel` (documented in docs/dataset.md,
stored in dataset.json, checked by the tests).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..templates.human import COCO17_FLIP


@dataclass(frozen=True)
class NoiseModel:
    """Rates and magnitudes of the observation noise (pixels at 256 px; they
    scale with the image size)."""

    mask_warp_px: float = 1.5  # amplitude of the smooth boundary displacement
    mask_morph_max_px: int = 3  # dilation or erosion radius drawn from -max..max
    mask_hole_rate: float = 0.3  # probability that a mask gets 1-3 holes
    mask_hole_radius_px: tuple = (2, 5)
    mask_chunk_rate: float = 0.15  # probability of a missing chunk at the boundary
    mask_chunk_fraction: tuple = (0.15, 0.3)  # chunk radius / mask bounding-box size
    kp_sigma_px: float = 2.0  # Gaussian pixel noise of detected keypoints
    kp_outlier_rate: float = 0.05  # probability of a gross error per keypoint
    kp_outlier_sigma_px: float = 12.0
    kp_drop_visible: float = 0.05  # drop probability of a visible keypoint
    kp_drop_occluded: float = 0.35  # ... of an occluded one (outside the image: always)
    kp_conf_visible: tuple = (0.6, 1.0)
    kp_conf_occluded: tuple = (0.15, 0.5)
    kp_swap_pair_rate: float = 0.03  # per left/right pair
    kp_swap_all_rate: float = 0.02  # per image: the whole body's sides swapped
    kp_occlusion_margin_m: float = 0.10  # a joint counts as occluded this far behind the surface

    def to_dict(self):
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def _scale(size):
    return max(size) / 256.0


def corrupt_mask(mask, rng, noise=NoiseModel()):
    """A noisy copy of a boolean mask (H, W)."""
    H, W = mask.shape
    s = _scale((H, W))
    m = mask.astype(np.uint8)
    if not m.any():
        return mask.copy()
    # smooth boundary displacement
    amp = noise.mask_warp_px * s
    if amp > 0:
        n = 8
        dx = cv2.resize(rng.normal(0, amp, (n, n)).astype(np.float32), (W, H), interpolation=cv2.INTER_CUBIC)
        dy = cv2.resize(rng.normal(0, amp, (n, n)).astype(np.float32), (W, H), interpolation=cv2.INTER_CUBIC)
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
        m = cv2.remap(m, xx + dx, yy + dy, cv2.INTER_NEAREST)
    r = int(rng.integers(-noise.mask_morph_max_px, noise.mask_morph_max_px + 1) * s)
    if r != 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * abs(r) + 1, 2 * abs(r) + 1))
        m = cv2.dilate(m, k) if r > 0 else cv2.erode(m, k)
    ys, xs = np.nonzero(m)
    if len(ys) and rng.random() < noise.mask_hole_rate:
        for _ in range(rng.integers(1, 4)):
            i = rng.integers(len(ys))
            rad = int(max(1, rng.uniform(*noise.mask_hole_radius_px) * s))
            cv2.circle(m, (int(xs[i]), int(ys[i])), rad, 0, -1)
    if len(ys) and rng.random() < noise.mask_chunk_rate:
        edge = m - cv2.erode(m, np.ones((3, 3), np.uint8))
        ey, ex = np.nonzero(edge)
        if len(ey):
            i = rng.integers(len(ey))
            ext = max(np.ptp(ys), np.ptp(xs)) + 1
            rad = int(max(2, rng.uniform(*noise.mask_chunk_fraction) * ext))
            ax = (rad, int(rad * rng.uniform(0.5, 1.0)))
            cv2.ellipse(m, (int(ex[i]), int(ey[i])), ax, float(rng.uniform(0, 180)), 0, 360, 0, -1)
    return m.astype(bool)


def detect_keypoints(kp2d, kp_depth, depth_map, rng, noise=NoiseModel()):
    """COCO-17 detections (17, 3) x, y, confidence from GT projections.

    ``kp2d`` (17, 2) pixels, ``kp_depth`` (17,) metres, ``depth_map`` (H, W)
    the rendered depth.  Dropped keypoints are (0, 0, 0).  Returns
    ``(detections, info)`` where ``info`` records what happened to each
    keypoint (visible, occluded, outside, dropped, swapped), for tests.
    """
    H, W = depth_map.shape
    s = _scale((H, W))
    n = len(kp2d)
    xi, yi = np.round(kp2d[:, 0]).astype(int), np.round(kp2d[:, 1]).astype(int)
    inside = (xi >= 0) & (xi < W) & (yi >= 0) & (yi < H) & (kp_depth > 0)
    occluded = np.zeros(n, bool)
    d = depth_map[np.clip(yi, 0, H - 1), np.clip(xi, 0, W - 1)]
    occluded[inside] = d[inside] < kp_depth[inside] - noise.kp_occlusion_margin_m
    xy = kp2d + rng.normal(0, noise.kp_sigma_px * s, (n, 2))
    outlier = rng.random(n) < noise.kp_outlier_rate
    xy[outlier] += rng.normal(0, noise.kp_outlier_sigma_px * s, (outlier.sum(), 2))
    conf = np.where(occluded, rng.uniform(*noise.kp_conf_occluded, n), rng.uniform(*noise.kp_conf_visible, n))
    drop = ~inside | (rng.random(n) < np.where(occluded, noise.kp_drop_occluded, noise.kp_drop_visible))
    det = np.concatenate([xy, conf[:, None]], axis=1)
    # left/right confusions: slot i reports keypoint perm[i]
    flip = np.asarray(COCO17_FLIP)
    perm = np.arange(n)
    if rng.random() < noise.kp_swap_all_rate:
        perm = flip.copy()
    else:
        for i in range(n):
            j = flip[i]
            if j > i and rng.random() < noise.kp_swap_pair_rate:
                perm[[i, j]] = perm[[j, i]]
    det, drop = det[perm], drop[perm]
    swapped = perm != np.arange(n)
    det[drop] = 0.0
    info = {"inside": inside, "occluded": occluded, "dropped": drop, "swapped": swapped, "outlier": outlier}
    return det, info


OBJECT_KP_SIGMA_PX = 3.0  # simulated object keypoint detector: pixel noise at 256 px
OBJECT_KP_OUTLIER_RATE = 0.1
OBJECT_KP_OUTLIER_SIGMA_PX = 20.0


def detect_object_keypoints(part_centres_2d, size, rng):
    """Noisy 2D object keypoints (one per part, x, y, confidence 1) from the
    projected ground-truth part centres, as an object keypoint detector would
    give them: the input of the ``obj_kp`` variant on the benchmark, which has
    no object keypoint annotations of its own.  ``size`` is (H, W)."""
    uv = np.asarray(part_centres_2d, float)
    s = _scale(size)
    uv = uv + rng.normal(0.0, OBJECT_KP_SIGMA_PX * s, uv.shape)
    out = rng.random(len(uv)) < OBJECT_KP_OUTLIER_RATE
    uv[out] += rng.normal(0.0, OBJECT_KP_OUTLIER_SIGMA_PX * s, (int(out.sum()), 2))
    return np.c_[uv, np.ones(len(uv))]
