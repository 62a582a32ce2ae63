"""What an image gives: keypoint formats and mask reading.

Keypoints are COCO-17 ``(17, 3)`` arrays of ``x, y, confidence`` in pixels
(origin at the centre of the top-left pixel); a missing keypoint is
``(0, 0, 0)``.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

#: For each COCO-17 keypoint, its index among OpenPose's BODY_25 keypoints.
BODY25_TO_COCO17 = (0, 16, 15, 18, 17, 5, 2, 6, 3, 7, 4, 12, 9, 13, 10, 14, 11)


def coco17_from_body25(kp):
    """COCO-17 (17, 3) from OpenPose BODY_25 (25, 3) or a flat list of 75."""
    a = np.asarray(kp, float).reshape(-1, 3)
    if a.shape != (25, 3):
        raise ValueError(f"BODY_25 keypoints must be 25 x 3 numbers, got {a.shape[0]} rows")
    return a[list(BODY25_TO_COCO17)].copy()


def coco17_from_coco(kp):
    """COCO-17 (17, 3) from COCO's flat ``[x, y, v] * 17`` with visibility
    flags ``v`` (0 not labelled, 1 labelled but hidden, 2 visible), mapped to
    confidences 0, 0.5 and 1."""
    a = np.asarray(kp, float).reshape(-1, 3)
    if a.shape != (17, 3):
        raise ValueError(f"COCO keypoints must be 17 x 3 numbers, got {a.shape[0]} rows")
    out = a.copy()
    if np.all(np.isin(a[:, 2], (0, 1, 2))):
        out[:, 2] = np.select([a[:, 2] == 2, a[:, 2] == 1], [1.0, 0.5], 0.0)
    out[out[:, 2] <= 0] = 0.0
    return out


def _openpose_person(flat, path):
    a = np.asarray(flat, float).reshape(-1, 3)
    if len(a) == 25:
        return coco17_from_body25(a)
    if len(a) == 18:  # OpenPose COCO-18: nose, neck, then body; drop the neck
        order = (0, 15, 14, 17, 16, 5, 2, 6, 3, 7, 4, 11, 8, 12, 9, 13, 10)
        return a[list(order)].copy()
    raise ValueError(f"{path}: unsupported OpenPose keypoint count {len(a)}")


def _people(d, path):
    """Every person of a parsed keypoint file, COCO-17 (17, 3) each."""
    if isinstance(d, dict) and d.get("format") == "coco17":
        return [np.asarray(d["keypoints"], float)]
    if isinstance(d, dict) and "people" in d:
        return [_openpose_person(p["pose_keypoints_2d"], path) for p in d["people"]]
    if isinstance(d, dict) and "body_joints" in d:
        return [coco17_from_body25(d["body_joints"])]
    if isinstance(d, dict) and "annotations" in d:
        return [coco17_from_coco(a["keypoints"]) for a in d["annotations"] if "keypoints" in a]
    if isinstance(d, dict) and "keypoints" in d:
        return [coco17_from_coco(d["keypoints"])]
    if isinstance(d, list) and d and all(isinstance(a, dict) for a in d):  # COCO: a list of person annotations
        return [coco17_from_coco(a["keypoints"]) for a in d if "keypoints" in a]
    if isinstance(d, list) and len(d) in (17, 51):
        return [coco17_from_coco(d)]
    raise ValueError(f"{path}: not a recognised keypoint format (OpenPose, BEHAVE, COCO or sqfit)")


def read_people(path):
    """Every person's COCO-17 keypoints (17, 3) in a JSON file, in file order.

    Understood: OpenPose output (``{"people": [{"pose_keypoints_2d": [...]}]}``,
    BODY_25 or COCO-18 order), BEHAVE's ``k1.color.json`` (``"body_joints"``,
    BODY_25), COCO annotations (``{"annotations": [{"keypoints": [...]}]}``, a
    list of person annotations ``[{"keypoints": [...]}, ...]`` or one
    ``{"keypoints": [...]}``) and sqfit's own ``keypoints.json``.  Raises
    FileNotFoundError, or ValueError naming the file.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"keypoints file not found: {path}")
    try:
        d = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"keypoints file {path} is not valid JSON: {exc}") from None
    try:
        people = [_check(a, path) for a in _people(d, path)]
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(f"{path}: malformed keypoint record ({type(exc).__name__}: {exc})") from None
    except ValueError as exc:  # a converter's or numpy's message: say which file
        raise ValueError(str(exc) if str(path) in str(exc) else f"{path}: {exc}") from None
    if not people:
        raise ValueError(f"keypoints file {path} holds no person")
    return people


