"""Runs the stage table (:mod:`sqfit.fit.recipes`) on one image: the only
place that decides what a stage starts from and what is kept."""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from ..geometry.constants import HUMAN_HEIGHT
from ..geometry.placement import yaw as yaw_matrix
from ..geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle
from ..templates.human import COCO17
from . import evidence, recipes
from .context import HumanPose, ObjectPose, TermContext
from .problem import PROBLEMS, Inputs, LeastSquares
from .scene import floor_from_human, hoi_statistics, part_label_map
from .terms import TERMS
from .terms.priors import joint_names, stands_on_floor


class Diverged(RuntimeError):
    """A stage's solution left the plausible depth range (a failed fit)."""


def check_depth(P, what, options):
    """Raise :class:`Diverged` when ``P``'s root depth is outside ``options.depth_range``."""
    lo, hi = options.depth_range
    z = P["tz"].value
    if not lo <= z <= hi:
        raise Diverged(f"{what} depth diverged to {z:.1f} m (plausible: {lo}-{hi} m)")


def conditions(obs, options, template, human_fitted, part_labels=None):
    """``holds(name) -> bool`` for the table's conditions on this image
    (each computed when asked)."""
    stats = hoi_statistics().get(template.name) if template is not None else None
    flags = options.flags
    tests = {
        "human": lambda: human_fitted,
        "keypoints": lambda: obs.keypoints is not None,
        "human_mask": lambda: "human" in obs.masks,
        "object_mask": lambda: "object" in obs.masks,
        "human_contour": lambda: "human" in obs.masks and len(evidence.contour(obs, options, "human")) > 0,
        "object_contour": lambda: "object" in obs.masks and len(evidence.contour(obs, options, "object")) > 0,
        "part_labels": lambda: part_labels is not None and flags.parts,
        "hoi": lambda: flags.hoi and bool(stats),
        "contact_category": lambda: bool(stats) and bool(stats.get("contact")),
        "watch_category": lambda: bool(stats) and not stats.get("contact"),
        "stands_on_floor": lambda: template is not None and stands_on_floor(template),
        "object_keypoints": lambda: flags.object_keypoints and obs.object_keypoints is not None,
        "joint_stage": lambda: options.joint_stage,
    }
    return lambda name: bool(tests[name]())


def free_params(P, names):
    """A copy of ``P`` with only ``names`` varying (and with room to vary)."""
    Q = P.copy()
    for p in list(Q):
        Q.set(p.name, vary=p.name in names and p.max > p.min)
    return Q


def restore_vary(Q, template):
    """Give ``Q`` the template's free/fixed flags again."""
    default = template.parameters()
    for p in list(Q):
        Q.set(p.name, vary=default[p.name].vary)


def open_values(Q, x, inputs, name):
    """Named values of ``Q``: the varying ones from ``x``, the fixed ones
    from the input ``name``, so one built problem serves any fixed values."""
    values = Q.values(x)
    fixed = [p.name for p in Q if not p.vary]
    for k, s in zip(fixed, inputs.array(name, (len(fixed),)) if fixed else ()):
        values[k] = s
    return values


def structure(Q):
    """What a problem built on ``Q`` depends on: its parameters and which vary."""
    return tuple((p.name, p.vary) for p in Q) if Q is not None else None


def blocks(uses, ctx, inputs, weights):
    """``{term: (weight, residuals)}`` of the active uses, in the table's order."""
    return {u.term: (getattr(weights, u.weight), TERMS[u.term](ctx, inputs)) for u in uses}


def bound_problem(key, build, ev):
    """The problem of ``key`` (built once, from the cache after) bound to
    this image's inputs."""
    prob = PROBLEMS.get(key, build)
    inp = prob.inputs
    return prob.bind(maps=evidence.maps(inp.map_names(), ev), **evidence.arrays(list(inp.arrays), ev))


