"""Every weight, bound and tolerance of a fit, in one documented place.

The stage table (:mod:`sqfit.fit.recipes`) names which weight each term of
each stage takes; the values are here.  A weight multiplies a term's sum of
squared residuals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from ..templates.postures import posture
from .recipes import VARIANTS


@dataclass(frozen=True)
class Weights:
    """Weights of the terms, by stage (see the table in docs/fitting.md)."""

    # the human's stages (and the joint stage's keypoints)
    keypoints: float = 1.0  # 2D keypoints, Geman-McClure, per pixel at 256 px
    keypoint_sigma_px: float = 8.0  # Geman-McClure scale at 256 px (scales with the image) ...
    keypoint_sigma_wide_px: float = 32.0  # ... the same in the orientation and pose stages (wide basin) ...
    keypoint_torso_px: float = 33.0  # ... for a torso (shoulders to hips) this long at 256 px or more; in
    # proportion for a shorter one (a person under about 115 px tall) ...  (0: never scaled)
    keypoint_sigma_min_px: float = 2.0  # ... and not below this (at 256 px)
    human_pose_prior_strong: float = 8.0  # pose stage: joint angles toward the posture's, per radian
    human_pose_prior: float = 2.0  # mask stage: the same, weaker
    human_silhouette: float = 0.0125  # human samples outside human | object masks, per pixel at 256 px (weak: a
    # mask's boundary error moves all its points together and would outvote the keypoints on the person's depth)
    silhouette_sigma_px: float = 8.0  # Geman-McClure scale of the human's silhouette distances at 256 px
    human_coverage: float = 0.05  # human mask contour points away from the model, per pixel at 256 px (as weak)
    hands_front: float = 4.0  # pose and mask stages: a touching hand in front of the shoulders, per hand's contact p
    # the object search (fractions of the object mask's area, metres for the priors)
    search_silhouette: float = 1.0  # model pixels outside the object mask that the human does not hide
    search_coverage: float = 1.0  # object mask pixels the model misses
    search_parts: float = 1.0  # labelled pixels explained by another part (part masks or the IUV proxy)
    search_scale_prior: float = 4.0  # (log scale)^2 toward the template's size
    search_front: float = 0.2  # the object's front against the category's direction from the person
    search_floor: float = 2.0  # floor-standing objects: root height above the person's floor, metres^2
    search_above_floor: float = 2.0  # other objects: their depth below the person's floor, metres^2 (RMS)
    search_contact: float = 0.5  # contact categories: contact and reach; watched ones: near
    search_edges: float = 0.3  # rendered part seams against the image's lines inside the object mask, both ways
    search_shading: float = 0.0  # the image's colours in the mask left unexplained by the pose's box faces
    # (off: more flips on one of the two development seeds; docs/fitting.md)
    search_part_prior: float = 0.1  # leaves toward the regressor's states, per (regressor spread)^2
    search_handle: float = 0.0  # handle categories: a detected wrist on a moving part's projected handle (off:
    # on the development scenes it did not improve part states; docs/development/past-results.md)
    # the joint stage
    object_silhouette: float = 0.05  # object samples outside object | human masks, per pixel at 256 px
    object_coverage: float = 0.05  # object mask contour points away from the model, per pixel at 256 px
    parts: float = 0.05  # part samples outside their labelled region, per pixel at 256 px
    object_keypoints: float = 1.0  # variant obj_kp only: object part centres to 2D points
    scale_prior: float = 40.0  # (log scale)^2 toward the template's size
    part_prior: float = 2.0  # leaves toward the regressor's states, per (regressor spread)^2
    hoi: float = 2.0  # 1 - cos between keypoint->part-centre vectors and the expected ones
    interpenetration: float = 50.0  # depth of human samples inside the object and back, metres
    contact: float = 45.0  # contact categories: a wrist on the object (normalised Geman-McClure)^2
    handle: float = 0.0  # the same in the joint stage (off, as search_handle; 2 was tried)
    reach: float = 50.0  # contact categories: reach; watched ones: near, per (0.2 m beyond the radius)^2
    floor: float = 20.0  # floor-standing objects: root height above the person's floor (moves with the root)
    above_floor: float = 20.0  # other objects: their depth below the person's floor (moves with the root)
    level_camera: float = 300.0  # a level camera: image-x component of the up axes
    shared_up: float = 300.0  # floor-standing objects: the person's and the object's up axes agree

    def __post_init__(self):
        if not self.keypoint_torso_px >= 0:
            raise ValueError(f"keypoint_torso_px must be 0 (off) or a length in pixels, got {self.keypoint_torso_px!r}")
        if not self.keypoint_sigma_min_px > 0:
            raise ValueError(f"keypoint_sigma_min_px must be a positive scale in pixels, got {self.keypoint_sigma_min_px!r}")


@dataclass(frozen=True)
class FitOptions:
    """Settings of :func:`sqfit.fit`: the variant, the weights, the solvers'
    budgets, the bounds and the terms' scales.

    ``variant`` switches terms on or off as the paper's table and ablations
    do (:data:`sqfit.fit.recipes.VARIANTS`).  Each field is documented by
    the comment beside it; :meth:`with_overrides` replaces options and
    weights by name, as ``sqfit.fit(..., name=value)`` and ``sqfit batch
    --option NAME=VALUE`` do.

    Examples
    --------
    >>> o = FitOptions().with_overrides(variant="rigid", hoi=0.5, max_nfev=20)
    >>> o.flags.rigid, o.weights.hoi, o.max_nfev
    (True, 0.5, 20)
    >>> FitOptions(variant="best")
    Traceback (most recent call last):
    ...
    ValueError: variant must be one of full, mask_only, rigid, no_iuv, no_hoi, obj_kp, oracle_parts, regressor_only, no_regressor, got 'best'
    """

    variant: str = "full"
    weights: Weights = field(default_factory=Weights)
    # budgets
    max_nfev_orientation: int = 30  # residual evaluations of the human's orientation stage, per start
    max_nfev: int = 40  # residual evaluations per CasADi least-squares solve (scipy's max_nfev)
    yaw_hypotheses: int = 24  # object rotation hypotheses about the up axis
    elevation_hypotheses: tuple = (5.0, 25.0)  # camera elevations tried, degrees ...
    person_elevation: bool = False  # ... and the camera's elevation over the fitted person's floor, when
    person_elevation_gap: float = 10.0  # ... it is more than this many degrees from every other one tried
    rest_yaws: int = 8  # yaws tried per rest face and elevation, for an object that may lie flat (rest_faces)
    rest_contact: float = 0.5  # ... when no hand's contact probability is above this
    keep_hypotheses: int = 4  # refined fully
    coarse_hypotheses: int = 16  # the best starts, whose translation and size are fitted ...
    search_coarse_evals: int = 20  # ... with this many NLopt evaluations each
    search_evals: int = 150  # NLopt evaluations per kept hypothesis
    part_scan_states: int = 5  # before that, each moving part tried at this many states over its range (0: not)
    proxy_rounds: int = 2  # IUV proxy re-segmentations during the object stage (not in variants no_iuv, mask_only)
    human_flip: bool = True  # try the 180-degree flipped body orientation too
    regressor: bool = True  # start the object search from the feature regressor (variant no_regressor: off)
    regressor_model: str = ""  # a model file of sqfit train-regressor ("" = the shipped model)
    regressor_mass: float = 0.9  # the search tries the regressor's most probable yaws until they hold this mass ...
    unseen_hinge_ratio: float = 0.0  # a revolute leaf whose root is narrower across its axis than this times
    # the leaf (the door's post at 0.5) stays at its common state: no image shows its hinge (templates.unseen_hinges;
    # 0: off, the default: at 0.5 the doors of the report seed 6543 were placed worse; docs/fitting.md)
    part_prior_min_spread: float = 0.05  # floor of the regressor's part-state spread (fraction of the range)
    regressor_min_yaws: int = 4  # ... and at least this many
    person_prior_px: float = 150.0  # the search's priors from the person (recipes.PERSON_PLACED) weigh
    # (person's height in the image / this)^2, at most 1; px at 256 px, 0: always 1 (scene.person_prior_weight)
    joint_stage: bool = True  # refine human and object together after the object search
    upright: bool = False  # stages upright_pose, upright_mask: the person again toward a floor-standing object's up axis ...
    upright_min_deg: float = 10.0  # ... when the two up axes are this many degrees apart or more ...
    upright_max_deg: float = 60.0  # ... and less than this many (farther apart, the object's up is not trusted) ...
    upright_max_person_px: float = 100.0  # ... for a person shorter than this upright (px at 256 px; 0: any height)
    # the search's initial steps per parameter group: rotation vector, image-plane
    # translation, depth (metres), log scale, joint values (radians or metres)
    search_steps_coarse: tuple = (("rotation", 0.1), ("translation", 0.05), ("depth", 0.2), ("log_scale", 0.1),
                                  ("joints", 0.2))
    search_steps: tuple = (("rotation", 0.15), ("translation", 0.03), ("depth", 0.1), ("log_scale", 0.1),
                           ("joints", 0.3))
    search_xtol_rel: float = 1e-4  # NLopt's relative parameter tolerance
    turn_check: bool = False  # the search's best meets its twin turned half about the up axis, judged by the
    turn_margin: float = 0.1  # ... dark lines inside the mask: kept if its seams explain them better by this ...
    turn_tolerance: float = 0.05  # ... and its search loss is at most this above the best's
    search_max_px: int = 256  # the search sees the image at most this large (its terms are area fractions)
    # bounds
    depth_range: tuple = (0.3, 50.0)  # metres: the search's depth bounds; a root outside them has diverged
    joint_root_depth_fraction: float = 0.1  # joint stage: the human root within this fraction of its depth ...
    joint_root_slack_m: float = 0.05  # ... plus this, of its own stage's translation
    joint_root_rad: float = 0.35  # ... and within this of its rotation vector
    joint_accept_ratio: float = 1.1  # the joint stage is kept if its image loss is at most ratio * before + slack
    joint_accept_slack: float = 0.02
    joint_backtrack: tuple = (0.5, 0.25)  # a refused joint stage's step taken this part of the way, the first that passes
    human_mask_min_share: float = 0.3  # the human mask stage runs when the mask has this share of the body's area
    object_min_pixels: int = 20  # an object mask smaller than this (at 256 px) fails the fit: too few to place it
    object_iou_min: float = 0.5  # an accepted object covers its mask with at least this IoU ...
    object_iou_min_pixels: int = 200  # ... when the mask has at least this many pixels (else the fit fails)
    image_fallback: bool = True  # ... after the search once more without the person's priors (recipes.PERSON_PRIORS)
    object_iou_margin_px: float = 3.0  # the human mask, grown by this at 256 px, may hide the object's silhouette
    object_iou_tolerance_px: float = 2.0  # the guard's IoU forgives boundaries off by this (px at 256 px)
    # the terms' scales
    scale_aspect_share: float = 1.0  # scale_prior: the weight of the proportions against the overall size's
    pose_prior_std_rad: float = 1.0  # the pose prior's spread
    postures: tuple = ("standing", "sitting_chair", "sitting_floor", "kneeling", "squatting", "bending",
                       "reaching_up")  # the pose prior's means (sqfit/templates/data/postures.json), each tried
    posture_screen_nfev: int = 6  # the pose stage tries every posture this long, then finishes the best two
    posture_margin: float = 0.1  # another posture than the first (standing) must have a cost lower by this fraction
    contact_gating: bool = True  # the contact probabilities weight contact, reach, HOI and front per hand
    reach_hands: str = "nearer"  # reach of the nearer wrist at either hand's probability ("each": per hand)
    contact_gap: float = 0.08  # wrist-to-object-mask gap (of the person's height) at contact probability 0.5
    contact_gap_scale: float = 0.02  # the gap's logistic scale (a hand is about a tenth of the height)
    contact_forearm: float = 0.146  # a missing wrist's elbow gap less this (of the height; 0: no elbows)
    hands_front_m: float = 0.1  # hands_front: a touching wrist this far in front of the shoulders' plane ...
    hands_front_scale_m: float = 0.05  # ... per this much short of it
    contact_sigma_m: float = 0.3  # Geman-McClure scale of the contact term
    floor_margin_m: float = 0.1  # above_floor: an object may dip this far below the person's floor for free
    contact_mirrored_arms: bool = True  # contact and reach: each wrist also where its arm mirrored in depth puts it
    contact_depth_share: float = 0.07  # a wrist's depth error, of its depth: contact's scale and reach widen by it
    handle_sigma: float = 0.05  # Geman-McClure scale of the handle term (of the person's height in the image)
    contact_tau_m: float = 0.03  # soft-minimum scale of the distances to the object's surface (contact, reach, near)
    coverage_tau_px: float = 1.0  # soft-minimum scale of the coverage terms' distances
    contour_margin_px: int = 3  # contour points this near the other model's mask are left out (maybe occluded)
    edge_cap_px: float = 8.0  # the edge term's distances are capped at this, at 256 px
    edge_margin_px: int = 3  # the edge term looks this far inside the object mask and away from the human's
    edge_detector: str = "dark_lines"  # the edge term's image lines: "dark_lines" (thin dark gaps) or "canny"
    edge_thresholds: tuple = (20, 50)  # Canny's low and high thresholds for the edge term (each colour channel)
    line_kernel_px: int = 5  # dark lines: the closing's disc, pixels at 256 px (odd) ...
    line_contrast: float = 0.15  # ... and how much darker than the closing a line pixel is (of its brightness)
    shading_step: int = 2  # the shading term renders faces on a grid this many pixels coarser (at 256 px)
    shading_margin_px: int = 2  # ... and leaves out object pixels this near the human mask (at 256 px)
    proxy_erode_px: int = 3  # the IUV proxy's seeds: each part's expected region eroded by this
    # the leaves are held at their common states when the IUV proxy keeps less than this share of the
    # search's best part layout: the image's edges do not support the hypothesis' parts (0: off, the default)
    part_evidence_min: float = 0.0
    reach_m: float = 0.25  # the reach term is zero within this distance of a wrist ...
    reach_scale_m: float = 0.2  # ... and grows by one per this many metres beyond
    near_factor: float = 2.0  # near: within this many times the category's median wrist distance
    contour_points_human: int = 16  # contour points of the coverage terms
    contour_points_object: int = 32

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}")
        if self.edge_detector not in ("canny", "dark_lines"):
            raise ValueError(f"edge_detector must be 'canny' or 'dark_lines', got {self.edge_detector!r}")
        if self.reach_hands not in ("nearer", "each"):
            raise ValueError(f"reach_hands must be 'nearer' or 'each', got {self.reach_hands!r}")
        if not self.part_evidence_min >= 0:
            raise ValueError(f"part_evidence_min must be 0 (off) or a share above it, got {self.part_evidence_min!r}")
        if not self.upright_max_person_px >= 0.0:
            raise ValueError(f"upright_max_person_px must be 0 (any height) or a height in pixels, "
                             f"got {self.upright_max_person_px!r}")
        if not 0.0 <= self.upright_min_deg <= 180.0:
            raise ValueError(f"upright_min_deg must be an angle from 0 to 180 degrees, got {self.upright_min_deg!r}")
        if not 0.0 <= self.upright_max_deg <= 180.0:
            raise ValueError(f"upright_max_deg must be an angle from 0 to 180 degrees, got {self.upright_max_deg!r}")
        if not self.person_prior_px >= 0:
            raise ValueError(f"person_prior_px must be 0 (off) or a height in pixels, got {self.person_prior_px!r}")
        if self.part_scan_states == 1 or self.part_scan_states < 0:
            raise ValueError(f"part_scan_states must be 0 (off) or 2 states or more, got {self.part_scan_states!r}")
        if not self.scale_aspect_share >= 0.0:
            raise ValueError(f"scale_aspect_share must be 0 or more (1: every axis alike), got {self.scale_aspect_share!r}")
        if not self.postures:
            raise ValueError("postures must name at least one posture")
        if not all(isinstance(f, (int, float)) and 0.0 < f < 1.0 for f in self.joint_backtrack):
            raise ValueError(f"joint_backtrack must be fractions between 0 and 1 (or empty), got {self.joint_backtrack!r}")
        for name in self.postures:
            posture(name)

    @property
    def uses_regressor(self) -> bool:
        """Whether the fit needs the regressor: to start the object search
        (``regressor``, unless variant no_regressor), or as the answer
        (variant regressor_only)."""
        return (self.regressor and self.flags.regressor) or not self.flags.optimise_object

    @property
    def flags(self):
        """The variant's switches (:class:`sqfit.fit.recipes.Variant`)."""
        return VARIANTS[self.variant]

    def with_overrides(self, **kw) -> "FitOptions":
        """A copy with options or weights replaced; each value is checked
        against the field's type (a list becomes a tuple), and unknown names
        or values of the wrong type raise ValueError naming the option."""
        wnames = {f.name for f in fields(Weights)}
        onames = {f.name for f in fields(FitOptions)}
        w = {k: coerced(k, v, getattr(self.weights, k)) for k, v in kw.items() if k in wnames}
        o = {k: (v if k in ("variant", "weights") else coerced(k, v, getattr(self, k)))
             for k, v in kw.items() if k in onames}
        bad = set(kw) - wnames - onames
        if bad:
            raise ValueError(f"unknown fit options {sorted(bad)}; options: {sorted(onames)}, weights: {sorted(wnames)}")
        out = replace(self, **o)
        return replace(out, weights=replace(out.weights, **w)) if w else out


def coerced(name, value, default):
    """``value`` as the type of the field's ``default`` (ValueError naming
    ``name`` otherwise)."""
    kind = type(default)
    try:
        if kind is bool:
            if not isinstance(value, bool):
                raise TypeError
            return value
        if kind is tuple:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise TypeError
            return tuple(tuple(v) if isinstance(v, list) else v for v in value)
        if kind is str:
            if not isinstance(value, str):
                raise TypeError
            return value
        if kind is int:
            if isinstance(value, bool) or int(value) != value:
                raise TypeError
            return int(value)
        if isinstance(value, (bool, str)):
            raise TypeError
        out = kind(value)
        if kind is float and not math.isfinite(out):
            raise ValueError
        return out
    except (TypeError, ValueError):
        raise ValueError(f"option {name} must be a {kind.__name__} like {default!r}, got {value!r}") from None
