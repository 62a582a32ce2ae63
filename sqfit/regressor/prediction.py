"""``sqfit.regress``: the regressor's feed-forward estimate of one image's
object, with its spread."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..geometry.view import view_rotation
from .features import features
from .model import Regressor, bin_centres
from .targets import CONTINUOUS, mask_ray, part_value

#: The model shipped in the package (docs/regressor.md says how it was trained).
SHIPPED_MODEL = Path(__file__).parent / "data" / "regressor.npz"


@functools.lru_cache(maxsize=4)
def _load(path):
    return Regressor.load(path)


def load_model(path=None) -> Regressor:
    """The regressor stored at ``path`` (the shipped model if None), read
    once per process."""
    return _load(str(Path(path).resolve()) if path else str(SHIPPED_MODEL))


@dataclass
class Regression:
    """The regressor's estimate of one object.

    Attributes
    ----------
    category : str
    yaw_probabilities : (YAW_BINS,) array
        The view yaw's distribution over :attr:`yaw_bins` (radians; 0 faces
        the camera, pi faces away: :mod:`sqfit.geometry.view`).
    yaw : float
        The refined yaw of the most probable bin (radians).
    elevation : float
        The camera's elevation above the object's ground plane (radians).
    log_scale : (3,) array
        Log size factors of the root (x, y, z) against the template.
    log_depth_ratio : float
        ``log(object depth / person depth)``, the person's root depth.
    part_states : dict
        ``{leaf: joint value}`` (radians or metres).
    spread : dict
        Leave-one-out RMS error of each continuous output in training:
        ``elevation``, ``log_sx``, ..., ``log_depth_ratio`` and
        ``parts: {leaf: fraction of the joint's range}``.
    ray : (3,) array
        The ray through the object mask's centroid, along which the yaw and
        elevation are measured.
    """

    category: str
    yaw_probabilities: np.ndarray
    yaw: float
    elevation: float
    log_scale: np.ndarray
    log_depth_ratio: float
    part_states: dict
    spread: dict
    ray: np.ndarray
    model: dict = field(default_factory=dict, repr=False)

    @property
    def yaw_bins(self):
        return bin_centres(len(self.yaw_probabilities))

    @property
    def rotation(self):
        """The rotation (3, 3), template to camera, of the refined yaw and the elevation."""
        return view_rotation(self.yaw, self.elevation, self.ray)

    @property
    def flip_probability(self) -> float:
        """The probability mass more than 90 degrees from :attr:`yaw`."""
        d = np.abs((self.yaw_bins - self.yaw + math.pi) % (2 * math.pi) - math.pi)
        return float(self.yaw_probabilities[d > math.pi / 2].sum())

    def yaw_modes(self, n=2):
        """The ``n`` most probable local maxima of the yaw distribution:
        ``[(yaw radians, probability mass of the peak and its neighbours)]``."""
        p = self.yaw_probabilities
        k = len(p)
        peaks = [i for i in range(k) if p[i] >= p[i - 1] and p[i] >= p[(i + 1) % k]]
        mass = {i: float(p[i - 1] + p[i] + p[(i + 1) % k]) for i in peaks}
        top = sorted(peaks, key=lambda i: -mass[i])[:n]
        return [(refined_yaw(p, i), mass[i]) for i in top]

    def hypothesis_yaws(self, mass=0.9, minimum=4):
        """The bins' yaws in order of probability until they hold ``mass``
        (at least ``minimum`` of them): where the search should look."""
        order = np.argsort(-self.yaw_probabilities, kind="stable")
        held = np.cumsum(self.yaw_probabilities[order])
        n = max(int(np.searchsorted(held, mass) + 1), minimum)
        return [float(self.yaw_bins[i]) for i in order[:n]]

    @classmethod
    def from_dict(cls, d) -> "Regression":
        """The inverse of :meth:`to_dict`."""
        return cls(d["category"], np.asarray(d["yaw_probabilities"], float), float(d["yaw"]), float(d["elevation"]),
                   np.asarray(d["log_scale"], float), float(d["log_depth_ratio"]), dict(d["part_states"]),
                   dict(d["spread"]), np.asarray(d["ray"], float))

    def to_dict(self) -> dict:
        return {"category": self.category, "yaw_probabilities": self.yaw_probabilities.tolist(), "yaw": self.yaw,
                "elevation": self.elevation, "log_scale": self.log_scale.tolist(),
                "log_depth_ratio": self.log_depth_ratio, "part_states": dict(self.part_states),
                "flip_probability": self.flip_probability, "spread": self.spread, "ray": self.ray.tolist()}


def refined_yaw(p, i):
    """The circular mean of bin ``i`` and its two neighbours, weighted by ``p``."""
    k = len(p)
    idx = [(i - 1) % k, i, (i + 1) % k]
    c = bin_centres(k)[idx]
    w = p[idx]
    return float(math.atan2(np.sum(w * np.sin(c)), np.sum(w * np.cos(c))) % (2 * math.pi))


def predict(obs, category, model=None) -> Regression:
    """The :class:`Regression` of checked observations (``sqfit.fit``'s
    :class:`~sqfit.fit.api.Observations`) with ``model`` (the shipped one if None)."""
    from ..templates.template import load_template

    if "object" not in obs.masks:
        raise ValueError("masks['object'] is missing: the regressor needs the object's mask")
    m = model if isinstance(model, Regressor) else load_model(model)
    x = features(obs.image, obs.masks, category, obs.keypoints, obs.camera)
    p, cont, cspread, parts, pspread = m.predict(x, category)
    t = load_template(category)
    values = dict(zip(CONTINUOUS, cont))
    states = {leaf.name: part_value(t, leaf.name, parts.get(leaf.name, 0.5)) for leaf in t.leaves}
    i = int(np.argmax(p))
    return Regression(category, p, refined_yaw(p, i), float(values["elevation"]),
                      np.array([values["log_sx"], values["log_sy"], values["log_sz"]]),
                      float(values["log_depth_ratio"]), states,
                      {**dict(zip(CONTINUOUS, map(float, cspread))), "parts": dict(pspread)},
                      mask_ray(obs.masks["object"], obs.camera), {"command": m.meta.get("command", "")})


def regress(image, masks, category, keypoints=None, camera=None, *, model=None, mask_labels=None) -> Regression:
    """The regressor's estimate of the object's pose, size and part states,
    with no optimisation (the feed-forward baseline).

    Parameters
    ----------
    image, masks, category, keypoints, camera, mask_labels
        As :func:`sqfit.fit`; ``masks`` must hold ``"object"``.
    model : path or Regressor, optional
        A model from ``sqfit train-regressor``; the shipped model if None.

    Returns
    -------
    Regression

    Raises
    ------
    ValueError
        Invalid input (naming the argument), or no object mask.
    sqfit.regressor.ModelError
        A model that is missing, unreadable or of another feature version.

    Examples
    --------
    >>> import sqfit
    >>> from sqfit.datasets.sample import sample_path
    >>> s = sqfit.datasets.load(sample_path(), "test")[0]
    >>> r = sqfit.regress(s.image, s.masks, s.category, s.keypoints, s.camera)
    >>> r.yaw_probabilities.shape, round(float(r.yaw_probabilities.sum()), 6)
    ((24,), 1.0)
    """
    from ..fit.api import check_inputs

    obs = check_inputs(image, masks, category, keypoints, camera, mask_labels=mask_labels)
    return predict(obs, category, model)
