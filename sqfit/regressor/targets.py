"""What the regressor predicts, read from a sample's ground truth: the
object's view yaw and elevation along the ray through its mask
(:mod:`sqfit.geometry.view`), its log size, its depth relative to the
person and its part states (as fractions of each joint's range)."""

from __future__ import annotations

import math

import numpy as np

from ..geometry.rotations import matrix_from_axis_angle
from ..geometry.view import view_angles

#: The continuous targets shared by every category, in order.
CONTINUOUS = ("elevation", "log_sx", "log_sy", "log_sz", "log_depth_ratio")


def mask_ray(mask, camera):
    """The ray (3,) through the centroid of ``mask``."""
    ys, xs = np.nonzero(mask)
    return camera.rays(np.array([[xs.mean(), ys.mean()]]))[0]


def part_fraction(template, leaf, q):
    """A leaf's joint value as a fraction of its range (0 at the lower limit)."""
    lo, hi = template.part(leaf).joint.limits
    return (q - lo) / (hi - lo)


def part_value(template, leaf, u):
    """The joint value of fraction ``u`` of a leaf's range, clipped to it."""
    lo, hi = template.part(leaf).joint.limits
    return float(lo + np.clip(u, 0.0, 1.0) * (hi - lo))


def sample_targets(sample):
    """``(theta, continuous (5,), parts {leaf: fraction})`` of a sample with
    ground truth; ``continuous`` follows :data:`CONTINUOUS` (NaN for the
    depth ratio of a sample without a person)."""
    from ..templates.template import load_template

    gt = sample.gt
    if gt is None:
        raise ValueError(f"sample {sample.id} has no ground truth to train on")
    t = load_template(sample.category)
    p = gt["object"]["parameters"]
    R = matrix_from_axis_angle(np.array([p["rot_x"], p["rot_y"], p["rot_z"]]))
    theta, elevation = view_angles(R, mask_ray(sample.masks["object"], sample.camera))
    log_s = [math.log(p[f"{t.root.name}.{a}"]) for a in ("sx", "sy", "sz")]
    human = (gt.get("human") or {}).get("primitives")
    ratio = math.log(p["tz"] / human[0]["translation"][2]) if human else math.nan
    parts = {leaf.name: part_fraction(t, leaf.name, p[f"{leaf.name}.q"]) for leaf in t.leaves}
    return theta, np.array([elevation, *log_s, ratio]), parts
