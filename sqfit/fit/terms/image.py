"""Image terms: keypoints, silhouettes, contour coverage, part masks and
the image's edges.

The CasADi terms look up distance maps at projected surface samples; the
``search_*`` terms count the fast renderer's pixels (numbers only).  Pixel
residuals are measured at 256 px: ``px`` is 256 over the image's longer side.
"""

from __future__ import annotations

import math

import numpy as np

from ...observe.maps import capped_mean_distance, outside_distance, part_seams, region_variance_share
from ...render.fast import render_faces
from ..pointwise import concat
from . import formulas as f
from .registry import register


def camera(inputs):
    """The intrinsics (3, 3) and the pixel unit ``px`` of the inputs."""
    return inputs.array("K", (3, 3)), inputs.array("px", (1,))[0]


def _keypoints(points3d, inputs, name, px):
    K, _ = camera(inputs)
    kp = inputs.array(name, (len(points3d), 3))
    sigma = inputs.array(f"{name}_sigma", (1,))[0]
    return [r * px for r in f.keypoint_residuals(points3d, K, kp, sigma)]


@register("keypoints")
def keypoints(ctx, inputs):
    """The human's 17 COCO keypoints against the detections (pixels,
    Geman-McClure at the input ``keypoints_sigma``)."""
    return _keypoints(ctx.human.keypoints, inputs, "keypoints", camera(inputs)[1])


@register("object_keypoints")
def object_keypoints(ctx, inputs):
    """The object's part centres against 2D points (variant obj_kp; pixels
    of the image, not scaled to 256 px)."""
    return _keypoints(ctx.object.part_centres, inputs, "object_keypoints", 1.0)


def outside(inputs, us, vs, name, sigma=None, samples=None):
    """The :func:`~.formulas.outside_residual` of the pixels ``(us, vs)``
    (lists: projected samples) on the map ``name`` (only the indices
    ``samples`` when given): one pointwise block, a sample a row (a list of
    numbers with numeric inputs)."""
    m = len(us)
    sel = np.arange(m) if samples is None else np.asarray(samples)
    return inputs.pointwise(lambda z, row, lookup: f.outside_residual(z[0], z[1], lookup, sigma), list(us) + list(vs),
                            index=np.column_stack([sel, m + sel]), lookup=name)


def _outside(posed, inputs, name, sigma=None, samples=None):
    return outside(inputs, *posed.projections(camera(inputs)[0]), name, sigma, samples)


@register("human_silhouette")
def human_silhouette(ctx, inputs):
    """Human samples outside the human and object masks (pixels, robust)."""
    return _outside(ctx.human, inputs, "allowed", ctx.options.weights.silhouette_sigma_px)


@register("object_silhouette")
def object_silhouette(ctx, inputs):
    """Object samples outside the object and human masks (pixels)."""
    return _outside(ctx.object, inputs, "allowed")


def _coverage(posed, inputs, name, n, tau):
    K, px = camera(inputs)
    pts, valid = inputs.array(name, (n, 2)), inputs.array(f"{name}_valid", (n,))
    us, vs = posed.projections(K)
    m = len(us)

    def one(z, row):  # a contour point (x, y, valid) against all the samples
        return f.soft_coverage(z[:m], z[m:], row[0], row[1], tau) * row[2] * px

    return inputs.pointwise(one, us + vs, np.column_stack([pts, valid]))


@register("human_coverage")
def human_coverage(ctx, inputs):
    """Human-mask contour points the model leaves uncovered (pixels)."""
    return _coverage(ctx.human, inputs, "human_contour", ctx.options.contour_points_human, ctx.options.coverage_tau_px)


@register("object_coverage")
def object_coverage(ctx, inputs):
    """Object-mask contour points the model leaves uncovered (pixels)."""
    return _coverage(ctx.object, inputs, "object_contour", ctx.options.contour_points_object, ctx.options.coverage_tau_px)


@register("parts")
def parts(ctx, inputs):
    """Each part's samples outside its own labelled region (pixels; a part
    the labels do not show has a zero map): a pointwise block a part."""
    n = len(f.SAMPLE_ETA)  # samples per primitive, a part's in its primitive's place
    return concat(*(_outside(ctx.object, inputs, f"part{i}", samples=np.arange(i * n, (i + 1) * n))
                    for i in range(len(ctx.template.parts))))


# the search's pixel counts, as fractions of the object mask's area --------------
def _fraction(count, inputs):
    return [math.sqrt(count / inputs.array("object_area"))]


@register("search_silhouette", numeric=True)
def search_silhouette(ctx, inputs):
    """Model pixels outside the object mask that the human does not hide."""
    return _fraction(np.count_nonzero(ctx.object.silhouette & inputs.array("forbidden")), inputs)


@register("search_coverage", numeric=True)
def search_coverage(ctx, inputs):
    """Object-mask pixels the model misses."""
    return _fraction(np.count_nonzero(inputs.array("object_mask") & ~ctx.object.silhouette), inputs)


@register("search_parts", numeric=True)
def search_parts(ctx, inputs):
    """Labelled object pixels the model does not explain with the same part
    (given part masks or the IUV proxy; none without labels)."""
    labels = inputs.array("part_labels")
    if labels is None:
        return []
    known = inputs.array("object_mask") & (labels > 0)
    return _fraction(np.count_nonzero(known & (ctx.object.labels != labels)), inputs)


@register("search_edges", numeric=True)
def search_edges(ctx, inputs):
    """The rendered seams between parts against the image's edges inside
    the object mask (:func:`~sqfit.observe.maps.interior_edges`, or its
    dark lines; all cropped to the input ``edge_box``), both
    ways: the seams' mean distance to an edge, and the edges' mean distance
    to a seam, each capped at ``edge_cap`` pixels and divided by it.  A
    model that shows a seam where the image shows none pays, and so does
    one that hides a seam the image shows: with edges in the image and no
    seam inside, both halves are at their cap (a pose turned to show no
    seam is not the cheapest way to explain the image's lines)."""
    interior, edges = inputs.array("edge_interior"), inputs.array("interior_edges")
    cap = inputs.array("edge_cap")
    seams = part_seams(ctx.object.labels[inputs.array("edge_box")]) & interior
    if not edges.any():
        return [math.sqrt(capped_mean_distance(seams, inputs.array("edge_distance"), cap)), 0.0]
    if not seams.any():
        return [1.0, 1.0]
    to_edge = capped_mean_distance(seams, inputs.array("edge_distance"), cap)
    to_seam = capped_mean_distance(edges, outside_distance(seams), cap)
    return [math.sqrt(to_edge), math.sqrt(to_seam)]


@register("search_shading", numeric=True)
def search_shading(ctx, inputs):
    """The image's colours inside the object mask against the faces of the
    parts' boxes that the pose turns to the camera (the fast face render,
    :func:`~sqfit.render.fast.render_faces`, on the coarser camera of the
    input ``shading_camera``): the share of the colours' variance that the
    faces leave unexplained (:func:`~sqfit.observe.maps.region_variance_share`;
    the mask's pixels that no face covers count as one region).
    Under one light and one material per part, each face has its own
    brightness, so the truth's faces split the colours where they change;
    a pose turned the wrong way, whose silhouette may be as good, does not."""
    faces = render_faces(ctx.object.scene, inputs.array("shading_camera")).ravel()[inputs.array("shading_index")]
    # the mask's pixels that no face covers are one region more: a pose that
    # leaves a hard part of the mask uncovered does not escape its colours
    return [math.sqrt(region_variance_share(None, faces + 1, inputs.array("shading_moments")))]
