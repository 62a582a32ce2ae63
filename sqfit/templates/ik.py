"""Small inverse-kinematics helpers on the human template (numpy).

Used to pose synthetic humans (a hand on a handle) and available to the
fitting engine for initialisation.  Poses are solved in whatever frame the
parameters' root pose is expressed in.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from .articulated import human_point


def wrist_position(template, params, side):
    """World position of the ``side`` ("left"/"right") wrist joint."""
    hand = template.part(f"{side}_hand")
    return np.asarray(human_point(template, params.values(), hand.name, hand.joint.center)).ravel()


def reach(template, params, side, target, reg=0.05, max_nfev=60):
    """Move the ``side`` arm (collar, upper arm, forearm) so the wrist gets as
    close to ``target`` (3,) as the joint limits allow.

    Returns ``(params, distance)``: a new parameter set and the remaining
    wrist-to-target distance in metres.  ``reg`` pulls the joints toward
    their starting values (metres of error per radian).
    """
    names = [n for n in (f"{side}_collar.ry", f"{side}_collar.rz", f"{side}_upper_arm.rx",
                         f"{side}_upper_arm.ry", f"{side}_upper_arm.rz", f"{side}_forearm.rx",
                         f"{side}_forearm.ry") if params[n].vary]
    x0 = np.array([params[n].value for n in names])
    lo = np.array([params[n].min for n in names])
    hi = np.array([params[n].max for n in names])
    hand = template.part(f"{side}_hand")
    base = params.values()
    target = np.asarray(target, float)

    def resid(x):
        v = dict(base)
        v.update(zip(names, x))
        w = np.asarray(human_point(template, v, hand.name, hand.joint.center)).ravel()
        return np.r_[w - target, reg * (x - x0)]

    res = least_squares(resid, np.clip(x0, lo, hi), bounds=(lo, hi), max_nfev=max_nfev)
    out = params.copy()
    for n, v in zip(names, res.x):
        out.set(n, float(v), clip=True)
    return out, float(np.linalg.norm(wrist_position(template, out, side) - target))
