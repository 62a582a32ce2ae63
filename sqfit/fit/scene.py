"""What a fitted person tells about the scene, and the category's HOI
statistics: the floor under the feet, the keypoints, the part label map."""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

import numpy as np

from ..geometry.constants import HUMAN_HEIGHT
from ..templates.template import load_template
from . import terms
from .context import root_matrix


@lru_cache(maxsize=1)
def hoi_statistics():
    """Expected HOI directions per category, from the synthetic train split
    (tools/make_hoi_stats.py)."""
    f = resources.files("sqfit.fit").joinpath("data", "hoi_stats.json")
    return json.loads(f.read_text()) if f.is_file() else {}


@lru_cache(maxsize=1)
def human_template():
    return load_template("human")


def floor_from_human(ph):
    """A point on the floor and the up direction (camera frame) of a fitted
    human ``ph`` (Parameters): the floor is level with the lowest point of
    the feet."""
    m = human_template().pose(ph)
    up = root_matrix(ph.values()) @ np.array([0.0, 1.0, 0.0])
    pts = np.vstack([m.primitives[n].surface(terms.SAMPLE_ETA, terms.SAMPLE_OMEGA) for n in ("left_foot", "right_foot")])
    return pts[np.argmin(pts @ up)], up


def person_height_px(ph, camera, scale=1.0):
    """The height (pixels, divided by ``scale``) that a person of the
    template's height standing at the fitted root's depth would have in the
    image: ``f * HUMAN_HEIGHT / z``.  It does not depend on the posture: it
    measures how far the person is, in the units of the keypoints' noise."""
    f = 0.5 * (camera.K[0][0] + camera.K[1][1])
    return float(f * HUMAN_HEIGHT / max(float(ph.values()["tz"]), 1e-6) / scale)


def person_prior_weight(height_px, reference_px):
    """The weight of the object search's priors from the person
    (:data:`~sqfit.fit.recipes.PERSON_PLACED`) for a person ``height_px``
    tall in the image: ``min(1, (height_px / reference_px) ** 2)``, 1 when
    ``reference_px`` is 0.  A fitted person's depth comes from the keypoints'
    spread, so its error grows as the person shrinks in the image, as the
    inverse of the height; a prior tied to that depth weighs as its inverse
    variance, the square of the height."""
    if reference_px <= 0:
        return 1.0
    return float(min(1.0, (height_px / reference_px) ** 2))


def keypoints_from_human(ph):
    """The fitted human's 17 keypoints (17, 3), camera frame."""
    return np.asarray(terms.human_keypoints_3d(human_template(), ph.values()), float).reshape(17, 3)


def part_label_map(template, part_masks):
    """Label image (template part index + 1) from ``{part: mask}``."""
    lab = None
    for i, p in enumerate(template.parts):
        m = part_masks.get(p.name)
        if m is None:
            continue
        if lab is None:
            lab = np.zeros(m.shape, np.int32)
        lab[np.asarray(m, bool)] = i + 1
    return lab
