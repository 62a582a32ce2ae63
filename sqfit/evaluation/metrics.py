"""The paper's evaluation: Chamfer distance in cm with the human 1.75 m tall,
object rotation and flips, part states, translations and mask IoU.

Every function takes primitive records (``{"name", "size", "eps",
"translation", "rotation"}``, camera frame, metres), so results and ground
truth compare the same way whatever produced them.

Examples
--------
>>> import sqfit
>>> gt = sqfit.load_template("laptop").pose().records()
>>> round(chamfer_cm(gt, gt), 3)
0.0
>>> rotation_error_deg([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]), is_flip(180.0)
(180.0, True)
"""

from __future__ import annotations

import json
from functools import lru_cache
import math

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import constants
from ..geometry import superquadric as sq
from ..geometry.rotations import matrix_from_quaternion, quaternion_from_matrix, rotation_angle_between
from ..geometry.primitive import Superquadric

#: Surface points per shape for Chamfer distances (as CHORE and the paper).
CHAMFER_POINTS = 10000
#: Each shape's points are matched against this many points of the other
#: surface (its own 10,000 included), so that the sampling floor stays near
#: 0.1 cm instead of the ~0.7 cm two independent 10,000-point sets give.
CHAMFER_DENSE = 100000


def primitives(records):
    """Superquadrics of a list of primitive records."""
    return [Superquadric.from_record(r) for r in records]


def sample_model(records, n=CHAMFER_POINTS, seed=0):
    """``n`` points uniform in area over all primitives of a model.

    Returns ``(points (n, 3), part (n,), eta_omega (n, 2))``; deterministic in
    ``seed``, so equal records give equal points.
    """
    prims = primitives(records)
    if not prims:
        raise ValueError("records must hold at least one primitive")
    areas = np.array([sq.surface_area(p.size, p.eps) for p in prims])
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(n, areas / areas.sum())
    pts, part, ew = [], [], []
    for k, (p, c) in enumerate(zip(prims, counts)):
        if c == 0:
            continue
        x, a = sq.sample_surface(int(c), p.size, p.eps, p.translation, p.matrix, rng)
        pts.append(x)
        ew.append(a)
        part.append(np.full(int(c), k))
    return np.vstack(pts), np.concatenate(part), np.vstack(ew)


def nearest_distances(points, queries):
    """The distance from each of ``queries`` to its nearest neighbour among
    ``points`` (exact).

    The k-d tree splits at sliding midpoints (``balanced_tree=False``), not
    at medians: a surface's points lie on thin sheets, and a median tree's
    sliver cells make the queries of a model far from the surface several
    times slower (1.5 s against 0.4 s for 10,000 queries to a door's
    100,000 points half a metre away)."""
    return cKDTree(points, balanced_tree=False, compact_nodes=False).query(queries)[0]


def chamfer(a, b):
    """Symmetric Chamfer distance: the mean of the two directed mean
    nearest-neighbour distances (not squared), in the points' units."""
    return 0.5 * (nearest_distances(b, a).mean() + nearest_distances(a, b).mean())


def height_scale(gt):
    """Factor that makes the GT human 1.75 m tall (1 for sqfit's own data)."""
    h = (gt.get("human") or {}).get("height", constants.HUMAN_HEIGHT)
    return constants.HUMAN_HEIGHT / float(h)


def surface_points(records, n=CHAMFER_POINTS, dense=CHAMFER_DENSE, seed=0):
    """``(queries (n, 3), dense (dense, 3))``: a dense area-uniform sampling of
    a model and a uniform subset of it.  Equal records give equal points
    (the last few samplings are kept: one evaluation samples each model
    several times)."""
    return _surface_points(json.dumps(records, sort_keys=True), n, dense, seed)


@lru_cache(maxsize=8)
def _surface_points(key, n, dense, seed):
    pts = sample_model(json.loads(key), dense, seed)[0]
    sub = np.random.default_rng(seed + 1).permutation(len(pts))[:n]
    q, d = pts[sub], pts
    q.flags.writeable = d.flags.writeable = False
    return q, d


