"""Runs the stage table (:mod:`sqfit.fit.recipes`) on one image: the only
place that decides which stages run and what is kept."""

from __future__ import annotations

import numpy as np

from . import recipes
from .evidence import conditions
from .failures import Diverged
from .human import fit_human
from .joint import accept_joint, backtrack_joint, fit_joint
from .object import fit_object


def run(obs, options, category, id=None):
    """Run the stage table on checked observations; returns a FitResult.

    A named failure (:class:`Diverged`: a root outside the plausible depth
    range) is a result with ``success=False`` and the reason; anything else
    is a programming error and raises.
    """
    from ..templates.template import load_template
    from .result import FitResult

    h, t = load_template("human"), load_template(category)
    result = FitResult(category=category, variant=options.variant, id=id, image=obs.image, camera=obs.camera,
                       observations=obs, options=options)
    ph = po = ph_human = None
    candidates, proxy = [], False  # (name, object solution), preferred first: the joint stage's, then the search's
    try:
        if "human" in obs.masks or obs.keypoints is not None:
            ph, info, tv = fit_human(h, obs, options)
            result.stages["human"] = info
            result.terms.update({f"human/{k}": v for k, v in tv.items()})
        if _runs("object_search", obs, options, t, ph) and not _fails_on_a_tiny_object_mask(result, obs, options):
            ph_human = ph
            ph, po, candidates, proxy = _object_and_joint(h, ph, t, obs, options, result)
    except Diverged as exc:
        result.success, result.message = False, f"Diverged: {exc}"
    result.human = h.pose(ph) if ph is not None else None
    result.object = t.pose(po) if po is not None else None
    if result.success and candidates and options.flags.optimise_object:
        stands = _mask_guard(result, t, candidates, obs, options)
        if not stands and proxy:
            stands, ph_kept = _without_proxy(result, h, ph_human, t, obs, options)
            ph = ph_kept if stands else ph
        if not stands and options.image_fallback and ph is not None:
            _image_only_search(result, t, obs, options, ph)
    return _checked(result)


def _runs(name, obs, options, t, ph):
    """Whether stage ``name``'s conditions (its ``when``) hold."""
    return all(conditions(obs, options, t, ph is not None)(c) for c in recipes.stage(name).when)


def _object_and_joint(h, ph, t, obs, options, result):
    """Stages object_search and joint from the human stage's ``ph``; fills
    ``result``'s stages and terms.  Returns ``(ph, po, candidates,
    proxy)``: the kept human and object, the mask guard's candidates
    (``(name, solution)`` pairs, preferred first: the joint stage's, the
    search's and, when the upright stages kept a new person, the search's
    before them) and whether the IUV proxy's labels took part."""
    po, info, search = fit_object(t, obs, options, ph)
    candidates = [("the search's solution", po)]
    upright = _upright(h, ph, t, po, obs, options, result)
    if upright is not None:  # the object is searched again from the person kept
        ph, first = upright, po
        po, info, search = fit_object(t, obs, options, ph)
        candidates = [("the search's solution", po), ("the search's solution before the upright stages", first)]
    result.stages["object"] = info
    if search.contact is not None:
        result.stages["object"]["contact"] = search.contact
    result.terms["object/search_loss"] = info["loss"]
    if _runs("joint", obs, options, t, ph):
        ph, po = _joint(h, ph, t, po, obs, options, search, result)
        candidates = [("the joint stage's object", po)] + [c for c in candidates if c[1] is not po]
    return ph, po, candidates, bool(info.get("iuv_proxy"))


def _upright(h, ph, t, po, obs, options, result):
    """Stages upright_pose and upright_mask, when their conditions hold and
    :func:`upright_applies` to the angle between the person's and the
    searched object's up axes and the person's upright height in the image
    (:func:`~sqfit.fit.scene.person_height_px`):
    :func:`~sqfit.fit.human.upright_human`.  A small person's tilt toward
    the camera is weakly seen: nearer and tilted, the body's image barely
    changes.  Records ``result.stages["upright"]`` (the angle, the person's
    height ``person_px``, and when the stages ran, the postures, costs and
    whether the new person was kept); returns the person kept, or None when
    the person stays as it was."""
    from .context import root_matrix
    from .human import upright_human
    from .scene import person_height_px

    if not _runs("upright_pose", obs, options, t, ph):
        return None
    up_h, up_o = root_matrix(ph.values())[:, 1], root_matrix(po.values())[:, 1]
    record = result.stages["upright"] = {"angle": float(np.degrees(np.arccos(np.clip(up_h @ up_o, -1.0, 1.0)))),
                                         "person_px": person_height_px(ph, obs.camera, obs.scale)}
    if not upright_applies(record["angle"], record["person_px"], options):
        return None
    human = result.stages["human"]
    Q, info, tv = upright_human(h, obs, options, ph, human.get("posture", "standing"), up_o)
    record.update(info)
    if not info["kept"]:
        return None
    human["posture"] = info["posture"]
    result.terms.update({f"human/{k}": v for k, v in tv.items()})
    return Q