def human_problem(h, stage, Q, uses, ev):
    """The bound least-squares problem of a human stage on ``Q``."""
    opts = ev.options

    def build():
        inputs = Inputs()
        x = ca.SX.sym("x", len(Q.vector()))
        ctx = TermContext(opts, human=HumanPose(h, open_values(Q, x, inputs, "fixed")))
        return LeastSquares(x, blocks(uses, ctx, inputs, opts.weights), inputs)

    ev.fixed = {"fixed": Q}
    return bound_problem((stage.name, h.fingerprint, structure(Q), opts, uses), build, ev)


# --------------------------------------------------------------------------
# the human
BONES = (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
         ("right_shoulder", "right_hip"), ("left_shoulder", "left_elbow"), ("right_shoulder", "right_elbow"),
         ("left_elbow", "left_wrist"), ("right_elbow", "right_wrist"), ("left_hip", "left_knee"),
         ("right_hip", "right_knee"), ("left_knee", "left_ankle"), ("right_knee", "right_ankle"))


def _bone_depths(kp, kp3, f):
    """Depth estimates ``f L / l`` of the bones whose two ends were detected."""
    idx = {n: i for i, n in enumerate(COCO17)}
    zs = []
    for a, b in BONES:
        i, j = idx[a], idx[b]
        if kp[i, 2] > 0 and kp[j, 2] > 0:
            l2 = np.linalg.norm(kp[i, :2] - kp[j, :2])
            if l2 > 2.0:
                zs.append(f * np.linalg.norm(kp3[i] - kp3[j]) / l2)
    return zs


def _spread_depth(kp, kp3, f):
    """Depth from the spread of the confident keypoints about their centroid
    against the upright template's (image-plane) spread of the same ones."""
    ok = kp[:, 2] > 0
    rms2 = np.sqrt(np.mean(np.sum((kp[ok, :2] - kp[ok, :2].mean(0)) ** 2, axis=1)))
    rms3 = np.sqrt(np.mean(np.sum((kp3[ok, :2] - kp3[ok, :2].mean(0)) ** 2, axis=1)))
    return f * rms3 / max(rms2, 1.0)


def torso_start(h, obs, options):
    """Pelvis position from the keypoints (or the mask).

    The depth is ``f L / l`` for the least foreshortened bones (a bone's
    image length ``l`` only shrinks when it turns away from the image plane;
    the second smallest estimate is taken, robust to one bad detection).
    With fewer than two whole bones, it comes from the spread of four or more
    confident keypoints; with fewer, from the mask's height and the
    template's (an occluded person's mask is short, so that start is far).
    """
    kp, f = obs.keypoints, obs.camera.focal
    kp3 = np.asarray(HumanPose(h, h.pose().values).keypoints, float).reshape(17, 3)
    idx = {n: i for i, n in enumerate(COCO17)}
    zs = _bone_depths(kp, kp3, f) if kp is not None else []
    det = [idx[n] for n in ("left_hip", "right_hip", "left_shoulder", "right_shoulder") if kp is not None and kp[idx[n], 2] > 0]
    confident = kp is not None and np.count_nonzero(kp[:, 2] > 0) >= 4
    if (len(zs) >= 2 and det) or confident:
        z = sorted(zs)[1] if len(zs) >= 2 else _spread_depth(kp, kp3, f)
        hips = [i for i in det if COCO17[i].endswith("hip")]
        c = kp[hips or det or list(np.flatnonzero(kp[:, 2] > 0)), :2].mean(0)
    else:
        m = obs.masks.get("human")
        if m is None or not m.any():
            return np.array([0.0, 0.0, 3.0])
        ys, xs = np.nonzero(m)
        z = f * HUMAN_HEIGHT / max(np.ptp(ys), 1.0)  # the template's height spans the mask
        c = np.array([xs.mean(), ys.mean()])
    return obs.camera.rays(c[None])[0] * z


def _solve(prob, Q, budget, info):
    lo, hi = Q.bounds()
    xv, inf = prob.solve(Q.vector(), lo, hi, budget)
    info["evaluations"] += inf["evaluations"]
    return Q.updated(xv), inf, prob.terms(xv)


