"""Interaction terms: the person and the object together (HOI directions,
contact, reach, nearness and interpenetration)."""

from __future__ import annotations

import numpy as np

from ...templates.human import COCO17
from ..pointwise import concat
from . import formulas as f
from .registry import register

#: COCO indices of the left and right shoulders.
SHOULDERS = (COCO17.index("left_shoulder"), COCO17.index("right_shoulder"))


def contact_gates(inputs):
    """The contact probabilities (left hand, right hand, either) of the
    input ``contact_p`` (:mod:`sqfit.fit.contact`)."""
    return inputs.array("contact_p", (3,))


def depth_slack(ctx, k=None):
    """How far (metres) the fitted wrist ``k`` (None: the mean of the two)
    may be off along the line of sight: ``contact_depth_share`` of its
    depth.  A person's depth comes from a body of assumed height, so a hand
    8 m away is known to within tens of centimetres, one 2 m away to a few."""
    w = ctx.human.wrists
    z = w[k][2] if k is not None else 0.5 * (w[0][2] + w[1][2])
    return ctx.options.contact_depth_share * z


def _per_hand(ctx, inputs, formula, nearer=False):
    """``formula(d, slack)`` of each wrist's distance and
    :func:`depth_slack` at that hand's contact probability; with
    ``nearer``, of the nearer wrist's at the probability that either hand
    touches; without ``contact_gating``, of the nearer wrist's alone."""
    if not ctx.options.contact_gating:
        return formula(ctx.wrist_distance, depth_slack(ctx))
    p = contact_gates(inputs)
    if nearer:
        return f.gated_residuals(formula(ctx.wrist_distance, depth_slack(ctx)), p[2])
    return [r for k, d in enumerate(ctx.wrist_distances)
            for r in f.gated_residuals(formula(d, depth_slack(ctx, k)), p[k])]


@register("hands_front")
def hands_front(ctx, inputs):
    """Each wrist at least ``hands_front_m`` in front of the shoulders'
    plane (per ``hands_front_scale_m`` short of it), at that hand's contact
    probability: the arm that touches reaches forward, not back."""
    o, kp, p = ctx.options, ctx.human.keypoints, contact_gates(inputs)
    forward = [ctx.human.R[k, 2] for k in range(3)]
    shoulders = (kp[SHOULDERS[0]], kp[SHOULDERS[1]])
    return [r for k, w in enumerate(ctx.human.wrists) for r in
            f.gated_residuals(f.hands_front_residuals(w, shoulders, forward, o.hands_front_m, o.hands_front_scale_m),
                              p[k])]


@register("hoi")
def hoi(ctx, inputs):
    """The paper's HOI term: keypoint-to-part-centre directions against the
    category's expected ones (pairs close in the training statistics), at
    the probability that either hand touches the object."""
    stats = ctx.stats
    gate = (np.asarray(stats["distance"]) < stats["gate_m"]).astype(float)
    res = f.hoi_residuals(ctx.human.keypoints, ctx.object.part_centres, ctx.object.R, stats["direction"], gate)
    return f.gated_residuals(res, contact_gates(inputs)[2]) if ctx.options.contact_gating else res


@register("contact")
def contact(ctx, inputs):
    """Each wrist on the object's surface (normalised Geman-McClure, in
    [0, 1), its scale ``contact_sigma_m`` and the wrist's
    :func:`depth_slack` in quadrature), at that hand's contact probability."""
    sigma = ctx.options.contact_sigma_m
    return _per_hand(ctx, inputs, lambda d, slack: f.contact_residuals(d, f.quadrature(sigma, slack)))


@register("reach")
def reach(ctx, inputs):
    """The object within reach (``reach_m`` plus the wrist's
    :func:`depth_slack`) of the nearer wrist, unbounded beyond, at the
    probability that either hand touches it (``reach_hands="each"``: of each
    wrist at that hand's probability)."""
    o = ctx.options
    return _per_hand(ctx, inputs, lambda d, slack: f.reach_residuals(d, o.reach_m + slack, o.reach_scale_m),
                     nearer=o.reach_hands == "nearer")


@register("handle")
def handle(ctx, inputs):
    """Each detected wrist on the projected handle of a moving part (pixels,
    normalised Geman-McClure; the nearer handle where there are several), at
    that hand's contact probability: the evidence that ties a door's or a
    lid's state to the hand that opens it."""
    K = inputs.array("K", (3, 3))
    wrists = inputs.array("hand_wrists", (2, 2))
    gates = inputs.array("hand_gates", (2,))
    sigma = inputs.array("hand_sigma", (1,))[0]
    handles = ctx.object.handles
    if not handles:
        return []
    return [r for k in range(2) for r in
            f.gated_residuals(f.handle_residuals(handles, K, [wrists[k, 0], wrists[k, 1]], sigma), gates[k])]


def near_radius(options, stats):
    """The radius (metres) of the near term for a category's HOI statistics:
    ``near_factor`` times its training scenes' median wrist-to-surface
    distance."""
    return options.near_factor * float(stats["wrist_to_surface_m"])


@register("near")
def near(ctx, inputs):
    """A watched object near the person: within :func:`near_radius` of the
    nearest keypoint, unbounded beyond."""
    o = ctx.options
    d = f.contact_distance(ctx.human.keypoints, ctx.object.raw, o.contact_tau_m)
    return f.reach_residuals(d, near_radius(o, ctx.stats), o.reach_scale_m)


def _penetration(inputs, samples, raw):
    """Each point of ``samples`` against each primitive of ``raw``: one
    pointwise block, a row each pair, on the points' and primitives' entries."""
    points = [p for xyz in samples for p in zip(*(f.flat([c]) for c in xyz))]
    prims = [f.primitive_vector(*prim) for prim in raw.values()]
    n3, k = 3 * len(points), f.PRIMITIVE_VECTOR
    index = [[3 * i, 3 * i + 1, 3 * i + 2, *range(n3 + k * j, n3 + k * (j + 1))]
             for i in range(len(points)) for j in range(len(prims))]

    def one(z, row):
        return f.penetration_depth([z[0], z[1], z[2]], *f.primitive_from_vector(z[3:]))

    return inputs.pointwise(one, [c for p in points for c in p] + [e for v in prims for e in v], index=index)


@register("interpenetration")
def interpenetration(ctx, inputs):
    """Depth (metres) of each model's samples inside the other."""
    return concat(_penetration(inputs, ctx.object.coarse_samples, ctx.human.raw),
                  _penetration(inputs, ctx.human.coarse_samples, ctx.object.raw))
