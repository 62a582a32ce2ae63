"""What an image gives: keypoint formats and mask reading.

Keypoints are COCO-17 ``(17, 3)`` arrays of ``x, y, confidence`` in pixels
(origin at the centre of the top-left pixel); a missing keypoint is
``(0, 0, 0)``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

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


def read_keypoints(path, person=0):
    """COCO-17 keypoints (17, 3) from a JSON file.

    Understood: OpenPose output (``{"people": [{"pose_keypoints_2d": [...]}]}``,
    BODY_25 or COCO-18 order), BEHAVE's ``k1.color.json`` (``"body_joints"``,
    BODY_25), COCO annotations (``{"annotations": [{"keypoints": [...]}]}`` or
    ``{"keypoints": [...]}``) and sqfit's own ``keypoints.json``. ``person``
    picks one person when the file holds several; the most confident one is
    taken when ``person`` is None.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"keypoints file not found: {path}")
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"keypoints file {path} is not valid JSON: {exc}") from None

    def pick(cands):
        if not cands:
            raise ValueError(f"keypoints file {path} holds no person")
        if person is None:
            return max(cands, key=lambda a: float(np.asarray(a, float).reshape(-1, 3)[:, 2].sum()))
        if person >= len(cands):
            raise ValueError(f"keypoints file {path} holds {len(cands)} people; person={person}")
        return cands[person]

    if isinstance(d, dict) and d.get("format") == "coco17":
        return _check(np.asarray(d["keypoints"], float), path)
    if isinstance(d, dict) and "people" in d:
        a = np.asarray(pick([p["pose_keypoints_2d"] for p in d["people"]]), float).reshape(-1, 3)
        if len(a) == 25:
            return coco17_from_body25(a)
        if len(a) == 18:  # OpenPose COCO-18: nose, neck, then body; drop the neck
            order = (0, 15, 14, 17, 16, 5, 2, 6, 3, 7, 4, 11, 8, 12, 9, 13, 10)
            return a[list(order)].copy()
        raise ValueError(f"{path}: unsupported OpenPose keypoint count {len(a)}")
    if isinstance(d, dict) and "body_joints" in d:
        return coco17_from_body25(d["body_joints"])
    if isinstance(d, dict) and "annotations" in d:
        return coco17_from_coco(pick([a["keypoints"] for a in d["annotations"] if "keypoints" in a]))
    if isinstance(d, dict) and "keypoints" in d:
        return coco17_from_coco(d["keypoints"])
    if isinstance(d, list) and len(d) in (17, 51):
        return coco17_from_coco(d)
    raise ValueError(f"{path}: not a recognised keypoint format (OpenPose, BEHAVE, COCO or sqfit)")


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


def read_mask_image(path, threshold=127):
    """A boolean mask from an image file (PNG or JPEG), thresholded at
    ``threshold`` on the grey level; JPEG masks need the threshold."""
    return read_image(path, "mask", grey=True) > threshold