def orientation_starts(h, P, obs, options, info):
    """Stage human_orient: orientation and depth from four body yaws (one
    problem, four starting points), sorted by cost."""
    stage = recipes.stage("human_orient")
    holds = conditions(obs, options, None, False)
    Q0 = free_params(P, {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz"})
    prob = human_problem(h, stage, Q0, recipes.active_terms(stage, holds, options.weights),
                         evidence.StageEvidence(obs, options, stage))
    yaws = (0.0, math.pi, 0.5 * math.pi, -0.5 * math.pi) if options.human_flip else (0.0,)
    starts = []
    for yaw in yaws:
        Q = Q0.copy()
        R = matrix_from_axis_angle([math.pi, 0, 0]) @ yaw_matrix(yaw)
        for ax, v in zip("xyz", axis_angle_from_matrix(R)):
            Q.set(f"rot_{ax}", float(v))
        Q, inf, _ = _solve(prob, Q, getattr(options, stage.budget), info)
        starts.append((inf["cost"], yaw, Q))
    starts.sort(key=lambda a: a[0])
    return starts


def fit_human(h, obs, options):
    """Stages human_orient, human_pose and human_mask; returns
    ``(params, info, term values)``."""
    t0 = time.perf_counter()
    P = h.parameters()
    for k, v in options.relaxed_pose:
        P.set(k, v)
    for ax, v in zip("xyz", torso_start(h, obs, options)):
        P.set(f"t{ax}", float(v))
    info = {"evaluations": 0}
    if obs.keypoints is None:
        info.update(success="human" in obs.masks, message="no keypoints: upright pose from the mask",
                    seconds=time.perf_counter() - t0)
        return P, info, {}
    starts = orientation_starts(h, P, obs, options, info)
    free = {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz", *joint_names(h)}
    holds = conditions(obs, options, None, False)
    best = None
    for name in ("human_pose", "human_mask"):
        stage = recipes.stage(name)
        if not all(holds(c) for c in stage.when):
            continue
        candidates = [Q for _, _, Q in starts[:2]] if stage.starts == "best_orientations" else [best[0]]
        Qs = [free_params(Q, free) for Q in candidates]
        prob = human_problem(h, stage, Qs[0], recipes.active_terms(stage, holds, options.weights),
                             evidence.StageEvidence(obs, options, stage))
        solved = [_solve(prob, Q, getattr(options, stage.budget), info) for Q in Qs]
        best = min(solved, key=lambda s: s[1]["cost"])
    Q, inf, tv = best
    restore_vary(Q, h)
    check_depth(Q, "human", options)
    info.update(success=inf["success"], message=inf["message"], seconds=time.perf_counter() - t0)
    return Q, info, tv


# --------------------------------------------------------------------------
# the object
def make_search(t, obs, options, ph):
    """The object search of stage object_search on this image."""
    from .search import ObjectSearch

    stage = recipes.stage("object_search")
    given = obs.parts if (obs.parts and options.flags.parts) else None
    labels = part_label_map(t, given) if given else None
    holds = conditions(obs, options, t, ph is not None, labels)
    uses = recipes.active_terms(stage, holds, options.weights)
    human = None
    if ph is not None:
        floor = floor_from_human(ph)[0] if any(u.term == "floor" for u in uses) else None
        human = HumanPose(h_template(), ph.values(), floor_point=floor)
    return ObjectSearch(t, obs.camera, obs.masks["object"], obs.masks.get("human"), options, uses, human,
                        hoi_statistics().get(t.name), labels)


def h_template():
    from .scene import human_template

    return human_template()


def search_starts(search, options):
    """Rotation hypotheses, each at the depth where its silhouette's area
    matches the mask's, and also at the depth of the keypoint (a watched
    object) or wrist (a held one) nearest the mask; sorted by loss."""
    from .search import initial_translation, rotation_hypotheses

    near = []
    active = {u.term for u in search.uses}
    for term, points in (("near", "keypoints"), ("contact", "wrists")):
        if term in active:
            c, ray, _ = search.mask_geometry
            pts = np.asarray(getattr(search.ctx.human, points), float)
            p = pts[np.argmin(np.linalg.norm(search.cam.project(pts) - c, axis=1))]
            near.append(ray * (p[2] / ray[2]))
    hyps = []
    for R in rotation_hypotheses(options.yaw_hypotheses, options.elevation_hypotheses):
        for start in [initial_translation(search, R), *near]:
            z = search.space.start(R, start)
            hyps.append((search.loss(z), z))
    hyps.sort(key=lambda a: a[0])
    return hyps


def refine(search, hyps, options):
    """The best hypotheses: translation and size first, then everything;
    then the IUV proxy's rounds.  Returns ``(loss, z)`` sorted."""
    sp = search.space
    coarse_steps, steps = sp.steps(options.search_steps_coarse), sp.steps(options.search_steps)
    coarse = sorted((search.optimise(z, sp.indices("translation", "depth", "log_scale"), options.search_coarse_evals,
                                     coarse_steps)[::-1] for _, z in hyps[: max(2 * options.keep_hypotheses, 4)]),
                    key=lambda a: a[0])
    full = sp.indices("rotation", "translation", "depth", "log_scale", "joints")
    refined = sorted((search.optimise(z, full, options.search_evals, steps)[::-1]
                      for _, z in coarse[: options.keep_hypotheses]), key=lambda a: a[0])
    return refined, full, steps


def proxy_rounds(search, refined, full, steps, obs, options):
    """The learned-free IUV proxy: segment the object mask along image edges,
    seeded by the best hypothesis' part layout, then refit the best two."""
    from ..observe.maps import image_edges, iuv_proxy_labels

    edges = image_edges(obs.image)
    for _ in range(options.proxy_rounds):
        search.part_labels = iuv_proxy_labels(edges, obs.masks["object"], search.render(refined[0][1]),
                                              erode_px=options.proxy_erode_px)
        cand = sorted((search.optimise(z, full, options.search_evals // 2, steps) for _, z in refined[:2]),
                      key=lambda a: a[1])
        refined = [(cand[0][1], cand[0][0])] + refined[1:]
    return refined


def fit_object(t, obs, options, ph=None):
    """Stage object_search; returns ``(params, info, search)``."""
    t0 = time.perf_counter()
    search = make_search(t, obs, options, ph)
    hyps = search_starts(search, options)
    refined, full, steps = refine(search, hyps, options)
    use_proxy = search.part_labels is None and options.flags.iuv and options.proxy_rounds > 0 and t.leaves
    if use_proxy:
        refined = proxy_rounds(search, refined, full, steps, obs, options)
    best_v, best_z = refined[0]
    P = search.space.to_params(best_z)
    check_depth(P, "object", options)
    info = {"evaluations": search.evals, "seconds": time.perf_counter() - t0, "success": True,
            "message": "", "hypotheses": len(hyps), "loss": float(best_v)}
    return P, info, search


# --------------------------------------------------------------------------
# both together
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
        human = HumanPose(h, open_values(Qh, x[no:], inputs, "fixed_human")) if Qh is not None else None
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
    holds = conditions(obs, options, t, ph is not None, labels)
    uses = recipes.active_terms(stage, holds, options.weights)
    obj_free = {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz", *(f"{t.root.name}.{a}" for a in ("sx", "sy", "sz"))}
    if not options.flags.rigid:
        obj_free |= {f"{p.name}.q" for p in t.leaves}
    Qo = free_params(po, obj_free)
    Qh = free_params(ph, {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz"}) if ph is not None else None
    ev = evidence.StageEvidence(obs, options, stage, part_labels=labels, human=ph)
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
    return bool(after <= options.joint_accept_ratio * before + options.joint_accept_slack), before, after


def run(obs, options, category, id=None):
    """Run the stage table on checked observations; returns a FitResult.

    A named failure (:class:`Diverged`: a root outside the plausible depth
    range) is a result with ``success=False`` and the reason; anything else
    is a programming error and raises.
    """
    from ..templates.template import load_template
    from .result import FitResult

    h, t = load_template("human"), load_template(category)
    result = FitResult(category=category, variant=options.variant, id=id, image=obs.image, camera=obs.camera)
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