def upright_applies(angle_deg, person_px, options):
    """Whether the upright stages run for a person whose up axis is
    ``angle_deg`` degrees from the searched object's and who would stand
    ``person_px`` pixels tall upright (at 256 px): the angle is
    ``upright_min_deg`` or more but less than ``upright_max_deg``, and the
    person is shorter than ``upright_max_person_px`` (0: any height).
    Farther apart than ``upright_max_deg``, the object's up axis is more
    likely wrong than the person's."""
    if not options.upright_min_deg <= angle_deg < options.upright_max_deg:
        return False
    return not 0 < options.upright_max_person_px <= person_px


def _fails_on_a_tiny_object_mask(result, obs, options):
    """An object mask of fewer than ``object_min_pixels`` (at 256 px) pixels
    says where the object is but not how large or how far: the fit fails
    with that reason (the person is still fitted).  Returns whether it did."""
    n, least = int(obs.masks["object"].sum()), options.object_min_pixels * obs.scale ** 2
    if n >= least:
        return False
    result.success = False
    result.message = (f"the object mask has {n} pixel{'' if n == 1 else 's'}, fewer than object_min_pixels "
                      f"{options.object_min_pixels:g} (at 256 px): too few to place the object")
    return True


def object_mask_iou(obj, obs, margin_px=0.0, tolerance_px=0.0):
    """How much of the object mask the fitted object explains: the IoU of
    its silhouette (fast renderer) with the mask, where silhouette pixels on
    the observed human mask, grown by ``margin_px``, do not count against it
    (the person may hide them).  Unlike ``sqfit eval``'s object_mask_iou,
    the fitted person is not drawn: an error of the person's fit does not
    fail the object's.

    With ``tolerance_px`` > 0 the boundary may be off by that many pixels: a
    mask pixel that near the silhouette counts as covered, and a silhouette
    pixel that near the mask does not spill.  This is the IoU of ``|covered|
    / (|mask| + |spill|)``, the plain IoU at 0; a thin object a few pixels
    wide, whose mask a detector grows or shrinks by a pixel, keeps its
    score, while an object off its mask still scores near 0."""
    from ..render.fast import render_masks
    from ..render.scene import INSTANCE_IDS
    from ..evaluation.metrics import primitives

    seen = render_masks([(INSTANCE_IDS["object"], primitives(obj.records()))], obs.camera)["object"]
    mask = obs.masks["object"]
    spill = seen & ~grown(mask, tolerance_px)
    if "human" in obs.masks:
        spill &= ~grown(obs.masks["human"], margin_px)
    covered = mask & grown(seen, tolerance_px)
    return float(np.count_nonzero(covered) / max(np.count_nonzero(mask) + np.count_nonzero(spill), 1))


def grown(mask, px):
    """``mask`` dilated by ``px`` pixels (a square of side ``2 px + 1``)."""
    import cv2

    k = int(round(px))
    if k <= 0:
        return mask
    return cv2.dilate(mask.astype(np.uint8), np.ones((2 * k + 1, 2 * k + 1), np.uint8)) > 0


def _mask_guard(result, template, candidates, obs, options):
    """The object must explain its own mask: with a mask of at least
    ``object_iou_min_pixels``, the first of the ``(name, solution)``
    candidates (the joint stage's solution, then the search's) whose IoU
    reaches ``object_iou_min`` is kept; if none does, the fit fails with
    that reason.  Returns whether the result stands."""
    if int(obs.masks["object"].sum()) < options.object_iou_min_pixels:
        return True
    ious = []
    for name, P in candidates:
        model = result.object if P is candidates[0][1] else template.pose(P)
        ious.append(_guard_iou(model, obs, options))
        if ious[-1] >= options.object_iou_min:
            result.object = model
            result.stages["object"]["mask_iou"] = ious[-1]
            if len(ious) > 1:
                result.stages["object"]["mask_guard"] = f"{candidates[0][0]} had mask IoU {ious[0]:.2f}; {name} kept"
            return True
    result.stages["object"]["mask_iou"] = max(ious)
    result.success = False
    result.message = (f"object mask IoU {max(ious):.3f} < object_iou_min {options.object_iou_min:g}: "
                      f"no pose found explains the object mask")
    return False


