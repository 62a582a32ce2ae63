"""Hand-crafted image features of one object, the regressor's input.

The vector has a fixed length (:data:`LENGTH`) and a version
(:data:`FEATURE_VERSION`, stored in every model: a model of another version
is refused).  Its blocks, in order (:data:`BLOCKS`):

``hog`` (324)
    HOG (9 orientations, 8 px cells, 2 x 2 blocks) of the object's square
    crop at 32 x 32 px: the grey image inside the object mask, mid-grey
    outside, so both the silhouette and the edges inside it count.
``shape`` (64)
    The object mask in the same crop at 8 x 8 (area fractions).
``hu`` (7)
    Hu moments of the object mask, ``sign(h) log10(|h| + 1e-30)``, clipped to
    [-30, 30].
``geometry`` (13)
    The mask's log area fraction of the image, log bounding-box aspect, the
    orientation of its principal axis (cos 2a, sin 2a), eccentricity,
    solidity (area over convex hull area), extent (area over box area), the
    fraction of each image side it touches (left, right, top, bottom) and
    the direction of the ray through its centroid (x / z, y / z).
``edges`` (9)
    Sobel edge orientations inside the mask (eroded by 2 px), in 8 bins over
    half a turn weighted by magnitude and summing to 1, and the mean
    magnitude.
``keypoints_touching`` (51) and ``keypoints_apart`` (51)
    The 17 COCO keypoints relative to the object's box: ``(x - cx) / s``,
    ``(y - cy) / s`` clipped to [-4, 4] with ``s`` the box's longer side, and
    the confidence; missing keypoints are zeros.  The first copy is
    multiplied by the probability that a hand touches the object (the larger
    of the fit's two, :func:`sqfit.fit.contact.contact_probabilities` at the
    default options), the second by one less it: where the person stands
    tells the object's front when the person touches it, and little when
    not, and a linear model needs the two apart to weigh them apart.
``human`` (6)
    The human mask's box relative to the object's (centre offsets over
    ``s``, log width and height over ``s``), the log ratio of the two mask
    areas, and 1 when there is a human mask (zeros otherwise).
``category`` (18)
    One-hot category, in the order of :data:`sqfit.templates.template.CATEGORIES`.
"""

from __future__ import annotations

import math

import numpy as np

from ..templates.template import CATEGORIES

#: Changes whenever a block changes meaning or length; models record it.
FEATURE_VERSION = 2
#: ``(name, length)`` of each block, in order.
BLOCKS = (("hog", 324), ("shape", 64), ("hu", 7), ("geometry", 13), ("edges", 9), ("keypoints_touching", 51),
          ("keypoints_apart", 51),
          ("human", 6), ("category", len(CATEGORIES)))
LENGTH = sum(n for _, n in BLOCKS)
_CROP = 32


def object_box(mask):
    """``(cx, cy, side)``: the centre and longer side (pixels) of the mask's
    bounding box; ValueError for an empty mask."""
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        raise ValueError("masks['object'] is empty: the regressor needs the object's mask")
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    return 0.5 * (x0 + x1), 0.5 * (y0 + y1), float(max(x1 - x0, y1 - y0))


def _crop(img, box, size, fill):
    """The square of side ``1.15 * box side`` about the box centre, resized
    to ``size`` (area interpolation), ``fill`` outside the image."""
    import cv2

    cx, cy, s = box
    half = 0.575 * s
    scale = size / (2 * half)
    M = np.array([[scale, 0.0, -(cx - half) * scale], [0.0, scale, -(cy - half) * scale]])
    flags = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    return cv2.warpAffine(img.astype(np.float32), M, (size, size), flags=flags, borderMode=cv2.BORDER_CONSTANT,
                          borderValue=float(fill))


def _hog_block(gray, mask, box):
    from skimage.feature import hog

    inside = np.where(mask, gray, 0.5)
    crop = _crop(inside, box, _CROP, 0.5)
    return hog(crop, orientations=9, pixels_per_cell=(8, 8), cells_per_block=(2, 2), feature_vector=True)


def _shape_block(mask, box):
    import cv2

    crop = _crop(mask.astype(np.float32), box, _CROP, 0.0)
    return cv2.resize(crop, (8, 8), interpolation=cv2.INTER_AREA).ravel()


def _hu_block(mask):
    import cv2

    hu = cv2.HuMoments(cv2.moments(mask.astype(np.uint8), binaryImage=True)).ravel()
    return np.clip(np.sign(hu) * np.log10(np.abs(hu) + 1e-30), -30, 30)


