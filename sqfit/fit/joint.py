"""The joint stage: the object's pose, size and joints with the person's
root, kept only if it does not explain the image clearly worse than the
search (stage ``joint`` of :data:`sqfit.fit.recipes.STAGES`)."""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ..templates.template import moving_leaves
from . import evidence, recipes
from .contact import MIRRORS
from .context import HumanPose, ObjectPose, TermContext
from .evidence import conditions
from .failures import check_depth
from .assembly import blocks, bound_problem, free_params, open_values, restore_vary, structure
from .problem import Inputs, LeastSquares
from .scene import hoi_statistics


def near_root_bounds(Q, options):
    """Bounds of ``Q``'s varying root parameters near their current values."""
    lo, hi = Q.bounds()
    z = abs(Q["tz"].value)
    for k, p in enumerate(q for q in Q if q.vary):
        r = (options.joint_root_depth_fraction * z + options.joint_root_slack_m if p.name in ("tx", "ty", "tz")
             else options.joint_root_rad)
        lo[k], hi[k] = max(lo[k], p.value - r), min(hi[k], p.value + r)
    return lo, hi


def joint_problem(h, Qh, t, Qo, uses, ev, stats):
    """The bound least-squares problem of stage joint."""
    opts = ev.options
    no, nh = len(Qo.vector()), (len(Qh.vector()) if Qh is not None else 0)

    def build():
        inputs = Inputs()
        x = ca.SX.sym("x", no + nh)
        vo = open_values(Qo, x[:no], inputs, "fixed_object")
        for p in t.leaves:  # leaves keep the root's size in the search; they follow it here too
            for a in ("sx", "sy", "sz"):
                vo[f"{p.name}.{a}"] = vo[f"{t.root.name}.{a}"]
        hands = inputs.array("hand_local", (2 * MIRRORS, 3)) if opts.contact_mirrored_arms and Qh is not None else None
        human = HumanPose(h, open_values(Qh, x[no:], inputs, "fixed_human"), hand_local=hands) if Qh is not None else None
        ctx = TermContext(opts, t, stats, human, ObjectPose(t, vo))
        return LeastSquares(x, blocks(uses, ctx, inputs, opts.weights), inputs)

    ev.fixed = {"fixed_object": Qo, **({"fixed_human": Qh} if Qh is not None else {})}
    key = ("joint", t.fingerprint, h.fingerprint, structure(Qo), structure(Qh), opts, uses)
    return bound_problem(key, build, ev)


def fit_joint(h, ph, t, po, obs, options, search):
    """Stage joint: the object's pose, size and joints with the human's
    root; returns ``(human params, object params, info, term values)``."""
    t0 = time.perf_counter()
    stage = recipes.stage("joint")
    labels = search.part_labels if search is not None else None
    if labels is not None and labels.shape != obs.image.shape[:2]:  # the search ran on a smaller view
        import cv2

        labels = cv2.resize(labels.astype(np.int32), obs.image.shape[1::-1], interpolation=cv2.INTER_NEAREST)
    regression = getattr(search, "regression", None)
    holds = conditions(obs, options, t, ph is not None, labels, regression)
    uses = recipes.active_terms(stage, holds, options.weights)
    obj_free = {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz", *(f"{t.root.name}.{a}" for a in ("sx", "sy", "sz"))}
    if not (search is not None and search.parts_held):
        obj_free |= {f"{n}.q" for n in moving_leaves(t, options.flags.rigid, options.unseen_hinge_ratio)}
    Qo = free_params(po, obj_free)
    Qh = free_params(ph, {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz"}) if ph is not None else None
    ev = evidence.StageEvidence(obs, options, stage, part_labels=labels, human=ph, regression=regression, template=t,
                                contact=getattr(search, "contact", None))
    prob = joint_problem(h, Qh, t, Qo, uses, ev, hoi_statistics().get(t.name))
    lo_h, hi_h = near_root_bounds(Qh, options) if Qh is not None else ([], [])
    lo, hi = np.r_[Qo.bounds()[0], lo_h], np.r_[Qo.bounds()[1], hi_h]
    x0 = np.r_[Qo.vector(), Qh.vector() if Qh is not None else []]
    before = prob.terms(x0)
    xv, inf = prob.solve(x0, lo, hi, getattr(options, stage.budget))
    no = len(Qo.vector())
    po2 = Qo.updated(xv[:no])
    for p in t.leaves:
        for a in ("sx", "sy", "sz"):
            po2.set(f"{p.name}.{a}", po2[f"{t.root.name}.{a}"].value, clip=True)
    restore_vary(po2, t)
    check_depth(po2, "object (joint stage)", options)
    ph2 = Qh.updated(xv[no:]) if Qh is not None else None
    if ph2 is not None:
        restore_vary(ph2, h)
        check_depth(ph2, "human (joint stage)", options)
    info = {"evaluations": inf["evaluations"], "seconds": time.perf_counter() - t0, "success": inf["success"],
            "message": inf["message"], "cost_before": float(sum(before.values())), "cost_after": inf["cost"]}
    return ph2, po2, info, prob.terms(xv)


def accept_joint(search, po, po2, options):
    """Stage joint's rule "image_not_worse": the joint stage may trade image
    evidence for contact and priors, but not explain the image clearly
    worse than the search.  Returns ``(accepted, before, after)``."""
    before = search.image_loss(search.space.from_params(po))
    after = search.image_loss(search.space.from_params(po2))
    return _passes(before, after, options), before, after


def _passes(before, after, options):
    return bool(after <= options.joint_accept_ratio * before + options.joint_accept_slack)


def backtrack_joint(search, ph, po, ph2, po2, before, options):
    """A refused joint stage's step taken part of the way, from the search's
    ``(ph, po)`` toward the joint stage's ``(ph2, po2)``: the first of
    ``options.joint_backtrack``'s fractions whose object passes the rule of
    :func:`accept_joint` against the search's image loss ``before``.
    Returns ``(fraction, human, object, image loss)``, or None if no
    fraction passes."""
    for f in options.joint_backtrack:
        po_f = blended(po, po2, f)
        after = search.image_loss(search.space.from_params(po_f))
        if _passes(before, after, options):
            return f, (blended(ph, ph2, f) if ph2 is not None else ph), po_f, after
    return None


def blended(P, P2, fraction):
    """Parameters ``fraction`` of the way from ``P``'s values to ``P2``'s
    (the same names; ``P2``'s bounds and flags), clipped into the bounds."""
    out = P2.copy()
    for p in P2:
        out.set(p.name, P[p.name].value + fraction * (p.value - P[p.name].value), clip=True)
    return out
