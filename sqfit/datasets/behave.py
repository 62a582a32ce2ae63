"""Frames of BEHAVE / CHORE captures, read as they ship.

A sequence folder is named ``<Date>_<Subject>_<object>[_<action>]`` and
holds one folder per frame; a frame holds, per Kinect ``k0`` .. ``k3``:
``kN.color.jpg``, ``kN.person_mask.jpg``, ``kN.obj_rend_mask.jpg`` (masks as
JPEG, thresholded at 127; ``kN.obj_mask.jpg`` in older CHORE layouts) and
``kN.color.json`` (OpenPose keypoints, converted to COCO-17).  The colour
camera's intrinsics are in ``calibs/<Date>/intrinsics/<N>/calibration.json``
beside the sequences.  Such frames have no sqfit ground truth.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from ..geometry.camera import Camera
from ..observe.readers import read_keypoints, read_mask_image
from ..templates.template import CATEGORIES
from .format import DatasetError, Sample

#: BEHAVE objects that a sqfit category models.  The others (backpack,
#: basketball, chairs, keyboard, monitor, plastic container, stool,
#: suitcase, tables, toolbox, yoga ball and mat) have no template.
BEHAVE_CATEGORIES = {"trashbin": "trashcan", "boxlarge": "cardboard", "boxlong": "cardboard",
                     "boxmedium": "cardboard", "boxsmall": "cardboard", "boxtiny": "cardboard"}
BEHAVE_OBJECTS = ("backpack", "basketball", "boxlarge", "boxlong", "boxmedium", "boxsmall", "boxtiny", "chairblack",
                  "chairwood", "keyboard", "monitor", "plasticcontainer", "stool", "suitcase", "tablesmall",
                  "tablesquare", "toolbox", "trashbin", "yogaball", "yogamat")


def category_from_path(path):
    """The sqfit category of a frame folder: a BEHAVE object named in its
    sequence (mapped by :data:`BEHAVE_CATEGORIES`; ValueError for an object
    sqfit has no template for), else a sqfit category named in the path,
    else None."""
    parts = [p.lower() for p in Path(path).resolve().parts]
    for part in reversed(parts):
        for token in part.split("_"):
            if token in BEHAVE_OBJECTS:
                if token not in BEHAVE_CATEGORIES:
                    mapping = ", ".join(f"{k} -> {v}" for k, v in BEHAVE_CATEGORIES.items())
                    raise ValueError(f"the BEHAVE object {token!r} has no sqfit template; sqfit reads {mapping}")
                return BEHAVE_CATEGORIES[token]
    text = "/".join(parts)
    hits = [c for c in sorted(CATEGORIES, key=len, reverse=True) if c in text]
    return hits[0] if hits else None


def calibration_file(folder, kinect):
    """``calibs/<Date>/intrinsics/<N>/calibration.json`` for a frame folder,
    looked for in the folders above it, or None."""
    folder = Path(folder).resolve()
    n = kinect.lstrip("k")
    dates = {part.split("_")[0] for part in folder.parts if part.startswith("Date")}
    for up in folder.parents:
        for date in sorted(dates):
            p = up / "calibs" / date / "intrinsics" / n / "calibration.json"
            if p.exists():
                return p
    return None


def camera_from_calibration(path, width, height):
    """The colour camera of a BEHAVE ``calibration.json``, scaled to an image
    of ``width`` x ``height`` (a resized copy of the frame)."""
    try:
        c = json.loads(Path(path).read_text())["color"]
        sx, sy = width / float(c["width"]), height / float(c["height"])
        K = [[c["fx"] * sx, 0.0, (c["cx"] + 0.5) * sx - 0.5], [0.0, c["fy"] * sy, (c["cy"] + 0.5) * sy - 0.5],
             [0.0, 0.0, 1.0]]
    except (OSError, ValueError, KeyError, TypeError, ZeroDivisionError) as exc:
        raise DatasetError(f"{path}: not a BEHAVE calibration (color fx, fy, cx, cy, width, height): {exc}") from None
    return Camera(np.array(K), width, height)


def _frame_files(folder, kinect, sid):
    paths = {k: folder / f"{kinect}.{k}" for k in ("color.jpg", "person_mask.jpg", "obj_rend_mask.jpg", "color.json")}
    if not paths["obj_rend_mask.jpg"].exists() and (folder / f"{kinect}.obj_mask.jpg").exists():
        paths["obj_rend_mask.jpg"] = folder / f"{kinect}.obj_mask.jpg"  # the older CHORE layout
    for p in paths.values():
        if not p.exists():
            raise DatasetError(f"frame {sid}: missing file {p.name} ({p})")
    return paths


def load_behave_frame(folder, kinect="k1", category=None, camera=None, calibration=None) -> Sample:
    """One BEHAVE / CHORE frame as a :class:`~sqfit.datasets.Sample`.

    Parameters
    ----------
    folder : path
        The frame folder (``.../Date01_Sub01_trashbin/t0003.000``).
    kinect : str
        "k0" .. "k3".
    category : str, optional
        The sqfit category; by default from the sequence's object
        (:data:`BEHAVE_CATEGORIES`).
    camera : Camera, optional
        Intrinsics; by default from ``calibration``, else the capture's
        ``calibs`` folder when found above the frame, else the default camera.
    calibration : path, optional
        A BEHAVE ``calibration.json`` for this Kinect.

    Raises
    ------
    DatasetError
        A missing or corrupt file, naming the frame and the file.
    ValueError
        An object sqfit has no template for, listing the mapping.
    """
    folder = Path(folder)
    sid = f"{folder.name}/{kinect}"
    if not folder.is_dir():
        raise DatasetError(f"frame {sid}: folder {folder} does not exist")
    paths = _frame_files(folder, kinect, sid)
    img = cv2.imread(str(paths["color.jpg"]), cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(f"frame {sid}: corrupt image {paths['color.jpg'].name}")
    image = img[:, :, ::-1].copy()
    H, W = image.shape[:2]
    try:
        masks = {"human": read_mask_image(paths["person_mask.jpg"]), "object": read_mask_image(paths["obj_rend_mask.jpg"])}
    except (ValueError, FileNotFoundError) as exc:
        raise DatasetError(f"frame {sid}: {exc}") from None
    for k, m in masks.items():
        if m.shape != (H, W):  # masks are stored at the colour image's size; resize anything else
            masks[k] = cv2.resize(m.astype(np.uint8), (W, H), interpolation=cv2.INTER_NEAREST) > 0
    try:
        kp = read_keypoints(paths["color.json"], person=None, mask=masks["human"])
    except (ValueError, FileNotFoundError) as exc:
        raise DatasetError(f"frame {sid}: {exc}") from None
    cat = category or category_from_path(folder)
    if cat is None:
        raise DatasetError(f"frame {sid}: no category given and no BEHAVE object or sqfit category in its path")
    if cat not in CATEGORIES:
        raise ValueError(f"unknown category {cat!r}; valid: {', '.join(CATEGORIES)}")
    if camera is None:
        calib = calibration or calibration_file(folder, kinect)
        camera = camera_from_calibration(calib, W, H) if calib else Camera.default(W, H)
    return Sample(sid, cat, image, masks, kp, camera, None, folder)


def find_behave_frames(root, kinect="k1"):
    """Frame folders under ``root`` that hold ``kinect``'s colour image, sorted."""
    return sorted(p.parent for p in Path(root).rglob(f"{kinect}.color.jpg"))
