"""The per-image inputs of a stage's problem, computed for the names its
terms declared (:class:`~sqfit.fit.problem.Inputs`): the camera, the
detections, the masks' distance maps and contour points, the floor."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..observe import maps as image_maps
from ..templates.human import COCO17
from ..templates.template import moving_leaves
from . import terms
from .contact import HANDLE_INTERACTIONS, contact_probabilities, gate_values, handle_inputs, mirrored_wrists
from .context import handle_leaves, root_frame
from .scene import floor_from_human, hoi_statistics, human_template
from .terms.priors import stands_on_floor

#: COCO keypoints of the rigid torso and head (the orientation stage).
RIGID_KEYPOINTS = tuple(i for i, n in enumerate(COCO17) if n.endswith(("shoulder", "hip", "eye", "ear")) or n == "nose")


@dataclass
class StageEvidence:
    """What a stage's inputs are computed from."""

    obs: object  # Observations
    options: object  # FitOptions
    stage: object  # recipes.Stage
    fixed: dict = field(default_factory=dict)  # input name -> Parameters whose fixed values it holds
    part_labels: np.ndarray | None = None
    human: object = None  # the fitted human's Parameters (the floor)
    regression: object = None  # the regressor's Regression (the part prior)
    template: object = None  # the object's template (the part prior)
    contact: dict | None = None  # the search's contact probabilities (sqfit.fit.contact)
    posture: str = "standing"  # the pose prior's posture (sqfit.templates.postures)
    object_up: np.ndarray | None = None  # stages upright_pose and upright_mask: the searched object's up axis (camera frame)

    def allowed(self):
        """Where a model sample may project: the human or the object mask."""
        ms = [m for m in (self.obs.masks.get("object"), self.obs.masks.get("human")) if m is not None]
        return np.logical_or.reduce(ms)


def fixed_values(Q):
    """The values of ``Q``'s fixed parameters, in order (a problem's input)."""
    return np.array([p.value for p in Q if not p.vary], float)


def contour_values(points, name, n):
    """Fixed-size contour inputs: ``name`` (n, 2) and ``name_valid`` (n,)."""
    pts, valid = np.zeros((n, 2)), np.zeros(n)
    k = min(len(points), n)
    pts[:k], valid[:k] = points[:k], 1.0
    return {name: pts, f"{name}_valid": valid}


def contour(obs, options, model):
    """Contour points of ``model``'s mask away from the other model's mask."""
    other = "object" if model == "human" else "human"
    n = options.contour_points_human if model == "human" else options.contour_points_object
    return image_maps.contour_points(obs.masks[model], obs.masks.get(other), n=n, margin=options.contour_margin_px)


def _keypoints(ev):
    kp = ev.obs.keypoints
    if ev.stage.keypoints[0] == "rigid":
        kp = np.where(np.isin(np.arange(17), RIGID_KEYPOINTS)[:, None], kp, 0.0)
    return {"keypoints": kp, "keypoints_sigma": [keypoint_sigma(ev.obs, ev.options.weights, ev.stage.keypoints[1])]}


def torso_px(keypoints):
    """The torso's length in the image (pixels): from the midpoint of the
    detected shoulders to that of the detected hips; None without a shoulder
    or a hip.  Unlike the person's height, sitting, kneeling or squatting
    does not shorten it."""
    ok = keypoints[:, 2] > 0
    ends = []
    for joint in ("shoulder", "hip"):
        idx = [COCO17.index(f"{side}_{joint}") for side in ("left", "right")]
        idx = [i for i in idx if ok[i]]
        if not idx:
            return None
        ends.append(keypoints[idx, :2].mean(axis=0))
    return float(np.linalg.norm(ends[0] - ends[1]))


def keypoint_sigma(obs, weights, name="keypoint_sigma_px"):
    """The Geman-McClure scale (pixels) of the keypoints' errors: the weight
    ``name`` (``keypoint_sigma_px`` or ``keypoint_sigma_wide_px``, at 256
    px) for a person whose :func:`torso_px` is at least
    ``keypoint_torso_px``, in proportion to the torso for a smaller one, not
    below ``keypoint_sigma_min_px``.  A gross detection error on a far
    person (12 px on a body 50 px tall) is then an outlier the scale lets
    go, not an error to fit by moving the body nearer."""
    sigma = getattr(weights, name)
    torso = torso_px(obs.keypoints) if obs.keypoints is not None and weights.keypoint_torso_px > 0 else None
    if torso is not None:
        share = min(1.0, torso / (weights.keypoint_torso_px * obs.scale))
        sigma = max(sigma * share, weights.keypoint_sigma_min_px)
    return sigma * obs.scale


def _floor_local(ev):
    p0, _ = floor_from_human(ev.human)
    from .context import root_matrix

    R = root_matrix(ev.human.values())
    return {"floor_local": R.T @ (p0 - np.array([ev.human[f"t{a}"].value for a in "xyz"]))}


def hand_local(ph):
    """The input ``hand_local`` (2 * MIRRORS, 3): the places each wrist of
    the fitted human ``ph`` may be (:func:`sqfit.fit.contact.mirrored_wrists`),
    in its root's frame."""
    v = ph.values()
    return root_frame(mirrored_wrists(terms.human_keypoints_3d(human_template(), v)), v)


def part_estimates(template, regression, options):
    """The regressor's leaf states as rows ``(fraction of the range,
    spread)``, the spread floored at ``options.part_prior_min_spread``."""
    from ..regressor.targets import part_fraction

    spread = regression.spread.get("parts", {})
    return np.array([[part_fraction(template, p.name, regression.part_states[p.name]),
                      max(float(spread.get(p.name, 1.0)), options.part_prior_min_spread)] for p in template.leaves],
                    float).reshape(-1, 2)