def _chamfer_cm_points(qa, da, qb, db, scale):
    d = 0.5 * (nearest_distances(db, qa).mean() + nearest_distances(da, qb).mean())
    return 100.0 * scale * float(d)


def chamfer_cm(pred_records, gt_records, scale=1.0, n=CHAMFER_POINTS, seed=0, dense=CHAMFER_DENSE):
    """Camera-frame Chamfer distance in cm between two models (no alignment).

    ``n`` points on each surface, each matched to its nearest neighbour among
    ``dense`` points of the other surface; the mean of the two directed means,
    times ``scale`` (the factor that makes the human 1.75 m tall).  Equal
    records give exactly 0.
    """
    return _chamfer_cm_points(*surface_points(pred_records, n, dense, seed),
                              *surface_points(gt_records, n, dense, seed), scale)


def umeyama(src, dst, with_scale=True):
    """Similarity ``(s, R, t)`` minimising ``|s R src + t - dst|^2``."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(xd.T @ xs / len(src))
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / xs.var(0).sum()) if with_scale else 1.0
    return s, R, mu_d - s * R @ mu_s


def transform_records(records, s, R, t):
    """Records moved by the similarity ``x -> s R x + t``."""
    out = []
    for rec in records:
        p = Superquadric.from_record(rec)
        q = quaternion_from_matrix(R @ p.matrix)
        out.append({**rec, "size": (s * p.size).tolist(), "translation": (s * R @ p.translation + t).tolist(),
                    "rotation": q.tolist()})
    return out


def aligned_chamfer_cm(pred, gt, scale=1.0, n=CHAMFER_POINTS, seed=0):
    """Chamfer (cm) of human and object after one Procrustes (similarity)
    alignment of the prediction to the ground truth on both together, as
    CHORE evaluates.  ``pred`` and ``gt`` are ``{"human": records, "object":
    records}`` with the same parts; correspondences are the same surface
    angles on the same parts.  Returns ``{"human": cm, "object": cm}``."""
    src, dst = [], []
    for key in ("human", "object"):
        if key not in pred or key not in gt:
            continue
        if [r.get("name") for r in pred[key]] != [r.get("name") for r in gt[key]]:
            raise ValueError(f"{key}: predicted and GT parts differ; aligned Chamfer needs the same parts")
        pts, part, ew = sample_model(gt[key], 2000, seed + 7)
        pp = primitives(pred[key])
        corr = np.empty_like(pts)
        for k in np.unique(part):
            m = part == k
            corr[m] = pp[k].surface(ew[m, 0], ew[m, 1])
        src.append(corr)
        dst.append(pts)
    s, R, t = umeyama(np.vstack(src), np.vstack(dst))
    out = {}
    for key in ("human", "object"):
        if key in pred and key in gt:
            # the area-uniform sampler commutes with a similarity, so the
            # aligned prediction's points are its points moved (no resampling)
            qa, da = surface_points(pred[key], n, CHAMFER_DENSE, seed)
            qa, da = s * qa @ R.T + t, s * da @ R.T + t
            out[key] = _chamfer_cm_points(qa, da, *surface_points(gt[key], n, CHAMFER_DENSE, seed), scale)
    return out


def rotation_error_deg(q_pred, q_gt):
    """Angle (degrees) between two rotations given as quaternions."""
    return math.degrees(float(rotation_angle_between(matrix_from_quaternion(q_pred), matrix_from_quaternion(q_gt))))


def is_flip(error_deg):
    """The paper's failure mode: the object faces the wrong way (> 90 deg off)."""
    return error_deg > 90.0


def part_state_errors(pred_states, gt_states, joint_types):
    """Absolute part-state error per leaf: degrees (revolute) or cm (prismatic)."""
    out = {}
    for name, g in gt_states.items():
        if name not in pred_states:
            continue
        d = abs(float(pred_states[name]) - float(g))
        out[name] = math.degrees(d) if joint_types.get(name, "revolute") == "revolute" else 100.0 * d
    return out


