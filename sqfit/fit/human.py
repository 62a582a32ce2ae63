"""The human's stages: orientation and depth from four body yaws, every
joint under a strong prior, then the human mask (stages ``human_orient``,
``human_pose`` and ``human_mask`` of :data:`sqfit.fit.recipes.STAGES`)."""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from ..geometry.constants import HUMAN_HEIGHT
from ..geometry.placement import yaw as yaw_matrix
from ..geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle
from ..templates.human import COCO17
from ..templates.postures import posture
from . import evidence, recipes
from .context import HumanPose, TermContext
from .evidence import conditions
from .failures import check_depth
from .assembly import blocks, bound_problem, free_params, open_values, restore_vary, structure
from .problem import Inputs, LeastSquares
from .terms.priors import joint_names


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


def in_posture(Q, h, name):
    """A copy of ``Q`` with every joint angle at the posture ``name``'s."""
    R = Q.copy()
    names = joint_names(h)
    for k, v in zip(names, posture(name).mean(names)):
        R.set(k, v, clip=True)
    return R


def pose_stage(h, obs, options, stage, uses, candidates, info, object_up=None):
    """Stage human_pose (or upright_pose, with the object's ``object_up``):
    each candidate ``Q`` (the best orientations) in each of
    ``options.postures``, the prior at that posture; every pair is solved
    ``posture_screen_nfev`` evaluations, the best two are finished.
    Returns ``(posture, (Q, info, term values))`` of the lowest cost."""
    problems = {name: posture_problem(h, obs, options, stage, uses, candidates[0], name, object_up)
                for name in options.postures}
    pairs = [(name, in_posture(Q, h, name)) for Q in candidates for name in options.postures]

    def cost(s):  # another posture than the first must beat it by posture_margin
        return s[1][1]["cost"] * (1.0 if s[0] == options.postures[0] else 1.0 + options.posture_margin)

    if len(pairs) > 2:
        screened = sorted(((name, _solve(problems[name], Q, options.posture_screen_nfev, info)) for name, Q in pairs),
                          key=cost)
        pairs = [(name, s[0]) for name, s in screened[:2]]
    solved = [(name, _solve(problems[name], Q, getattr(options, stage.budget), info)) for name, Q in pairs]
    return min(solved, key=cost)


def posture_problem(h, obs, options, stage, uses, Q, name, object_up=None):
    """The problem of a human ``stage`` on ``Q`` with the pose prior at the
    posture ``name`` (and the object's up axis ``object_up``, stage
    upright_pose and upright_mask)."""
    return human_problem(h, stage, Q, uses, evidence.StageEvidence(obs, options, stage, posture=name,
                                                                   object_up=object_up))


def human_mask_share(h, P, obs):
    """The human mask's area over the area of the body that ``P`` renders
    (fast renderer): near 1 for a mask that matches the keypoints' body, far
    below for a mask that lost most of the person (or a person mostly
    hidden).  None without a human mask, or with the body outside the
    image."""
    from ..render.fast import render_masks
    from ..render.scene import INSTANCE_IDS

    if "human" not in obs.masks:
        return None
    prims = list(h.pose_values(P.values()).primitives.values())
    body = render_masks([(INSTANCE_IDS["human"], prims)], obs.camera).get("human")
    n = 0 if body is None else np.count_nonzero(body)
    return float(np.count_nonzero(obs.masks["human"]) / n) if n else None


def _stage_conditions(h, stage, best, obs, options, info, object_up=None):
    """The table's conditions for a human stage; before a mask stage, with
    the human mask's share of the body fitted so far (recorded in ``info``
    with whether the stage runs)."""
    if "human_mask_agrees" not in stage.when or best is None:
        return conditions(obs, options, None, False, object_up=object_up)
    share = info["human_mask_share"] = human_mask_share(h, best[0], obs)
    holds = conditions(obs, options, None, False, human_mask_share=share, object_up=object_up)
    info["human_mask_stage"] = all(holds(c) for c in stage.when)
    return holds


#: Stage conditions that the pipeline checks before the person's stages
#: run again (:func:`upright_human`), not the stages themselves.
_FITTED = ("human", "object_mask", "stands_on_floor", "object_optimised")


def fit_human(h, obs, options):
    """Stages human_orient, human_pose and human_mask; returns
    ``(params, info, term values)``; ``info["posture"]`` names the pose
    prior's posture the fit kept."""
    t0 = time.perf_counter()
    P = in_posture(h.parameters(), h, "standing")
    for ax, v in zip("xyz", torso_start(h, obs, options)):
        P.set(f"t{ax}", float(v))
    info = {"evaluations": 0, "posture": "standing"}
    if obs.keypoints is None:
        info.update(success="human" in obs.masks, message="no keypoints: upright pose from the mask",
                    seconds=time.perf_counter() - t0)
        return P, info, {}
    starts = orientation_starts(h, P, obs, options, info)
    (Q, inf, tv), _ = _body_stages(h, obs, options, info, [Q for _, _, Q in starts[:2]])
    check_depth(Q, "human", options)
    info.update(success=inf["success"], message=inf["message"], seconds=time.perf_counter() - t0)
    return Q, info, tv


