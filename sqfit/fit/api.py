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
    if min(img.shape[:2]) < 8:
        raise ValueError(f"image must be at least 8 x 8 pixels, got {img.shape[1]} x {img.shape[0]}")
    return img


def _mask(m, name, shape, label=None):
    from ..observe.readers import as_mask

    a = as_mask(m, name, label)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape} (the image's), got {a.shape}")
    if not a.any():
        raise ValueError(f"{name} is empty; leave it out for an image without it")
    return a


def _masks(masks, category, shape, mask_labels=None):
    if not isinstance(masks, dict):
        raise ValueError("masks must be a dict with 'human' and/or 'object' (H, W) masks")
    bad = set(masks) - {"human", "object", "parts"}
    if bad:
        raise ValueError(f"masks has unknown keys {sorted(bad)}; allowed: 'human', 'object', 'parts'")
    labels = dict(mask_labels or {})
    if set(labels) - {"human", "object"}:
        raise ValueError(f"mask_labels has unknown keys {sorted(set(labels) - {'human', 'object'})}")
    ms = {k: _mask(masks[k], f"masks[{k!r}]", shape, labels.get(k)) for k in ("human", "object")
          if masks.get(k) is not None}
    if not ms:
        raise ValueError("masks must hold a 'human' or an 'object' mask")
    parts = None
    if masks.get("parts"):
        from ..observe.readers import as_mask

        names = load_template(category).part_names
        parts = {}
        for k, m in dict(masks["parts"]).items():
            if k not in names:
                raise ValueError(f"masks['parts'] names unknown part {k!r}; {category} has {names}")
            parts[k] = as_mask(m, f"masks['parts'][{k!r}]")
            if parts[k].shape != shape:
                raise ValueError(f"masks['parts'][{k!r}] must have shape {shape} (the image's)")
    return ms, parts


def _keypoints(keypoints, human_mask):
    if keypoints is None:
        return None
    if isinstance(keypoints, (str, Path)):
        from ..observe.readers import read_keypoints

        kp = read_keypoints(keypoints, person=None, mask=human_mask)
    else:
        try:
            kp = np.asarray(keypoints, float)
        except (TypeError, ValueError):
            raise ValueError("keypoints must be a (17, 3) COCO array (x, y, confidence) or a JSON path") from None
    if kp.shape != (17, 3) or not np.all(np.isfinite(kp)):
        raise ValueError(f"keypoints must be a finite (17, 3) COCO array (x, y, confidence), got {kp.shape}")
    if np.any(kp[:, 2] < 0):
        raise ValueError("keypoints: confidences must be >= 0")
    if not np.any(kp[:, 2] > 0):
        raise ValueError("keypoints: every confidence is zero; pass keypoints=None instead")
    return kp


def _camera(camera, W, H):
    try:
        cam = _read_camera(camera, W, H)
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith("camera") else f"camera: {msg}") from None
    if (cam.width, cam.height) != (W, H):
        raise ValueError(f"camera is {cam.width} x {cam.height} but the image is {W} x {H}")
    return cam


def _read_camera(camera, W, H):
    if camera is None:
        cam = Camera.default(W, H)
    elif isinstance(camera, Camera):
        cam = camera
    elif isinstance(camera, dict):
        cam = Camera.from_dict(camera)
    elif isinstance(camera, (str, Path)):
        import json

        path = Path(camera)
        if not path.exists():
            raise FileNotFoundError(f"camera file not found: {path}")
        try:
            cam = Camera.from_dict(json.loads(path.read_text()))
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"camera file {path} is not a camera JSON (K, width, height): {exc}") from None
    else:
        raise ValueError("camera must be a sqfit.Camera, a dict with K, width, height, a JSON path or None")
    return cam


def check_inputs(image, masks, category, keypoints=None, camera=None, object_keypoints=None, mask_labels=None):
    """Validate and normalise the inputs of :func:`sqfit.fit`; raises
    ValueError / FileNotFoundError naming the argument."""
    if category not in CATEGORIES:
        raise ValueError(f"category must be one of {', '.join(CATEGORIES)}, got {category!r}")
    img = _image(image)
    H, W = img.shape[:2]
    ms, parts = _masks(masks, category, (H, W), mask_labels)
    kp = _keypoints(keypoints, ms.get("human"))
    cam = _camera(camera, W, H)
    okp = None
    if object_keypoints is not None:
        okp = np.asarray(object_keypoints, float)
        n = len(load_template(category).parts)
        if okp.shape != (n, 3) or not np.all(np.isfinite(okp)):
            raise ValueError(f"object_keypoints must be finite ({n}, 3): one x, y, confidence per part")
    return Observations(img, ms, parts, kp, cam, okp)


def fit(image, masks, category, keypoints=None, camera=None, *, variant="full", options=None,
        object_keypoints=None, mask_labels=None, id=None, **overrides) -> FitResult:
    """Fit the human and object templates to one image.

    Parameters
    ----------
    image : (H, W, 3) uint8 array or path
    masks : dict
        ``"human"`` and/or ``"object"``: (H, W) masks as bool, integers 0/1 or
        0/255, floats in [0, 1] (thresholded at 0.5) or label images (with
        ``mask_labels``); optionally ``"parts"``: ``{object part name: mask}``
        when part masks are known.
    category : str
        One of :func:`sqfit.categories`.
    keypoints : (17, 3) array or path, optional
        COCO-17 x, y, confidence (pixels), or a COCO/OpenPose JSON file; of a
        file with several people, the one whose keypoints fall most inside
        the human mask is taken.
    camera : Camera, dict or path, optional
        Intrinsics; the documented default camera if None.
    variant : str
        full, mask_only, rigid, no_iuv, no_hoi, obj_kp, oracle_parts, regressor_only
        or no_regressor (:data:`sqfit.fit.recipes.VARIANTS`).
    options : FitOptions, optional
        Settings and weights; ``**overrides`` replace single fields
        (``hoi=0.5``, ``max_nfev=20``, ...).
    object_keypoints : (n_parts, 3) array, optional
        2D object part centres, used only by the obj_kp variant.
    mask_labels : dict, optional
        ``{"human": k, "object": j}``: the labels to pick when a mask is a
        label image.

    Returns
    -------
    FitResult
        ``success=False`` with the reason when a stage diverged (a root
        outside ``FitOptions.depth_range``).

    Raises
    ------
    ValueError, FileNotFoundError
        For invalid input, naming the argument, before any optimisation;
        :class:`sqfit.regressor.ModelError` (a ValueError) for a regressor
        model that is missing, unreadable or of another feature version.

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
    obs = check_inputs(image, masks, category, keypoints, camera, object_keypoints, mask_labels)
    if opts.uses_regressor:
        from ..regressor import load_model

        load_model(opts.regressor_model or None)  # a missing or stale model fails here, before any work
    from . import pipeline

    return pipeline.run(obs, opts, category, id=id)