def _geometry_block(mask, camera):
    import cv2

    H, W = mask.shape
    ys, xs = np.nonzero(mask)
    area = len(xs)
    w, h = xs.max() - xs.min() + 1, ys.max() - ys.min() + 1
    cov = np.cov(np.stack([xs, ys]).astype(float)) if area > 1 else np.eye(2)
    evals, evecs = np.linalg.eigh(cov + 1e-9 * np.eye(2))
    a = math.atan2(evecs[1, 1], evecs[0, 1])
    ecc = math.sqrt(max(0.0, 1 - evals[0] / evals[1]))
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    hull = cv2.contourArea(cv2.convexHull(np.concatenate(contours))) if contours else 0.0
    solidity = min(area / max(hull, 1.0), 1.0)
    border = [mask[:, 0].mean(), mask[:, -1].mean(), mask[0].mean(), mask[-1].mean()]
    ray = camera.rays(np.array([[xs.mean(), ys.mean()]]))[0]
    return np.array([math.log(area / (H * W)), math.log(w / h), math.cos(2 * a), math.sin(2 * a), ecc, solidity,
                     area / (w * h), *border, ray[0] / ray[2], ray[1] / ray[2]])


def _edge_block(gray, mask):
    import cv2

    inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    gx = cv2.Sobel(gray, cv2.CV_64F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_64F, 0, 1, ksize=3)
    mag, ang = np.hypot(gx, gy)[inner], np.mod(np.arctan2(gy, gx), np.pi)[inner]
    hist = np.bincount(np.minimum((ang / np.pi * 8).astype(int), 7), weights=mag, minlength=8)
    total = hist.sum()
    return np.r_[hist / total if total > 0 else hist, mag.mean() if len(mag) else 0.0]


def _keypoint_block(keypoints, box):
    out = np.zeros((17, 3))
    if keypoints is not None:
        cx, cy, s = box
        kp = np.asarray(keypoints, float)
        seen = kp[:, 2] > 0
        out[seen, 0] = np.clip((kp[seen, 0] - cx) / s, -4, 4)
        out[seen, 1] = np.clip((kp[seen, 1] - cy) / s, -4, 4)
        out[seen, 2] = kp[seen, 2]
    return out.ravel()


def touching(image, masks, keypoints, camera):
    """The probability that the person touches the object, the larger of
    the two hands' (:func:`sqfit.fit.contact.contact_probabilities` at the
    default :class:`~sqfit.fit.options.FitOptions`); 0.5 without keypoints."""
    from ..fit.api import Observations
    from ..fit.contact import HANDS, contact_probabilities
    from ..fit.options import FitOptions

    if keypoints is None:
        return 0.5
    obs = Observations(image, masks, None, np.asarray(keypoints, float), camera)
    p = contact_probabilities(obs, FitOptions())
    return max(float(p[side]) for side in HANDS)


def _keypoint_blocks(image, object_mask, human_mask, keypoints, camera, box):
    masks = {"object": object_mask} if human_mask is None else {"object": object_mask, "human": human_mask}
    kp, p = _keypoint_block(keypoints, box), touching(image, masks, keypoints, camera)
    return kp * p, kp * (1.0 - p)


def _human_block(human_mask, object_mask, box):
    if human_mask is None or not human_mask.any():
        return np.zeros(6)
    cx, cy, s = box
    hx, hy, _ = object_box(human_mask)
    ys, xs = np.nonzero(human_mask)
    w, h = xs.max() - xs.min() + 1, ys.max() - ys.min() + 1
    return np.array([(hx - cx) / s, (hy - cy) / s, math.log(w / s), math.log(h / s),
                     math.log(len(xs) / object_mask.sum()), 1.0])


def features(image, masks, category, keypoints=None, camera=None):
    """The feature vector (:data:`LENGTH`,) of one image's object.

    Parameters
    ----------
    image : (H, W, 3) uint8
    masks : dict
        ``"object"`` (H, W) bool, required; ``"human"`` optional.
    category : str
    keypoints : (17, 3) array, optional
    camera : Camera, optional
        The default camera of the image's size if None.

    Raises
    ------
    ValueError
        An empty or missing object mask, or an unknown category.
    """
    from ..geometry.camera import Camera

    if category not in CATEGORIES:
        raise ValueError(f"category must be one of {', '.join(CATEGORIES)}, got {category!r}")
    obj = masks.get("object") if isinstance(masks, dict) else None
    if obj is None:
        raise ValueError("masks['object'] is missing: the regressor needs the object's mask")
    obj = np.asarray(obj, bool)
    human = None if masks.get("human") is None else np.asarray(masks["human"], bool)
    box = object_box(obj)
    H, W = obj.shape
    camera = camera if camera is not None else Camera.default(W, H)
    gray = np.asarray(image, np.float64).mean(axis=2) / 255.0
    onehot = np.zeros(len(CATEGORIES))
    onehot[CATEGORIES.index(category)] = 1.0
    blocks = (_hog_block(gray, obj, box), _shape_block(obj, box), _hu_block(obj), _geometry_block(obj, camera),
              _edge_block(gray, obj), *_keypoint_blocks(image, obj, human, keypoints, camera, box),
              _human_block(human, obj, box), onehot)
    x = np.concatenate([np.asarray(b, float).ravel() for b in blocks])
    assert x.shape == (LENGTH,), x.shape
    return x