def symmetric_poses(template, rotation, part_states):
    """The object poses that look exactly like ``(rotation, part_states)``:
    itself first, then one per symmetry of ``template``
    (:class:`sqfit.templates.template.Symmetry`: the root turned by the
    symmetry's half turn, the leaves' states exchanged).  ``rotation`` is
    the root primitive's quaternion (w, x, y, z), camera frame, as results
    and gt.json record it.  Returns ``[(quaternion, states), ...]``.

    >>> import sqfit
    >>> box = sqfit.load_template("cardboard")
    >>> poses = symmetric_poses(box, [1, 0, 0, 0], {"front_flap": 0.1, "back_flap": 2.0})
    >>> turned, swapped = poses.pop()
    >>> swapped["front_flap"], [abs(round(float(v), 6)) for v in turned]
    (2.0, [0.0, 0.0, 1.0, 0.0])
    """
    out = [(np.asarray(rotation, float), dict(part_states))]
    R, M = matrix_from_quaternion(rotation), template.root.matrix
    for sym in template.symmetries:
        states = {n: part_states[sym.leaves[n]] for n in part_states if sym.leaves.get(n, n) in part_states}
        out.append((quaternion_from_matrix(R @ M.T @ sym.turn @ M), states))
    return out


def pose_errors(pred, gt, template=None):
    """``(rotation error in degrees, part-state errors per leaf)`` of the
    object record ``pred`` (a result's ``object``) against ``gt`` (gt.json's
    ``object``), both at the one of :func:`symmetric_poses` of ``pred``
    nearest the truth in rotation: a pose the image cannot tell from the
    truth's is not an error.  Without ``template`` (or for a template
    without symmetries) the plain errors."""
    poses = symmetric_poses(template, pred["rotation"], pred.get("part_states", {})) if template is not None else \
        [(pred["rotation"], pred.get("part_states", {}))]
    errors = [rotation_error_deg(q, gt["rotation"]) for q, _ in poses]
    k = int(np.argmin(errors))
    return errors[k], part_state_errors(poses[k][1], gt.get("part_states", {}), gt.get("joint_types", {}))


@lru_cache(maxsize=None)
def category_template(category):
    """The template of a benchmark category, or None for another name."""
    from ..templates.template import CATEGORIES, load_template

    return load_template(category) if category in CATEGORIES else None


def translation_error_cm(t_pred, t_gt, scale=1.0):
    return 100.0 * scale * float(np.linalg.norm(np.asarray(t_pred, float) - np.asarray(t_gt, float)))


