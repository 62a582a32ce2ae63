"""Captures laid out as BEHAVE/CHORE do.

A frame folder holds, per Kinect ``kK``: ``kK.color.jpg``, ``kK.person_mask.jpg``,
``kK.obj_mask.jpg`` (masks as JPEG, thresholded at 127) and ``kK.color.json``
(OpenPose BODY_25 body keypoints, converted to COCO-17).  Such frames have no
sqfit ground truth; the category comes from the argument or from a category
name found in the folder path (BEHAVE names sequences like
``Date01_Sub01_backpack_back``).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..geometry.camera import Camera
from ..observe.readers import read_keypoints, read_mask_image
from ..templates.template import CATEGORIES
from .format import DatasetError, Sample


def _category_from_path(path: Path):
    text = "/".join(path.resolve().parts).lower()
    hits = [c for c in sorted(CATEGORIES, key=len, reverse=True) if c in text]
    return hits[0] if hits else None


def load_behave_frame(folder, kinect="k1", category=None, camera=None) -> Sample:
    """One BEHAVE/CHORE-style frame as a :class:`~sqfit.datasets.Sample`.

    ``camera``: a :class:`~sqfit.Camera` (else the default for the image
    size).  Missing files raise :class:`DatasetError` naming the frame and
    the file.
    """
    folder = Path(folder)
    sid = f"{folder.name}/{kinect}"
    if not folder.is_dir():
        raise DatasetError(f"frame {sid}: folder {folder} does not exist")
    paths = {k: folder / f"{kinect}.{k}" for k in ("color.jpg", "person_mask.jpg", "obj_mask.jpg", "color.json")}
    for name, p in paths.items():
        if not p.exists():
            raise DatasetError(f"frame {sid}: missing file {p.name} ({p})")
    img = cv2.imread(str(paths["color.jpg"]), cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(f"frame {sid}: corrupt image {paths['color.jpg'].name}")
    image = img[:, :, ::-1].copy()
    try:
        masks = {"human": read_mask_image(paths["person_mask.jpg"]),
                 "object": read_mask_image(paths["obj_mask.jpg"])}
        kp = read_keypoints(paths["color.json"], person=None)
    except (ValueError, FileNotFoundError) as exc:
        raise DatasetError(f"frame {sid}: {exc}") from None
    for k, m in masks.items():
        if m.shape != image.shape[:2]:
            # BEHAVE stores masks at the colour image's size; resize anything else
            masks[k] = cv2.resize(m.astype(np.uint8), image.shape[1::-1], interpolation=cv2.INTER_NEAREST) > 0
    cat = category or _category_from_path(folder)
    if cat is None:
        raise DatasetError(f"frame {sid}: no category given and none of {list(CATEGORIES)} in its path")
    if cat not in CATEGORIES:
        raise ValueError(f"unknown category {cat!r}; valid: {', '.join(CATEGORIES)}")
    cam = camera or Camera.default(image.shape[1], image.shape[0])
    return Sample(sid, cat, image, masks, kp, cam, None, folder)


def find_behave_frames(root, kinect="k1"):
    """Frame folders under ``root`` that hold ``kinect``'s colour image, sorted."""
    return sorted(p.parent for p in Path(root).rglob(f"{kinect}.color.jpg"))