def inside_count(kp, mask):
    """How many confident keypoints of ``kp`` (17, 3) fall inside ``mask``."""
    H, W = mask.shape
    ok = kp[:, 2] > 0
    x, y = np.round(kp[ok, 0]).astype(int), np.round(kp[ok, 1]).astype(int)
    inside = (x >= 0) & (x < W) & (y >= 0) & (y < H)
    return int(np.count_nonzero(mask[y[inside], x[inside]]))


def read_keypoints(path, person=0, mask=None):
    """One person's COCO-17 keypoints (17, 3) from a JSON file
    (:func:`read_people` lists the formats).

    ``person`` picks one by its place in the file; ``person=None`` takes the
    person whose keypoints fall most inside the human ``mask`` (H, W) bool,
    the most confident one without a mask (or on a tie).
    """
    people = read_people(path)
    if person is not None:
        if not 0 <= person < len(people):
            raise ValueError(f"keypoints file {path} holds {len(people)} people; person={person}")
        return people[person]
    score = [(inside_count(a, mask) if mask is not None else 0, float(a[:, 2].sum())) for a in people]
    k = max(range(len(people)), key=score.__getitem__)
    if len(people) > 1:
        log.debug("%s: %d people; took person %d (%d keypoints inside the mask, confidence %.1f)",
                  path, len(people), k, *score[k])
    return people[k]


def _check(a, path):
    if a.shape != (17, 3) or not np.all(np.isfinite(a)):
        raise ValueError(f"{path}: keypoints must be 17 finite [x, y, c] rows")
    return a


def read_image(path, what="image", grey=False):
    """An image file as (H, W, 3) uint8 RGB (or (H, W) grey); raises
    FileNotFoundError or ValueError naming ``what`` and the path."""
    import cv2

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{what} file not found: {path}")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE if grey else cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"{what} {path} is not a readable image file")
    return img if grey else img[:, :, ::-1].copy()


def read_mask_image(path, threshold=None):
    """A boolean mask from an image file: nonzero pixels for a lossless file
    (PNG, BMP, TIFF: 0/1 and 0/255 masks alike), above 127 for a JPEG,
    whose compression smears the edges; ``threshold`` overrides."""
    grey = read_image(path, "mask", grey=True)
    if threshold is None:
        threshold = 127 if Path(path).suffix.lower() in (".jpg", ".jpeg") else 0
    return grey > threshold


#: What :func:`as_mask` accepts, for its error messages.
MASK_KINDS = ("bool", "integers 0/1 or 0/255", "floats in [0, 1] (thresholded at 0.5)",
              "a label image with label=k")


def as_mask(a, name="mask", label=None):
    """A boolean (H, W) mask from a mask as people store them.

    Parameters
    ----------
    a : (H, W) or (H, W, 1) array
        bool; integers 0/1 or 0/255 (as PNG masks load); floats in [0, 1],
        thresholded at 0.5; or, with ``label``, a label image.
    name : str
        The argument's name, for error messages.
    label : int, optional
        The label to pick from a label image.

    Returns
    -------
    (H, W) bool

    Raises
    ------
    ValueError
        Naming ``name``, the dtype and the accepted kinds.

    Examples
    --------
    >>> as_mask(np.array([[0, 255], [255, 0]], np.uint8)).tolist()
    [[False, True], [True, False]]
    >>> as_mask(np.array([[0, 3], [7, 3]]), label=3).tolist()
    [[False, True], [False, True]]
    """
    arr = np.asarray(a)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim != 2:
        raise ValueError(f"{name} must be an (H, W) array, got shape {arr.shape}")
    kinds = ", ".join(MASK_KINDS)
    if label is not None:
        if arr.dtype.kind not in "iub":
            raise ValueError(f"{name}: label= needs an integer label image, got dtype {arr.dtype}")
        return arr == label
    if arr.dtype == bool:
        return arr
    if arr.dtype.kind in "iu":
        values = np.unique(arr)
        if set(values.tolist()) <= {0, 1} or set(values.tolist()) <= {0, 255}:
            return arr > 0
        raise ValueError(f"{name} holds the integers {values[:6].tolist()}{'...' if len(values) > 6 else ''}, "
                         f"not a 0/1 or 0/255 mask: for a label image give the label to pick; accepted: {kinds}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or arr.min(initial=0.0) < 0 or arr.max(initial=0.0) > 1:
            raise ValueError(f"{name}: a float mask must hold finite values in [0, 1]; accepted: {kinds}")
        return arr > 0.5
    raise ValueError(f"{name} has dtype {arr.dtype}; accepted: {kinds}")