def _body_stages(h, obs, options, info, starts, posture=None, object_up=None, names=("human_pose", "human_mask")):
    """Stages ``names`` (human_pose and human_mask, or upright_pose and
    upright_mask with ``object_up``) from the parameter sets ``starts``: the
    posture screen (:func:`pose_stage`), or with ``posture`` given, that
    posture's prior from the first start.  Returns ``((Q, info, term
    values), last)``, ``last`` the ``(stage, term uses)`` of the last stage
    run."""
    free = {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz", *joint_names(h)}
    best = last = None
    if posture is not None:
        info["posture"] = posture
    for name in names:
        stage = recipes.stage(name)
        holds = _stage_conditions(h, stage, best, obs, options, info, object_up)
        if not all(holds(c) for c in stage.when if c not in _FITTED):
            continue
        uses = recipes.active_terms(stage, holds, options.weights)
        last = (stage, uses)
        if stage.starts in ("best_orientations", "upright") and posture is None:
            info["posture"], best = pose_stage(h, obs, options, stage, uses, [free_params(Q, free) for Q in starts],
                                               info, object_up)
            continue
        Q = free_params(starts[0] if best is None else best[0], free)
        best = _solve(posture_problem(h, obs, options, stage, uses, Q, info["posture"], object_up), Q,
                      getattr(options, stage.budget), info)
    restore_vary(best[0], h)
    return best, last


def refine_human(h, obs, options, P, posture):
    """Stages human_pose and human_mask started at the parameters ``P``
    with the pose prior at ``posture`` (no orientation starts, no posture
    screen): where the person's own evidence settles from a given pose, the
    truth's for instance (``benchmarks/human_from_truth.py``).  Returns
    ``(params, info)``; ``obs`` must hold keypoints."""
    if obs.keypoints is None:
        raise ValueError("obs must hold keypoints: the person's stages fit them")
    info = {"evaluations": 0}
    (Q, inf, _), _ = _body_stages(h, obs, options, info, [P], posture=posture)
    info.update(success=inf["success"], message=inf["message"])
    return Q, info


def turned_up(Q, up):
    """A copy of ``Q`` turned about its root (the pelvis) by the smallest
    rotation that takes its up axis to the unit vector ``up``."""
    from .context import root_matrix

    R = root_matrix(Q.values())
    axis = np.cross(R[:, 1], up)
    s = float(np.linalg.norm(axis))
    out = Q.copy()
    if s > 1e-9:
        R = matrix_from_axis_angle(axis / s * math.atan2(s, float(R[:, 1] @ up))) @ R
        for ax, v in zip("xyz", axis_angle_from_matrix(R)):
            out.set(f"rot_{ax}", float(v))
    return out


def upright_human(h, obs, options, P, posture_before, up):
    """Stages upright_pose and upright_mask: the person ``P`` (fitted in
    ``posture_before``) again, turned about the pelvis to the unit vector
    ``up`` (a floor-standing object's up axis, camera frame) and drawn
    toward it by the term ``up_to_object``, through the posture screen.
    Returns ``(params, info, term values)``; ``info["kept"]`` says whether
    its cost is lower than ``P``'s on the last stage's problem
    (``info["cost_before"]``), the person and the object standing on one
    floor being the premise of both; ``info["terms"]`` and
    ``info["terms_before"]`` hold that problem's term values for each."""
    t0 = time.perf_counter()
    up = np.asarray(up, float) / np.linalg.norm(up)
    Q0 = free_params(P, {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz", *joint_names(h)})
    info = {"evaluations": 0}
    (Q, inf, tv), (stage, uses) = _body_stages(h, obs, options, info, [turned_up(Q0, up)], object_up=up,
                                               names=("upright_pose", "upright_mask"))
    before = posture_problem(h, obs, options, stage, uses, Q0, posture_before, up)
    terms_before = before.terms(Q0.vector())
    info["cost_before"] = float(sum(terms_before.values()))
    info["cost"] = float(sum(tv.values()))
    info["terms_before"] = {k: float(v) for k, v in terms_before.items()}
    info["terms"] = {k: float(v) for k, v in tv.items()}
    info.update(posture_before=posture_before, kept=info["cost"] < info["cost_before"], success=inf["success"],
                seconds=time.perf_counter() - t0)
    return Q, info, tv
