"""The on-disk dataset format (docs/data-format.md) and its lazy loader.

    DATASET/
      dataset.json                 format version, categories, counts, generator settings
      splits/train.txt, test.txt   sample ids, one per line
      samples/<id>/
        image.png                  RGB
        human_mask.png, object_mask.png   observed masks (0/255)
        parts/<object part>.png    GT visible object part masks
        iuv.png                    GT IUV: I (0 background, then the indices in gt.json
                                   "iuv_index"), U and V scaled to 0..255
        depth.png                  GT depth, uint16 millimetres, 0 on the background
        keypoints.json             COCO-17 detections with confidence
        camera.json                K, width, height
        gt.json                    posed primitives in the camera frame, part states, ...
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..geometry.camera import Camera
from ..templates.human import COCO17

FORMAT_NAME = "sqfit-hoi"
FORMAT_VERSION = 1
SPLITS = ("train", "test")


class DatasetError(ValueError):
    """A dataset file is missing or corrupt; the message names the sample and
    the file."""


def _atomic_write_bytes(path: Path, data: bytes):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=path.suffix)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_bytes(path, data: bytes):
    """Write ``data`` to ``path`` atomically (a temporary file, then a rename)."""
    _atomic_write_bytes(Path(path), data)


def write_json(path, obj):
    _atomic_write_bytes(Path(path), (json.dumps(obj, indent=1) + "\n").encode())


def write_png(path, img):
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 6])
    if not ok:
        raise OSError(f"could not encode {path}")
    _atomic_write_bytes(Path(path), buf.tobytes())


def keypoints_record(kp):
    return {"format": "coco17", "names": list(COCO17), "keypoints": np.asarray(kp, float).tolist()}


def write_sample(folder, scene):
    """Write one :class:`~sqfit.datasets.synth.Scene` into ``folder``."""
    folder = Path(folder)
    (folder / "parts").mkdir(parents=True, exist_ok=True)
    write_png(folder / "image.png", scene.image[:, :, ::-1])
    write_png(folder / "human_mask.png", scene.masks["human"].astype(np.uint8) * 255)
    write_png(folder / "object_mask.png", scene.masks["object"].astype(np.uint8) * 255)
    for key, m in scene.gt_masks["parts"].items():
        if key.startswith("object/"):  # human part masks are in iuv.png's I channel
            write_png(folder / "parts" / (key.split("/", 1)[1] + ".png"), m.astype(np.uint8) * 255)
    write_png(folder / "iuv.png", scene.iuv[:, :, ::-1])
    d = np.where(np.isfinite(scene.depth), np.round(scene.depth * 1000.0), 0)
    write_png(folder / "depth.png", np.clip(d, 0, 65535).astype(np.uint16))
    write_json(folder / "keypoints.json", keypoints_record(scene.keypoints))
    write_json(folder / "camera.json", scene.camera.to_dict())
    write_json(folder / "gt.json", scene.gt)  # last: its presence marks the sample complete


# --------------------------------------------------------------------------
# reading
def _read_png(sample, path, flags=cv2.IMREAD_UNCHANGED):
    if not path.exists():
        raise DatasetError(f"sample {sample}: missing file {path.name} ({path})")
    img = cv2.imread(str(path), flags)
    if img is None:
        raise DatasetError(f"sample {sample}: corrupt image {path.name} ({path})")
    return img


def read_json(sample, path):
    if not path.exists():
        raise DatasetError(f"sample {sample}: missing file {path.name} ({path})")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"sample {sample}: corrupt JSON {path.name} ({path}): {exc}") from None


def read_mask(sample, path, threshold=127):
    img = _read_png(sample, path, cv2.IMREAD_GRAYSCALE)
    return img > threshold


@dataclass
class Sample:
    """One sample: observations and (when known) ground truth.

    ``image`` (H, W, 3) uint8 RGB; ``masks`` {"human", "object"} bool (H, W)
    observed masks (a photo may lack either); ``keypoints`` (17, 3) COCO x,
    y, confidence, or None;
    ``camera`` :class:`~sqfit.Camera`; ``gt`` the gt.json dict or None;
    ``folder`` where it was read from.
    """

    id: str
    category: str
    image: np.ndarray
    masks: dict
    keypoints: np.ndarray
    camera: Camera
    gt: dict | None
    folder: Path | None = None

    def part_masks(self, instance="object") -> dict:
        """GT visible part masks ``{part: bool (H, W)}``: the object's from
        parts/, the human's from the I channel of iuv.png."""
        if self.folder is None or self.gt is None:
            return {}
        if instance == "object":
            names = list(self.gt["iuv_index"]["object"])
            return {n: read_mask(self.id, self.folder / "parts" / f"{n}.png") for n in names}
        if instance != "human":
            raise ValueError(f"instance must be 'human' or 'object', got {instance!r}")
        I = self.iuv()[..., 0]
        return {n: I == i for n, i in self.gt["iuv_index"]["human"].items()}

    def iuv(self) -> np.ndarray:
        """GT IUV (H, W, 3) uint8: I, U, V."""
        return _read_png(self.id, self.folder / "iuv.png")[:, :, ::-1].copy()

    def depth(self) -> np.ndarray:
        """GT depth (H, W) in metres, inf on the background."""
        d = _read_png(self.id, self.folder / "depth.png").astype(float) / 1000.0
        return np.where(d > 0, d, np.inf)


