"""``sqfit.fit``: input checks at the boundary, then the stages."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry.camera import Camera
from ..templates.template import CATEGORIES, load_template
from .options import FitOptions
from .result import FitResult

@dataclass
class Observations:
    """Checked inputs of one fit."""

    image: np.ndarray
    masks: dict
    parts: dict | None
    keypoints: np.ndarray | None
    camera: Camera
    object_keypoints: np.ndarray | None = None

    @property
    def scale(self) -> float:
        return max(self.camera.width, self.camera.height) / 256.0


def _image(image):
    if isinstance(image, (str, Path)):
        from ..observe.readers import read_image

        return read_image(image)
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"image must be an (H, W, 3) uint8 array or a path, got shape {img.shape} {img.dtype}")
    return img


def _mask(m, name, shape):
    a = np.asarray(m)
    if a.shape != shape:
        raise ValueError(f"masks[{name!r}] must have shape {shape} (the image's), got {a.shape}")
    if a.dtype != bool:
        raise ValueError(f"masks[{name!r}] must be a bool array, got dtype {a.dtype}")
    if not a.any():
        raise ValueError(f"masks[{name!r}] is empty; leave it out for an image without it")
    return a


def check_inputs(image, masks, category, keypoints=None, camera=None, object_keypoints=None):
    """Validate and normalise the inputs of :func:`sqfit.fit`; raises
    ValueError / FileNotFoundError naming the argument."""
    if category not in CATEGORIES:
        raise ValueError(f"category must be one of {', '.join(CATEGORIES)}, got {category!r}")
    img = _image(image)
    H, W = img.shape[:2]
    if not isinstance(masks, dict):
        raise ValueError("masks must be a dict with 'human' and/or 'object' (H, W) bool arrays")
    bad = set(masks) - {"human", "object", "parts"}
    if bad:
        raise ValueError(f"masks has unknown keys {sorted(bad)}; allowed: 'human', 'object', 'parts'")
    ms = {k: _mask(masks[k], k, (H, W)) for k in ("human", "object") if masks.get(k) is not None}
    if not ms:
        raise ValueError("masks must hold a 'human' or an 'object' mask")
    parts = None
    if masks.get("parts"):
        t = load_template(category)
        parts = {}
        for k, m in masks["parts"].items():
            if k not in t.part_names:
                raise ValueError(f"masks['parts'] names unknown part {k!r}; {category} has {t.part_names}")
            a = np.asarray(m)
            if a.shape != (H, W) or a.dtype != bool:
                raise ValueError(f"masks['parts'][{k!r}] must be an (H, W) bool array")
            parts[k] = a
    kp = None
    if keypoints is not None:
        if isinstance(keypoints, (str, Path)):
            from ..observe.readers import read_keypoints

            kp = read_keypoints(keypoints)
        else:
            kp = np.asarray(keypoints, float)
        if kp.shape != (17, 3) or not np.all(np.isfinite(kp)):
            raise ValueError(f"keypoints must be a finite (17, 3) COCO array (x, y, confidence), got {kp.shape}")
        if not np.any(kp[:, 2] > 0):
            raise ValueError("keypoints: every confidence is zero; pass keypoints=None instead")
    if camera is None:
        cam = Camera.default(W, H)
    elif isinstance(camera, Camera):
        cam = camera
    elif isinstance(camera, dict):
        cam = Camera.from_dict(camera)
    elif isinstance(camera, (str, Path)):
        import json

        cam = Camera.from_dict(json.loads(Path(camera).read_text()))
    else:
        raise ValueError("camera must be a sqfit.Camera, a dict with K, width, height, a JSON path or None")
    if (cam.width, cam.height) != (W, H):
        raise ValueError(f"camera is {cam.width} x {cam.height} but the image is {W} x {H}")
    okp = None
    if object_keypoints is not None:
        okp = np.asarray(object_keypoints, float)
        n = len(load_template(category).parts)
        if okp.shape != (n, 3):
            raise ValueError(f"object_keypoints must be ({n}, 3): one x, y, confidence per part")
    return Observations(img, ms, parts, kp, cam, okp)


def fit(image, masks, category, keypoints=None, camera=None, *, variant="full", options=None,
        object_keypoints=None, id=None, **overrides) -> FitResult:
    """Fit the human and object templates to one image.

    Parameters
    ----------
    image : (H, W, 3) uint8 array or path
    masks : dict
        ``"human"`` and/or ``"object"``: (H, W) bool; optionally ``"parts"``:
        ``{object part name: (H, W) bool}`` when part masks are known.
    category : str
        One of :func:`sqfit.categories`.
    keypoints : (17, 3) array or path, optional
        COCO-17 x, y, confidence (pixels), or a COCO/OpenPose JSON file.
    camera : Camera, dict or path, optional
        Intrinsics; the documented default camera if None.
    variant : str
        full, mask_only, rigid, no_iuv, no_hoi, obj_kp or oracle_parts.
    options : FitOptions, optional
        Settings and weights; ``**overrides`` replace single fields
        (``hoi=0.5``, ``max_nfev=20``, ...).
    object_keypoints : (n_parts, 3) array, optional
        2D object part centres, used only by the obj_kp variant.

    Returns
    -------
    FitResult
        ``success=False`` with the reason when a stage diverged (a root
        outside ``FitOptions.depth_range``).

    Raises
    ------
    ValueError, FileNotFoundError
        For invalid input, naming the argument, before any optimisation.

    See Also
    --------
    sqfit.fit.recipes.STAGES : the stages this runs, their terms and weights.

    Examples
    --------
    A laptop scene of the embedded sample:

    >>> from sqfit.datasets import load
    >>> from sqfit.datasets.sample import sample_path
    >>> test = load(sample_path(), "test")
    >>> s = test[test.ids.index("laptop_0001")]
    >>> r = fit(s.image, s.masks, s.category, s.keypoints, s.camera)
    >>> r.success, list(r.stages), sorted(r.part_states)
    (True, ['human', 'object', 'joint'], ['lid'])
    >>> r.object.primitives["lid"].size.shape
    (3,)
    """
    opts = (options or FitOptions()).with_overrides(variant=variant, **overrides)
    obs = check_inputs(image, masks, category, keypoints, camera, object_keypoints)
    from . import pipeline

    return pipeline.run(obs, opts, category, id=id)