def mask_iou(a, b):
    """Intersection over union of two boolean masks (1 when both are empty)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    if a.shape != b.shape:
        raise ValueError(f"masks must have the same shape, got {a.shape} and {b.shape}")
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)


METRICS = ("human_chamfer_cm", "object_chamfer_cm", "human_chamfer_aligned_cm", "object_chamfer_aligned_cm",
           "rotation_error_deg", "flip", "part_state_error", "translation_error_cm", "human_translation_error_cm",
           "human_mask_iou", "object_mask_iou", "contact_accuracy", "hands_clear")
#: Metrics summarised by their mean in every summary (rates and shares).
RATES = ("flip", "contact_accuracy", "hands_clear")


#: A fitted hand farther than this (metres) from the fitted object is clear of it.
HAND_CLEAR_M = 0.10


def hand_gap_m(human_records, object_records, n=2000):
    """The smallest distance (metres) between the hands' surfaces and the
    object's (``n`` area-uniform samples of the hands, the object's dense
    Chamfer samples)."""
    hands = [r for r in human_records if r.get("name") in ("left_hand", "right_hand")]
    if not hands:
        raise ValueError("the human records have no left_hand or right_hand primitive")
    return float(nearest_distances(surface_points(object_records)[1], sample_model(hands, n)[0]).min())


def contact_scores(pred, gt):
    """``(contact_accuracy, hands_clear)`` of one fit: the share of the two
    hands whose contact probability (above 0.5 or not; 0.5 counts half)
    agrees with the ground truth, and, in a scene where neither hand
    touches and both true hands are :data:`HAND_CLEAR_M` or more from the
    object (``gt["contact"]["left_m"]``, ``"right_m"``, when recorded),
    whether the fitted hands stay that far from the fitted object (None
    elsewhere, or without the data).  A hand that stops 6 cm short of a
    car's lid touches nothing, but a fit that keeps it there is right, so
    such scenes are not scored."""
    truth = gt.get("contact")
    probs = ((pred.get("stages") or {}).get("object") or {}).get("contact")
    if not truth:
        return None, None
    acc = None
    if probs:
        acc = float(np.mean([0.5 if probs[s] == 0.5 else float((probs[s] > 0.5) == truth[s])
                             for s in ("left", "right")]))
    clear = None
    ph, po = (pred.get("human") or {}).get("primitives"), (pred.get("object") or {}).get("primitives")
    apart = not (truth["left"] or truth["right"]) and all(truth.get(f"{h}_m", np.inf) > HAND_CLEAR_M
                                                          for h in ("left", "right"))
    if apart and ph and po:
        clear = bool(hand_gap_m(ph, po) > HAND_CLEAR_M)
    return acc, clear


def evaluate_sample(pred, gt, n=CHAMFER_POINTS, seed=0):
    """All metrics of one prediction against its ground truth.

    ``pred`` and ``gt`` have the gt.json keys: ``human.primitives``,
    ``object.primitives``, ``object.part_states``, ``object.rotation``,
    ``object.translation``.  A model missing from ``pred`` gives None for its
    metrics.  ``part_state_error`` is the mean over the leaves (degrees for
    revolute, cm for prismatic joints), ``part_state_errors`` per leaf.  The
    rotation error, the flip and the part states are scored at the pose
    nearest the truth among those the category's template cannot tell apart
    (:func:`pose_errors`).
    """
    scale = height_scale(gt)
    row = {k: None for k in METRICS}
    row.update(id=gt.get("id"), category=gt.get("category"))
    ph, po = (pred.get("human") or {}), (pred.get("object") or {})
    gh, go = gt["human"], gt["object"]
    if ph.get("primitives"):
        row["human_chamfer_cm"] = chamfer_cm(ph["primitives"], gh["primitives"], scale, n, seed)
        row["human_translation_error_cm"] = translation_error_cm(
            ph["primitives"][0]["translation"], gh["primitives"][0]["translation"], scale)
    if po.get("primitives"):
        row["object_chamfer_cm"] = chamfer_cm(po["primitives"], go["primitives"], scale, n, seed)
        if "rotation" in po:
            row["rotation_error_deg"], errs = pose_errors(po, go, category_template(gt.get("category")))
            row["flip"] = bool(is_flip(row["rotation_error_deg"]))
        else:
            errs = part_state_errors(po.get("part_states", {}), go.get("part_states", {}), go.get("joint_types", {}))
        if "translation" in po:
            row["translation_error_cm"] = translation_error_cm(po["translation"], go["translation"], scale)
        row["part_state_errors"] = errs
        row["part_state_error"] = float(np.mean(list(errs.values()))) if errs else None
    row["contact_accuracy"], row["hands_clear"] = contact_scores(pred, gt)
    if ph.get("primitives") and po.get("primitives"):
        al = aligned_chamfer_cm({"human": ph["primitives"], "object": po["primitives"]},
                                {"human": gh["primitives"], "object": go["primitives"]}, scale, n, seed)
        row["human_chamfer_aligned_cm"] = al["human"]
        row["object_chamfer_aligned_cm"] = al["object"]
    return row


def summarise(rows):
    """Per-category means and the mean over categories.

    Returns ``{"categories": {cat: {metric: mean, "n": count}}, "mean": {...},
    "median": {...}}``; ``flip`` becomes a rate in [0, 1] (in the median
    summary too).  Metrics that are
    None for every sample of a category stay None.
    """
    cats = sorted({r["category"] for r in rows})

    def agg(rs, fn):
        out = {"n": len(rs)}
        for m in METRICS:
            v = [float(r[m]) for r in rs if r.get(m) is not None]
            # a flip is a yes/no: its summary is always the rate (so for the other rates)
            out[m] = (float(np.mean(v)) if m in RATES else float(fn(v))) if v else None
        return out

    per = {c: agg([r for r in rows if r["category"] == c], np.mean) for c in cats}
    mean = {"n": len(rows)}
    for m in METRICS:
        v = [per[c][m] for c in cats if per[c][m] is not None]
        mean[m] = float(np.mean(v)) if v else None
    return {"categories": per, "mean": mean, "median": agg(rows, np.median)}


_HEAD = {"human_chamfer_cm": "human CD", "object_chamfer_cm": "object CD",
         "human_chamfer_aligned_cm": "human CD (aligned)", "object_chamfer_aligned_cm": "object CD (aligned)",
         "rotation_error_deg": "rot. err (deg)", "flip": "flip rate", "part_state_error": "part err",
         "translation_error_cm": "obj. transl. (cm)", "human_translation_error_cm": "human transl. (cm)",
         "human_mask_iou": "human mask IoU", "object_mask_iou": "object mask IoU",
         "contact_accuracy": "contact acc.", "hands_clear": "hands clear (no contact)"}


def format_table(summary, fmt="md", metrics=METRICS):
    """The summary as a markdown or CSV table, or JSON."""
    if fmt == "json":
        return json.dumps(summary, indent=1)
    rows = [(c, v) for c, v in summary["categories"].items()] + [("mean", summary["mean"]),
                                                                ("median (all samples)", summary["median"])]
    fmtv = lambda v: "" if v is None else f"{v:.2f}"  # noqa: E731
    if fmt == "csv":
        lines = [",".join(["category", "n", *metrics])]
        lines += [",".join([c, str(v["n"]), *(fmtv(v[m]) for m in metrics)]) for c, v in rows]
        return "\n".join(lines) + "\n"
    if fmt != "md":
        raise ValueError(f"fmt must be md, csv or json, got {fmt!r}")
    lines = ["| category | n | " + " | ".join(_HEAD[m] for m in metrics) + " |",
             "|---|---|" + "---|" * len(metrics)]
    lines += [f"| {c} | {v['n']} | " + " | ".join(fmtv(v[m]) for m in metrics) + " |" for c, v in rows]
    return "\n".join(lines) + "\n"


def fit_mask_iou(result, masks, camera):
    """How well a fit explains its own masks: the IoU of each fitted model's
    visible silhouette (both models rendered together on the fast renderer,
    so either can hide the other) with the observed mask.

    Parameters
    ----------
    result : dict
        A FitResult dict (``human.primitives``, ``object.primitives``).
    masks : dict
        The observed ``{"human", "object"}`` (H, W) bool masks (either may be missing).
    camera : Camera

    Returns
    -------
    dict
        ``{"human_mask_iou", "object_mask_iou"}``, None where the model or
        the mask is missing.
    """
    from ..render.fast import render_masks
    from ..render.scene import INSTANCE_IDS

    models = [(INSTANCE_IDS[k], primitives(result[k]["primitives"])) for k in ("human", "object")
              if (result.get(k) or {}).get("primitives")]
    seen = render_masks(models, camera) if models else {}
    out = {}
    for k in ("human", "object"):
        m = masks.get(k)
        ok = k in seen and m is not None and np.any(m)
        out[f"{k}_mask_iou"] = mask_iou(seen[k], m) if ok else None
    return out