def pose_mean(name):
    """The pose prior's mean (the human's joint angles, radians) at the
    posture ``name``."""
    from ..templates.postures import posture
    from .scene import human_template
    from .terms.priors import joint_names

    return np.array(posture(name).mean(joint_names(human_template())))


def _contact(ev):
    """The search's contact probabilities (decided once per image; computed
    here only for a stage that had no search)."""
    return ev.contact if ev.contact is not None else contact_probabilities(ev.obs, ev.options)


def _contact_gates(ev):
    """The contact probabilities as the terms' gates."""
    return gate_values(_contact(ev))


def _object_keypoints(ev):
    return {"object_keypoints": ev.obs.object_keypoints,
            "object_keypoints_sigma": [ev.options.weights.keypoint_sigma_px * ev.obs.scale]}


_PROVIDERS = {
    "K": lambda ev: {"K": ev.obs.camera.K, "px": [1.0 / ev.obs.scale]},
    "keypoints": _keypoints,
    "object_keypoints": _object_keypoints,
    "human_contour": lambda ev: contour_values(contour(ev.obs, ev.options, "human"), "human_contour",
                                               ev.options.contour_points_human),
    "object_contour": lambda ev: contour_values(contour(ev.obs, ev.options, "object"), "object_contour",
                                                ev.options.contour_points_object),
    "floor_local": _floor_local,
    "hand_local": lambda ev: {"hand_local": hand_local(ev.human)},
    "contact_p": lambda ev: {"contact_p": _contact_gates(ev)},
    "pose_mean": lambda ev: {"pose_mean": pose_mean(ev.posture)},
    "object_up": lambda ev: {"object_up": np.asarray(ev.object_up, float)},
    "hand_wrists": lambda ev: handle_inputs(ev.obs, ev.options, _contact(ev)),
    "regressor_parts": lambda ev: {"regressor_parts": part_estimates(ev.template, ev.regression, ev.options)},
}
_ALIASES = {"px": "K", "keypoints_sigma": "keypoints", "object_keypoints_sigma": "object_keypoints",
            "human_contour_valid": "human_contour", "object_contour_valid": "object_contour",
            "hand_gates": "hand_wrists", "hand_sigma": "hand_wrists"}


def arrays(names, ev):
    """Values of the input arrays ``names``."""
    out = {}
    for name in names:
        if name in out:
            continue
        if name in ev.fixed:
            out[name] = fixed_values(ev.fixed[name])
            continue
        out.update(_PROVIDERS[_ALIASES.get(name, name)](ev))
    return {k: out[k] for k in names}


def maps(names, ev):
    """The image maps ``names``: ``allowed`` (the human or object mask) and
    ``part<i>`` (part i's labelled region; zeros where the labels do not
    show it), as outside distances in pixels at 256 px."""
    out = {}
    hum = ev.obs.masks.get("human")
    for name in names:
        if name == "allowed":
            out[name] = image_maps.outside_distance(ev.allowed()) / ev.obs.scale
        elif name.startswith("part"):
            region = ev.part_labels == int(name[4:]) + 1
            out[name] = (image_maps.outside_distance(region | (hum if hum is not None else False)) / ev.obs.scale
                         if region.any() else np.zeros(ev.part_labels.shape))
        else:
            raise KeyError(f"no image map {name!r}")
    return out


def conditions(obs, options, template, human_fitted, part_labels=None, regression=None, human_mask_share=None,
               object_up=None):
    """``holds(name) -> bool`` for the table's conditions on this image
    (each computed when asked); ``human_mask_share`` is
    :func:`sqfit.fit.human.human_mask_share` of the pose stage's fit (None:
    not measured, the mask is trusted); ``object_up`` the searched object's
    up axis (stages upright_pose and upright_mask)."""
    stats = hoi_statistics().get(template.name) if template is not None else None
    flags = options.flags

    def moving():
        return moving_leaves(template, flags.rigid, options.unseen_hinge_ratio)

    tests = {
        "human": lambda: human_fitted,
        "object_up": lambda: object_up is not None,
        "upright": lambda: options.upright,
        "keypoints": lambda: obs.keypoints is not None,
        "human_mask": lambda: "human" in obs.masks,
        "human_mask_agrees": lambda: human_mask_share is None or human_mask_share >= options.human_mask_min_share,
        "object_mask": lambda: "object" in obs.masks,
        "human_contour": lambda: "human" in obs.masks and len(contour(obs, options, "human")) > 0,
        "object_contour": lambda: "object" in obs.masks and len(contour(obs, options, "object")) > 0,
        "part_labels": lambda: part_labels is not None and flags.parts,
        "hoi": lambda: flags.hoi and bool(stats),
        "contact_category": lambda: bool(stats) and bool(stats.get("contact")),
        "watch_category": lambda: bool(stats) and not stats.get("contact"),
        "handle_category": lambda: (template is not None and template.interaction in HANDLE_INTERACTIONS
                                    and bool({p.name for p in handle_leaves(template)} & set(moving()))),
        "stands_on_floor": lambda: template is not None and stands_on_floor(template),
        "off_floor": lambda: template is not None and not stands_on_floor(template),
        "object_keypoints": lambda: flags.object_keypoints and obs.object_keypoints is not None,
        "joint_stage": lambda: options.joint_stage,
        "object_optimised": lambda: flags.optimise_object,
        "regression": lambda: regression is not None and template is not None and bool(template.leaves),
        "moving_parts": lambda: template is not None and bool(moving()),
    }
    return lambda name: bool(tests[name]())
