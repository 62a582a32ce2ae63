"""The fit as a table: every stage, its free parameters, its terms with
their weights, its solver and budget, and what it keeps.

This is the one place to read the pipeline.  Each :class:`Use` names a
registered term (:data:`sqfit.fit.terms.TERMS`), the :class:`~sqfit.fit.options.Weights`
field that weighs it, and the conditions under which it applies
(:data:`CONDITIONS`, checked once per fit).  Adding a term is one function
in :mod:`sqfit.fit.terms` and one line here; reweighting it is one value in
:class:`~sqfit.fit.options.Weights`.  Variants switch families of terms off
(:data:`VARIANTS`).

The stages run in the order of :data:`STAGES`
(:func:`sqfit.fit.pipeline.run`):

1. ``human_orient``: the person's orientation and depth from the torso and
   head keypoints, limbs held, from four body yaws.
2. ``human_pose``: every joint, a strong pose prior; the two best
   orientations compete.
3. ``human_mask``: with the human mask's silhouette and contour coverage.
4. ``object_search``: NLopt on the fast renderer over rotation hypotheses
   (the front/back flip among them; the feature regressor,
   :mod:`sqfit.regressor`, says which yaws to try and the size and part
   states to start from), then the best few refined, the learned-free IUV
   proxy re-segmenting the mask between rounds (not in variants
   ``no_iuv`` and ``mask_only``).
   Variant ``regressor_only`` places the regressor's estimate on the mask
   instead and stops there.
5. ``upright_pose`` and ``upright_mask`` (off by default,
   ``FitOptions.upright``): for a floor-standing object whose up axis is
   ``upright_min_deg`` or more but less than ``upright_max_deg`` from the
   person's, and a person who would stand less than
   ``upright_max_person_px`` tall in the image (a far one), the person's
   two stages again, turned to the object's up axis and drawn toward it,
   in every posture; kept if the cost (the person's
   terms and the shared up axis) is lower than the person's before, and
   then the object is searched again from it.
6. ``joint``: the object with the person's root, kept only if it does not
   explain the image clearly worse than the search.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Use:
    """One term in a stage: ``term`` weighed by the Weights field ``weight``,
    applied when every condition in ``when`` holds."""

    term: str
    weight: str
    when: tuple = ()


@dataclass(frozen=True)
class Stage:
    """One stage of the pipeline.

    Attributes
    ----------
    name : str
    model : str
        "human", "object" or "joint": whose parameters it fits.
    free : tuple of str
        Parameter groups it frees (:data:`GROUPS`).
    terms : tuple of Use
    solver : str
        "least_squares" (CasADi Jacobians, scipy's trust-region solver) or
        "search" (NLopt BOBYQA on the fast renderer).
    budget : str
        The FitOptions field that bounds its evaluations.
    starts : str
        Where it starts: "body_yaws" (four body orientations),
        "best_orientations" (the two best of the previous stage),
        "previous" (the previous stage's solution), "hypotheses"
        (rotation hypotheses about the up axis) or "upright" (the person
        turned to the object's up axis, in each posture).
    keypoints : str
        Which detections the keypoint term sees ("all" or "rigid": torso
        and head) and at which scale (a Weights field).
    accept : str
        "always"; "image_not_worse": kept only if its image loss is at
        most ``joint_accept_ratio`` times the search's plus ``joint_accept_slack``,
        else the first of the ``joint_backtrack`` fractions of its step that is;
        "lower_cost": kept only if its cost is lower than that of the
        solution it would replace, on the same problem.
    when : tuple of str
        Conditions for the stage to run at all.
    """

    name: str
    model: str
    free: tuple
    terms: tuple
    solver: str = "least_squares"
    budget: str = "max_nfev"
    starts: str = "previous"
    keypoints: tuple = ("all", "keypoint_sigma_px")
    accept: str = "always"
    when: tuple = ()


#: Parameter groups a stage may free.
GROUPS = {
    "human.root": "the person's rotation and translation",
    "human.joints": "the person's joint angles",
    "human.root_near": "the person's root, bounded near its own stage's solution",
    "object.root": "the object's rotation and translation",
    "object.scale": "the object's root scale factors (leaves follow them)",
    "object.parts": "the object's leaf joint values (not in variant rigid)",
}

#: What the conditions of :class:`Use` and :class:`Stage` test.
CONDITIONS = {
    "human": "the person was fitted",
    "object_up": "the object search gave a floor-standing object's up axis (stages upright_pose, upright_mask)",
    "upright": "the person is fitted again toward a floor-standing object's up axis (FitOptions.upright)",
    "keypoints": "keypoints were given",
    "human_mask": "a human mask was given",
    "human_mask_agrees": "the human mask's area is at least human_mask_min_share of the area of the body that "
                         "the pose stage fitted to the keypoints",
    "human_contour": "the human mask has contour points away from the object",
    "object_contour": "the object mask has contour points away from the person",
    "part_labels": "part labels exist (given part masks, or the IUV proxy) and the variant uses parts",
    "hoi": "the variant uses HOI and the category has HOI statistics",
    "contact_category": "the category's statistics say the person touches the object",
    "watch_category": "the category's statistics say the person does not touch it",
    "handle_category": "the category's interaction opens a moving part by its handle (pull_handle, open_door, "
                       "squat) and a moving part has a handle point",
    "stands_on_floor": "the object stands on the person's floor (a support height, not carried)",
    "off_floor": "the object does not stand on the person's floor (it is carried, or at rest anywhere)",
    "object_keypoints": "variant obj_kp, with 2D object points given",
    "joint_stage": "FitOptions.joint_stage",
    "object_mask": "an object mask was given",
    "object_optimised": "the variant optimises the object (all but regressor_only)",
    "regression": "the fit uses the regressor and the object has moving parts",
    "moving_parts": "the object has moving parts and the variant moves them (not rigid)",
}

#: What a stage starts from.
STARTS = {
    "body_yaws": "the torso's depth, four body yaws",
    "best_orientations": "the two best orientations",
    "previous": "the previous stage",
    "upright": "the fitted person turned about the pelvis until its up axis is the searched object's, in each "
               "posture (when the two are upright_min_deg or more but less than upright_max_deg apart and the "
               "person would stand less than upright_max_person_px tall); the object is searched again when the "
               "person is kept",
    "hypotheses": "rotation hypotheses about the up axis, each at its mask-area depth (and at the nearest keypoint's "
                  "or wrist's); with the regressor, its most probable yaws at its elevation and the usual ones, "
                  "with its size and part states; an object that may lie flat, when no hand likely holds it, "
                  "also lying on each rest face; the parts of each one refined fully scanned over their range "
                  "first (part_scan_states)",
}

_HUMAN_BODY = ("human.root", "human.joints")

#: The terms of the person's pose stage and of its mask stage, which the
#: upright stages share with them (adding the object's up axis, and not
#: the hands in front).
_POSE_TERMS = (
    Use("keypoints", "keypoints"),
    Use("pose_prior", "human_pose_prior_strong"),
)
_MASK_TERMS = (
    Use("keypoints", "keypoints"),
    Use("pose_prior", "human_pose_prior"),
    Use("human_silhouette", "human_silhouette"),
    Use("human_coverage", "human_coverage", when=("human_contour",)),
)
_HANDS_FRONT = Use("hands_front", "hands_front", when=("object_mask",))
_UP_TO_OBJECT = Use("up_to_object", "shared_up", when=("object_up",))

STAGES = (
    Stage("human_orient", "human", ("human.root",), (
        Use("keypoints", "keypoints"),
    ), budget="max_nfev_orientation", starts="body_yaws", keypoints=("rigid", "keypoint_sigma_wide_px"),
        when=("keypoints",)),
    Stage("human_pose", "human", _HUMAN_BODY, (*_POSE_TERMS, _HANDS_FRONT), starts="best_orientations",
          keypoints=("all", "keypoint_sigma_wide_px"), when=("keypoints",)),
    Stage("human_mask", "human", _HUMAN_BODY, (*_MASK_TERMS, _HANDS_FRONT),
          when=("keypoints", "human_mask", "human_mask_agrees")),
    Stage("object_search", "object", ("object.root", "object.scale", "object.parts"), (
        Use("search_silhouette", "search_silhouette"),
        Use("search_coverage", "search_coverage"),
        Use("search_parts", "search_parts"),
        Use("search_edges", "search_edges", when=("moving_parts",)),
        Use("search_shading", "search_shading"),
        Use("scale_prior", "search_scale_prior"),
        Use("part_prior", "search_part_prior", when=("regression",)),
        Use("handle", "search_handle", when=("keypoints", "hoi", "handle_category")),
        Use("front", "search_front", when=("human", "hoi")),
        Use("floor", "search_floor", when=("human", "stands_on_floor")),
        Use("above_floor", "search_above_floor", when=("human", "off_floor")),
        Use("contact", "search_contact", when=("human", "hoi", "contact_category")),
        Use("reach", "search_contact", when=("human", "hoi", "contact_category")),
        Use("near", "search_contact", when=("human", "hoi", "watch_category")),
    ), solver="search", budget="search_evals", starts="hypotheses", when=("object_mask",)),
    Stage("upright_pose", "human", _HUMAN_BODY, (*_POSE_TERMS, _UP_TO_OBJECT), starts="upright",
          keypoints=("all", "keypoint_sigma_wide_px"),
        when=("keypoints", "human", "object_mask", "stands_on_floor", "object_optimised", "upright")),
    Stage("upright_mask", "human", _HUMAN_BODY, (*_MASK_TERMS, _UP_TO_OBJECT), accept="lower_cost",
          when=("keypoints", "human_mask", "human_mask_agrees", "upright")),
    Stage("joint", "joint", ("object.root", "object.scale", "object.parts", "human.root_near"), (
        Use("object_silhouette", "object_silhouette"),
        Use("object_coverage", "object_coverage", when=("object_contour",)),
        Use("parts", "parts", when=("part_labels",)),
        Use("scale_prior", "scale_prior"),
        Use("part_prior", "part_prior", when=("regression",)),
        Use("object_level", "level_camera", when=("stands_on_floor",)),
        Use("human_level", "level_camera", when=("human",)),
        Use("shared_up", "shared_up", when=("human", "stands_on_floor")),
        Use("floor", "floor", when=("human", "stands_on_floor")),
        Use("above_floor", "above_floor", when=("human", "off_floor")),
        Use("keypoints", "keypoints", when=("human", "keypoints")),
        Use("hoi", "hoi", when=("human", "hoi")),
        Use("contact", "contact", when=("human", "hoi", "contact_category")),
        Use("handle", "handle", when=("keypoints", "hoi", "handle_category")),
        Use("reach", "reach", when=("human", "hoi", "contact_category")),
        Use("near", "reach", when=("human", "hoi", "watch_category")),
        Use("interpenetration", "interpenetration", when=("human",)),
        Use("object_keypoints", "object_keypoints", when=("object_keypoints",)),
    ), accept="image_not_worse", when=("object_mask", "joint_stage", "object_optimised")),
)


#: The object search's weights that come from the person, not the image:
#: where a touched or watched object should be.  When no solution explains
#: the object mask, the search runs again with these at 0
#: (``FitOptions.image_fallback``; :func:`sqfit.fit.pipeline.run`).
PERSON_PRIORS = ("search_front", "search_contact", "search_handle")

#: The object search's weights of terms that place the object from the
#: fitted person's position: the person's priors and the floor under its
#: feet.  They are scaled by :func:`sqfit.fit.scene.person_prior_weight`:
#: a person small in the image has a depth known only roughly, and so has
#: what it says of the object's (``FitOptions.person_prior_px``).
PERSON_PLACED = (*PERSON_PRIORS, "search_floor")


@dataclass(frozen=True)
class Variant:
    """Switches of a variant: part evidence (given part masks), the IUV
    proxy (on by default; off in variants ``no_iuv`` and ``mask_only``;
    docs/fitting.md says why it is on), the HOI family (front, contact,
    reach, near, hoi), rigid parts held at their common state, 2D object keypoints, the regressor's hypotheses,
    and whether the object is optimised at all (regressor_only: the
    regressor's estimate, placed on the mask, is the answer)."""

    parts: bool = True
    iuv: bool = True
    hoi: bool = True
    rigid: bool = False
    object_keypoints: bool = False
    regressor: bool = True
    optimise_object: bool = True


#: The paper's table and ablations.
VARIANTS = {
    "full": Variant(),
    "mask_only": Variant(parts=False, iuv=False, hoi=False),
    "rigid": Variant(rigid=True),
    "no_iuv": Variant(iuv=False),
    "no_hoi": Variant(hoi=False),
    "obj_kp": Variant(object_keypoints=True),
    "oracle_parts": Variant(),
    "regressor_only": Variant(optimise_object=False),
    "no_regressor": Variant(regressor=False),
}


def stage(name) -> Stage:
    """The stage ``name`` of :data:`STAGES`."""
    for s in STAGES:
        if s.name == name:
            return s
    raise KeyError(f"no stage {name!r}; stages: {[s.name for s in STAGES]}")


def active_terms(stage, holds, weights):
    """The uses of ``stage`` whose conditions all hold (``holds(name) ->
    bool``) and whose weight is positive, in the table's order."""
    return tuple(u for u in stage.terms if getattr(weights, u.weight) > 0 and all(holds(c) for c in u.when))


def describe(weights=None, options=None) -> str:
    """The stage table as markdown: one row per stage, its terms with their
    default weights and conditions (docs/fitting.md holds this text)."""
    from .options import FitOptions

    options = options or FitOptions()
    weights = weights or options.weights
    rows = ["| stage (runs when) | frees | starts from | terms (weight field = default; conditions) | solver, budget "
            "| keeps |", "|---|---|---|---|---|---|"]
    for s in STAGES:
        terms = "<br>".join(f"`{u.term}` ({u.weight} = {getattr(weights, u.weight):g}"
                            + (f"; {', '.join(u.when)}" if u.when else "") + ")" for u in s.terms)
        budget = f"{s.solver}, {s.budget} = {getattr(options, s.budget)}"
        keeps = {"always": "its solution", "image_not_worse": "its solution if the image is not explained worse, "
                 "else the longest part of its step that does not explain it worse",
                 "lower_cost": "the person, if its cost is lower than the person's before (same problem)"}[s.accept]
        rows.append(f"| `{s.name}`{' (' + ', '.join(s.when) + ')' if s.when else ''} | {', '.join(s.free)} "
                    f"| {STARTS[s.starts]} | {terms} | {budget} | {keeps} |")
    return "\n".join(rows) + "\n"
