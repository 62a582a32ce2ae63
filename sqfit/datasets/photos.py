"""A plain folder of photos, with no ground truth.

    FOLDER/
      images/<id>.jpg|.jpeg|.png        the photos
      masks/<id>_human.png, <id>_object.png   optional, nonzero = mask (JPEG masks: above 127)
      keypoints/<id>.json               optional: COCO (person annotations with a flat
                                        ``keypoints`` array of x, y, v) or OpenPose
      cameras/<id>.json or camera.json  optional: K, width, height (else the default camera)
      categories.csv                    id,category (or one category for the whole folder)

A missing mask is allowed (an image with only a person); a missing category
is an error naming the image.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..geometry.camera import Camera
from ..observe.readers import read_image, read_keypoints, read_mask_image
from ..templates.template import CATEGORIES
from .format import DatasetError, Sample, read_json

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
MASK_SUFFIXES = (".png", ".jpg", ".jpeg")


def is_photo_folder(root) -> bool:
    """True for a folder with ``images/`` and no ``dataset.json``."""
    root = Path(root)
    return (root / "images").is_dir() and not (root / "dataset.json").exists()


def read_categories(root) -> dict:
    """``{id: category}`` from ``categories.csv`` (a header row is allowed)."""
    path = Path(root) / "categories.csv"
    if not path.exists():
        return {}
    out = {}
    with path.open(newline="") as fh:
        for k, row in enumerate(csv.reader(fh)):
            row = [c.strip() for c in row]
            if not row or not any(row) or (k == 0 and row[:2] == ["id", "category"]):
                continue
            if len(row) < 2 or row[1] not in CATEGORIES:
                raise DatasetError(f"{path}, line {k + 1}: expected 'id,category' with a category of "
                                   f"{', '.join(CATEGORIES)}, got {row}")
            out[row[0]] = row[1]
    return out


def _mask(root, sid, which, shape):
    for suffix in MASK_SUFFIXES:
        path = Path(root) / "masks" / f"{sid}_{which}{suffix}"
        if path.exists():
            try:
                m = read_mask_image(path)
            except ValueError as exc:
                raise DatasetError(f"image {sid}: {exc}") from None
            if m.shape != shape:
                raise DatasetError(f"image {sid}: {path.name} is {m.shape[1]} x {m.shape[0]}, "
                                   f"the image {shape[1]} x {shape[0]}")
            return m if m.any() else None
    return None


def _camera(root, sid, shape):
    root = Path(root)
    for path in (root / "cameras" / f"{sid}.json", root / "camera.json"):
        if path.exists():
            try:
                cam = Camera.from_dict(read_json(sid, path))
            except (ValueError, KeyError, TypeError) as exc:
                raise DatasetError(f"image {sid}: {path.name} is not a camera (K, width, height): {exc}") from None
            if (cam.height, cam.width) != shape:
                raise DatasetError(f"image {sid}: {path.name} is for {cam.width} x {cam.height} images, "
                                   f"the image is {shape[1]} x {shape[0]}")
            return cam
    return Camera.default(shape[1], shape[0])


def read_photo(root, sid, category):
    """One photo of a folder as a :class:`~sqfit.datasets.Sample` (no
    ground truth; ``keypoints`` None without a keypoint file)."""
    root = Path(root)
    path = next((root / "images" / f"{sid}{s}" for s in IMAGE_SUFFIXES if (root / "images" / f"{sid}{s}").exists()),
                None)
    if path is None:
        raise DatasetError(f"image {sid}: no images/{sid}.jpg or .png in {root}")
    try:
        image = read_image(path)
    except ValueError as exc:
        raise DatasetError(f"image {sid}: {exc}") from None
    shape = image.shape[:2]
    masks = {k: m for k in ("human", "object") if (m := _mask(root, sid, k, shape)) is not None}
    kp_path = root / "keypoints" / f"{sid}.json"
    keypoints = None
    if kp_path.exists():
        try:
            keypoints = read_keypoints(kp_path, person=None, mask=masks.get("human"))
        except ValueError as exc:
            raise DatasetError(f"image {sid}: {exc}") from None
        if not np.any(keypoints[:, 2] > 0):
            keypoints = None
    return Sample(sid, category, image, masks, keypoints, _camera(root, sid, shape), None, root)


class PhotoFolder(Sequence):
    """A lazy sequence of the photos of a folder (module docstring), all in
    the split "test".

    Parameters
    ----------
    root : path
    category : str, optional
        The category of every photo (else ``categories.csv``).
    """

    split = "test"

    def __init__(self, root, category=None):
        self.root = Path(root)
        if not (self.root / "images").is_dir():
            raise FileNotFoundError(f"{self.root} has no images/ folder: not a photo folder")
        if category is not None and category not in CATEGORIES:
            raise ValueError(f"category must be one of {', '.join(CATEGORIES)}, got {category!r}")
        self.category = category
        self.categories = read_categories(self.root)
        stems = sorted(p.stem for p in (self.root / "images").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        dup = sorted({s for s in stems if stems.count(s) > 1})
        if dup:
            raise DatasetError(f"{self.root}/images holds several files for the ids {dup}")
        self.ids = stems

    def category_of(self, sid) -> str:
        """The category of photo ``sid``; DatasetError naming it when unknown."""
        cat = self.category or self.categories.get(sid)
        if cat is None:
            raise DatasetError(f"image {sid}: no category: add '{sid},<category>' to categories.csv "
                               "or give one category for the folder (--category)")
        return cat

    def sample(self, sid) -> Sample:
        return read_photo(self.root, sid, self.category_of(sid))

    def __len__(self):
        return len(self.ids)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        return self.sample(self.ids[i])

    def __repr__(self):
        return f"PhotoFolder({str(self.root)!r}, {len(self)} photos)"
