"""Runs the stage table (:mod:`sqfit.fit.recipes`) on one image: the only
place that decides which stages run and what is kept."""

from __future__ import annotations

import numpy as np

from . import recipes
from .evidence import conditions
from .failures import Diverged
from .human import fit_human
from .joint import accept_joint, fit_joint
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
    ph = po = None
    runs = lambda name, human: all(conditions(obs, options, t, human)(c) for c in recipes.stage(name).when)  # noqa: E731
    try:
        if "human" in obs.masks or obs.keypoints is not None:
            ph, info, tv = fit_human(h, obs, options)
            result.stages["human"] = info
            result.terms.update({f"human/{k}": v for k, v in tv.items()})
        if runs("object_search", ph is not None):
            po, info, search = fit_object(t, obs, options, ph)
            result.stages["object"] = info
            result.terms["object/search_loss"] = info["loss"]
            if runs("joint", ph is not None):
                ph, po = _joint(h, ph, t, po, obs, options, search, result)
    except Diverged as exc:
        result.success, result.message = False, f"Diverged: {exc}"
    result.human = h.pose(ph) if ph is not None else None
    result.object = t.pose(po) if po is not None else None
    return _checked(result)


def _joint(h, ph, t, po, obs, options, search, result):
    ph2, po2, info, tv = fit_joint(h, ph, t, po, obs, options, search)
    info["accepted"], info["image_loss_before"], info["image_loss_after"] = accept_joint(search, po, po2, options)
    result.stages["joint"] = info
    result.terms.update({f"joint/{k}": v for k, v in tv.items()})
    if info["accepted"]:
        return (ph2 if ph2 is not None else ph), po2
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