def read_sample(folder, sample_id=None, with_gt=True) -> Sample:
    """Read one sample folder of the sqfit format."""
    folder = Path(folder)
    sid = sample_id or folder.name
    if not folder.is_dir():
        raise DatasetError(f"sample {sid}: folder {folder} does not exist")
    image = _read_png(sid, folder / "image.png", cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    masks = {"human": read_mask(sid, folder / "human_mask.png"),
             "object": read_mask(sid, folder / "object_mask.png")}
    for k, m in masks.items():
        if m.shape != image.shape[:2]:
            raise DatasetError(f"sample {sid}: {k}_mask.png has shape {m.shape}, image {image.shape[:2]}")
    kp = read_json(sid, folder / "keypoints.json")
    try:
        keypoints = np.asarray(kp["keypoints"], float)
        if keypoints.shape != (17, 3):
            raise ValueError(f"shape {keypoints.shape}")
    except (KeyError, ValueError, TypeError) as exc:
        raise DatasetError(f"sample {sid}: keypoints.json must hold 17 [x, y, c] rows: {exc}") from None
    cam_d = read_json(sid, folder / "camera.json")
    try:
        camera = Camera.from_dict(cam_d)
    except (ValueError, TypeError) as exc:
        raise DatasetError(f"sample {sid}: camera.json is invalid: {exc}") from None
    gt = read_json(sid, folder / "gt.json") if with_gt else None
    category = (gt or {}).get("category") or sid.rsplit("_", 1)[0]
    return Sample(sid, category, image, masks, keypoints, camera, gt, folder)


class Dataset(Sequence):
    """A lazy sequence of :class:`Sample`: files are read on indexing."""

    def __init__(self, root, split="test"):
        self.root = Path(root)
        if not self.root.is_dir():
            raise FileNotFoundError(f"dataset folder {self.root} does not exist")
        meta = self.root / "dataset.json"
        if not meta.exists():
            raise DatasetError(f"{self.root} holds no dataset.json: not a sqfit dataset")
        self.meta = read_json("dataset", meta)
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        sp = self.root / "splits" / f"{split}.txt"
        if not sp.exists():
            raise DatasetError(f"{self.root}: missing split file splits/{split}.txt")
        self.split = split
        self.ids = [line.strip() for line in sp.read_text().splitlines() if line.strip()]

    def __len__(self):
        return len(self.ids)

    def sample(self, sid) -> Sample:
        """The sample ``sid``."""
        return read_sample(self.root / "samples" / sid, sid)

    def category_of(self, sid) -> str:
        """A sample's category: from its gt.json when there is one, else the
        id's prefix (sqfit ids are <category>_<number>)."""
        try:
            return json.loads((self.root / "samples" / sid / "gt.json").read_text())["category"]
        except (OSError, ValueError, KeyError):
            return sid.rsplit("_", 1)[0]

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        return self.sample(self.ids[i])

    def __repr__(self):
        return f"Dataset({str(self.root)!r}, split={self.split!r}, {len(self)} samples)"


def load(path, split="test", category=None):
    """A dataset folder's ``split`` as a lazy sequence of samples (id,
    category, image, masks, keypoints, camera, gt).

    Parameters
    ----------
    path : path
        A sqfit dataset (``sqfit synth``), or a plain photo folder
        (:mod:`sqfit.datasets.photos`: ``images/``, ``masks/``, ...).
    split : str
        "train" or "test"; a photo folder has "test" only.
    category : str, optional
        A photo folder's category for every photo (else its categories.csv).

    Returns
    -------
    Dataset or PhotoFolder
    """
    from .photos import PhotoFolder, is_photo_folder

    if is_photo_folder(path):
        if split != "test":
            raise ValueError(f"split: a photo folder has only the split 'test', got {split!r}")
        return PhotoFolder(path, category)
    if category is not None:
        raise ValueError("category is for a photo folder; a sqfit dataset records each sample's category")
    return Dataset(path, split)


# --------------------------------------------------------------------------
# a results folder (sqfit batch): <id>.json, <id>.error.json and batch.json
RESULT = ".json"
ERROR = ".error.json"
BATCH_FILE = "batch.json"


def result_path(out, sample_id) -> Path:
    return Path(out) / f"{sample_id}{RESULT}"


def error_path(out, sample_id) -> Path:
    return Path(out) / f"{sample_id}{ERROR}"


def is_complete(path) -> bool:
    """True when ``path`` holds a whole result (it parses and names its sample)."""
    try:
        return "id" in json.loads(Path(path).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return False