def _guard_iou(model, obs, options):
    """The mask guard's IoU of a posed object (the human mask grown by
    ``object_iou_margin_px`` may hide it; the boundary may be off by
    ``object_iou_tolerance_px``)."""
    return object_mask_iou(model, obs, options.object_iou_margin_px * obs.scale,
                           options.object_iou_tolerance_px * obs.scale)


def _without_proxy(result, h, ph_human, t, obs, options):
    """When no solution of a fit with the IUV proxy explains the object
    mask, the proxy's segmentation may have led the search and the joint
    stage astray: both run again from the human stage's ``ph_human``
    without it (``proxy_rounds`` 0, as in variant full), and their result is
    kept, the fit a success again, if it passes the mask guard.  The
    discarded attempt stays in ``result.stages`` (``"with_proxy"`` or
    ``"without_proxy"``: its IoU and seconds).  Returns ``(stands, ph)``:
    whether it did, and the human kept."""
    before = (dict(result.stages), dict(result.terms), result.human, result.object, result.message)
    first, second = _attempt(result.stages), None
    try:
        ph, po, candidates, _ = _object_and_joint(h, ph_human, t, obs, options.with_overrides(proxy_rounds=0), result)
        result.human, result.object = (h.pose(ph) if ph is not None else None), t.pose(po)
        stands = _mask_guard(result, t, candidates, obs, options)
    except Diverged as exc:
        stands, second = False, {"mask_iou": None, "message": f"Diverged: {exc}"}
    if stands:
        result.success, result.message = True, ""
        result.stages["object"]["mask_guard"] = (f"no solution of the fit with the IUV proxy explained the object "
                                                 f"mask (IoU {first['mask_iou']:.2f}); the fit without it kept")
        result.stages["with_proxy"] = first
        return True, ph
    second = second or _attempt(result.stages)
    result.stages, result.terms, result.human, result.object, result.message = before
    result.stages["without_proxy"] = second
    return False, None


def _attempt(stages):
    """The mask IoU, seconds and message of an attempt at the object stages."""
    obj = stages["object"]
    return {"mask_iou": obj.get("mask_iou"), "message": obj.get("message", ""),
            "seconds": obj.get("seconds", 0.0) + stages.get("joint", {}).get("seconds", 0.0)}


def _image_only_search(result, template, obs, options, ph):
    """When no candidate explains the object mask, the priors from the
    person (:data:`~sqfit.fit.recipes.PERSON_PRIORS`: where a touched or
    watched object should be) have won over the image: the object search
    runs again without them, and its solution is kept, the fit a success
    again, if it explains the mask; the joint stage is not run again."""
    iou_before = result.stages["object"]["mask_iou"]
    po, info, _ = fit_object(template, obs, options.with_overrides(**{w: 0.0 for w in recipes.PERSON_PRIORS}), ph)
    model = template.pose(po)
    iou = _guard_iou(model, obs, options)
    result.stages["object"]["image_only"] = {"seconds": info["seconds"], "evaluations": info["evaluations"],
                                             "mask_iou": iou}
    if iou < options.object_iou_min:
        return
    result.object, result.success, result.message = model, True, ""
    result.stages["object"]["mask_iou"] = iou
    result.stages["object"]["mask_guard"] = (f"no solution explained the object mask (IoU {iou_before:.2f}); the "
                                             f"search without the person's priors kept")


def _joint(h, ph, t, po, obs, options, search, result):
    ph2, po2, info, tv = fit_joint(h, ph, t, po, obs, options, search)
    info["accepted"], info["image_loss_before"], info["image_loss_after"] = accept_joint(search, po, po2, options)
    result.stages["joint"] = info
    result.terms.update({f"joint/{k}": v for k, v in tv.items()})
    if info["accepted"]:
        return (ph2 if ph2 is not None else ph), po2
    part = backtrack_joint(search, ph, po, ph2, po2, info["image_loss_before"], options)
    if part is None:
        return ph, po
    info["backtrack"], ph, po, info["image_loss_kept"] = part
    return ph, po


def _checked(result):
    """A result with non-finite terms or poses is a failed fit."""
    bad = [k for k, v in result.terms.items() if not np.isfinite(v)]
    if bad:
        result.success, result.message = False, f"non-finite terms {bad}"
    for m in (result.human, result.object):
        if m is not None and not all(np.all(np.isfinite(p.translation)) for p in m.primitives.values()):
            result.success, result.message = False, "non-finite pose"
            result.human = result.object = None
    if result.success:
        failed = [k for k, s in result.stages.items() if not s.get("success", True)]
        if failed:
            result.message = f"stages did not converge: {failed}"
    return result
