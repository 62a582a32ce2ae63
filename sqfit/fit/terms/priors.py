"""Priors: the relaxed body, the template's size, a level camera, a shared
floor, and the object's front as seen from the person."""

from __future__ import annotations

import math

import numpy as np

from . import formulas as f
from .registry import register


def joint_names(human_template):
    """The human's free joint angles (the pose prior's parameters)."""
    return [p.name for p in human_template.parameters() if p.vary and p.name.endswith((".rx", ".ry", ".rz"))]


@register("pose_prior")
def pose_prior(ctx, inputs):
    """Joint angles toward a posture's (the input ``pose_mean``, radians),
    over the prior's spread."""
    names = joint_names(ctx.human.template)
    mean = inputs.array("pose_mean", (len(names),))
    return f.pose_prior_residuals(ctx.human.values, names, [mean[k] for k in range(len(names))],
                                  [ctx.options.pose_prior_std_rad] * len(names))


@register("scale_prior")
def scale_prior(ctx, inputs):
    """The object's log scale factors toward the template's real-world size."""
    return f.scale_prior_residuals(list(ctx.object.log_scale), ctx.options.scale_aspect_share)


@register("part_prior")
def part_prior(ctx, inputs):
    """The leaves' states toward the regressor's (fractions of their ranges,
    over the regressor's spread: the input ``regressor_parts``, a row
    ``(fraction, spread)`` a leaf)."""
    leaves = ctx.template.leaves
    est = inputs.array("regressor_parts", (len(leaves), 2))
    return f.part_prior_residuals([ctx.object.values[f"{p.name}.q"] for p in leaves],
                                  [p.joint.limits for p in leaves], est)


@register("human_level")
def human_level(ctx, inputs):
    """A level camera: no roll of the person's up axis."""
    return f.level_residuals(ctx.human.R)


@register("object_level")
def object_level(ctx, inputs):
    """A level camera: no roll of a standing object's up axis."""
    return f.level_residuals(ctx.object.R)


@register("shared_up")
def shared_up(ctx, inputs):
    """The person and a floor-standing object share the up axis."""
    return f.shared_up_residuals(ctx.human.R, ctx.object.R)


@register("up_to_object")
def up_to_object(ctx, inputs):
    """The person's up axis toward a floor-standing object's (the input
    ``object_up``, the object search's, held fixed): the two stand on one
    floor."""
    return f.up_residuals(ctx.human.R, inputs.array("object_up", (3,)))


def stands_on_floor(template):
    """True for an object that stands on the person's floor (it has a support
    height and is not carried)."""
    return template.data.get("support_height") is not None and template.interaction != "hold"


@register("floor")
def floor(ctx, inputs):
    """The object's root at its support height above the person's floor
    (metres)."""
    t = ctx.template
    a_y = float(np.abs(t.root.matrix @ t.root.size)[1])
    expected = float(t.data["support_height"]) + a_y * (ctx.object.scale[1] - 1.0)
    return f.floor_residuals(ctx.object.t, ctx.human.up, ctx.object.up, ctx.human.floor_point(inputs), expected)


@register("above_floor")
def above_floor(ctx, inputs):
    """An object that does not stand on the person's floor (carried, or at
    rest anywhere) goes no lower than that floor: the depth of its surface
    samples below it, beyond ``floor_margin_m`` (metres, root mean square)."""
    return f.below_floor_residuals(ctx.object.coarse_samples, ctx.human.up, ctx.human.floor_point(inputs),
                                   ctx.options.floor_margin_m)


@register("front", numeric=True)
def front(ctx, inputs):
    """The object's front (its +z axis) seen from the person against the
    category's expected direction: ``sqrt(|e| - f . e)`` (the search only),
    at the probability that either hand touches the object."""
    e = np.asarray(ctx.stats["front_in_human"])
    fr = np.asarray(ctx.human.R).T @ np.asarray(ctx.object.R) @ np.array([0.0, 0.0, 1.0])
    res = [math.sqrt(max(float(np.linalg.norm(e) - fr @ e), 0.0))]
    if not ctx.options.contact_gating:
        return res
    return f.gated_residuals(res, inputs.array("contact_p", (3,))[2])  # one who does not touch it need not face it
