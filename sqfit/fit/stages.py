"""The fitting stages: human, object, then both together.

- Human (SMPLify-style, CasADi least squares): global orientation and depth
  from the keypoints with the limbs held, from four body yaws (so the
  180-degree flipped orientation is tried); then every joint with a strong
  pose prior; then with the human mask's silhouette term and a weaker prior.
  Metric scale comes from the 1.75 m body.
- Object (NLopt on the fast renderer, :mod:`sqfit.fit.search`): rotation
  hypotheses about the up axis at a few camera elevations, translation and
  size for each, the best few refined over rotation, translation, size and
  joint values; part masks or the IUV proxy enter here.
- Joint (CasADi least squares): object pose, size and joints with the human's
  root, under silhouette, contour coverage, part, keypoint, scale-prior, HOI
  and interpenetration terms.
"""

from __future__ import annotations

import json
import math
import time
from functools import lru_cache
from importlib import resources

import casadi as ca
import numpy as np

from ..observe import maps as evidence
from ..geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle
from ..geometry.placement import yaw as yaw_matrix
from ..templates.human import COCO17
from . import terms
from .problem import PROBLEMS, Inputs, LeastSquares
from .search import ObjectSearch, initial_translation, rotation_hypotheses

RELAXED = {"left_upper_arm.rz": -1.3, "right_upper_arm.rz": 1.3}
PRIOR_STD = 1.0  # radians: the prior's spread, scaled by the stage weight


@lru_cache(maxsize=1)
def hoi_statistics():
    """Expected HOI directions per category, from the synthetic train split
    (tools/make_hoi_stats.py)."""
    f = resources.files("sqfit.fit").joinpath("data", "hoi_stats.json")
    return json.loads(f.read_text()) if f.is_file() else {}


#: Depth range (metres) of a plausible fit: in front of the camera and no
#: farther than any scene sqfit is meant for.  A solve that ends outside it
#: has diverged and the fit is reported as failed.
DEPTH_RANGE = (0.3, 50.0)


class Diverged(RuntimeError):
    """A stage's solution left the plausible depth range."""


def check_depth(P, what):
    z = P["tz"].value
    if not DEPTH_RANGE[0] <= z <= DEPTH_RANGE[1]:
        raise Diverged(f"{what} depth diverged to {z:.1f} m (plausible: {DEPTH_RANGE[0]}-{DEPTH_RANGE[1]} m)")


def _subset_problem(P, free_names):
    Q = P.copy()
    for p in list(Q):
        Q.set(p.name, vary=p.name in free_names and p.max > p.min)
    return Q


# --------------------------------------------------------------------------
# human
BONES = (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
         ("right_shoulder", "right_hip"), ("left_shoulder", "left_elbow"), ("right_shoulder", "right_elbow"),
         ("left_elbow", "left_wrist"), ("right_elbow", "right_wrist"), ("left_hip", "left_knee"),
         ("right_hip", "right_knee"), ("left_knee", "left_ankle"), ("right_knee", "right_ankle"))


def _torso_init(h, obs):
    """Pelvis position from the keypoints (or the mask): the depth is
    ``f L / l`` for the least foreshortened bones (a bone's image length
    ``l`` only shrinks when it turns away from the image plane; the second
    smallest estimate is taken, robust to one bad detection)."""
    kp = obs.keypoints
    f = obs.camera.focal
    idx = {n: i for i, n in enumerate(COCO17)}
    kp3 = np.asarray(terms.human_keypoints_3d(h, h.pose().values), float).reshape(17, 3)
    zs = []
    if kp is not None:
        for a, b in BONES:
            i, j = idx[a], idx[b]
            if kp[i, 2] > 0 and kp[j, 2] > 0:
                l2 = np.linalg.norm(kp[i, :2] - kp[j, :2])
                if l2 > 2.0:
                    zs.append(f * np.linalg.norm(kp3[i] - kp3[j]) / l2)
    torso = [idx[n] for n in ("left_hip", "right_hip", "left_shoulder", "right_shoulder")]
    det = [i for i in torso if kp is not None and kp[i, 2] > 0]
    if len(zs) >= 2 and det:
        z = sorted(zs)[1]
        hips = [i for i in det if COCO17[i].endswith("hip")]
        c = kp[hips or det, :2].mean(0)
    else:
        m = obs.masks.get("human")
        if m is None or not m.any():
            return np.array([0.0, 0.0, 3.0])
        ys, xs = np.nonzero(m)
        z = f * 1.6 / max(np.ptp(ys), 1.0)
        c = np.array([xs.mean(), ys.mean()])
    return obs.camera.rays(c[None])[0] * z


def _root_matrix(values):
    """The root rotation of named (symbolic) values."""
    return matrix_from_axis_angle(ca.vertcat(values["rot_x"], values["rot_y"], values["rot_z"]))


def stands_on_floor(t):
    """True for an object that stands on the person's floor (it has a support
    height and is not carried)."""
    return t.data.get("support_height") is not None and t.interaction != "hold"


def _restore_vary(Q, template):
    """Give ``Q`` the template's free/fixed flags again (after a stage that
    freed only some parameters)."""
    default = template.parameters()
    for p in list(Q):
        Q.set(p.name, vary=default[p.name].vary)


def _open(Q, x, inputs, name):
    """Named values of ``Q``: the varying ones from ``x``, the fixed ones
    from the input ``name``, so one built problem serves any fixed values."""
    values = Q.values(x)
    fixed = [p.name for p in Q if not p.vary]
    if fixed:
        for k, s in zip(fixed, inputs.array(name, (len(fixed),))):
            values[k] = s
    return values


def _fixed(Q):
    """The values ``_open`` reads from its input."""
    return np.array([p.value for p in Q if not p.vary], float)


def _structure(Q):
    """What a problem built on ``Q`` depends on: its parameters and which vary."""
    return tuple((p.name, p.vary) for p in Q)


def _camera_inputs(inputs):
    """Intrinsics and the pixel unit (pixel residuals are measured at 256 px)."""
    return inputs.array("K", (3, 3)), inputs.array("px", (1,))[0]


def _camera_values(obs):
    return {"K": obs.camera.K, "px": [1.0 / obs.scale]}


def _keypoint_block(points3d, inputs, K, px, name="keypoints"):
    """Keypoint residuals of ``points3d`` against the detections given as the
    input ``name`` (one x, y, confidence row per point) at the scale
    ``name + "_sigma"``, times ``px``."""
    kp = inputs.array(name, (len(points3d), 3))
    sigma = inputs.array(f"{name}_sigma", (1,))[0]
    return [r * px for r in terms.keypoint_residuals(points3d, K, kp, sigma)]


#: Contour points of the coverage terms (fixed-size inputs, padded): the
#: human's term is the costliest Jacobian of a fit (every point against
#: every sample), so it takes fewer.
N_CONTOUR = {"human": 16, "object": 32}


def _contour_inputs(inputs, name, n):
    return inputs.array(name, (n, 2)), inputs.array(f"{name}_valid", (n,))


def _contour_values(points, name, n):
    pts = np.zeros((n, 2))
    valid = np.zeros(n)
    k = min(len(points), n)
    pts[:k], valid[:k] = points[:k], 1.0
    return {name: pts, f"{name}_valid": valid}


def fit_human(h, obs, opts):
    """Fit the human; returns ``(params, info, term values)``."""
    t0 = time.perf_counter()
    w = opts.weights
    sigma = w.keypoint_sigma_px * obs.scale
    P = h.parameters()
    for k, v in RELAXED.items():
        P.set(k, v)
    t_init = _torso_init(h, obs)
    for ax, v in zip("xyz", t_init):
        P.set(f"t{ax}", float(v))
    joint_names = [p.name for p in P if p.vary and p.name.endswith((".rx", ".ry", ".rz"))]
    prior_mean = [RELAXED.get(n, 0.0) for n in joint_names]
    info = {"evaluations": 0}
    mask = obs.masks.get("human")
    kp = obs.keypoints if obs.keypoints is not None and np.any(obs.keypoints[:, 2] > 0) else None
    if kp is None:
        # no keypoints: an upright person on the mask, facing the camera
        info.update(success=mask is not None and mask.any(), message="no keypoints: upright pose from the mask",
                    seconds=time.perf_counter() - t0)
        return P, info, {}
    cam = _camera_values(obs)

    def prior_block(values):
        return terms.pose_prior_residuals(values, joint_names, prior_mean, [PRIOR_STD] * len(joint_names))

    def problem(stage, Q, blocks_fn, extra=()):
        """The built problem of a stage on ``Q`` (from the cache when built before)."""
        def build():
            inputs = Inputs()
            x = ca.SX.sym("x", len(Q.vector()))
            values = _open(Q, x, inputs, "fixed")
            K, px = _camera_inputs(inputs)
            return LeastSquares(x, blocks_fn(values, inputs, K, px), inputs)

        return PROBLEMS.get(("human", stage, h.fingerprint, _structure(Q), w, *extra), build)

    # stage A: orientation and depth, limbs held, from four body yaws (one
    # problem, four starting points)
    starts = []
    wide = 4.0 * sigma
    yaws = (0.0, math.pi, 0.5 * math.pi, -0.5 * math.pi) if opts.human_flip else (0.0,)
    rigid_kp = [i for i, n in enumerate(COCO17) if n.endswith(("shoulder", "hip", "eye", "ear")) or n == "nose"]
    QA = _subset_problem(P, {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz"})
    probA = problem("A", QA, lambda v, inp, K, px: {
        "keypoints": (w.keypoints, _keypoint_block(terms.human_keypoints_3d(h, v), inp, K, px))})
    probA = probA.bind(**cam, fixed=_fixed(QA), keypoints=np.where(np.isin(np.arange(17), rigid_kp)[:, None], kp, 0.0),
                       keypoints_sigma=[wide])
    loA, hiA = QA.bounds()
    for yaw in yaws:
        Q = QA.copy()
        R = matrix_from_axis_angle([math.pi, 0, 0]) @ yaw_matrix(yaw)
        for ax, v in zip("xyz", axis_angle_from_matrix(R)):
            Q.set(f"rot_{ax}", float(v))
        xv, inf = probA.solve(Q.vector(), loA, hiA, 30)
        info["evaluations"] += inf["evaluations"]
        starts.append((inf["cost"], yaw, Q.updated(xv)))
    starts.sort(key=lambda a: a[0])
    # stage B: all joints, strong prior, a wide robust scale; the two best
    # orientations compete and the better fit is kept
    free = {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz", *joint_names}
    best = None
    QB = _subset_problem(starts[0][2], free)
    probB = problem("B", QB, lambda v, inp, K, px: {
        "keypoints": (w.keypoints, _keypoint_block(terms.human_keypoints_3d(h, v), inp, K, px)),
        "pose_prior": (4 * w.human_pose_prior, prior_block(v))})
    probB = probB.bind(**cam, fixed=_fixed(QB), keypoints=kp, keypoints_sigma=[wide])
    loB, hiB = QB.bounds()
    for _, yaw, Q in starts[:2]:  # one problem, two starting points
        Q = _subset_problem(Q, free)
        xv, inf = probB.solve(Q.vector(), loB, hiB, opts.max_nfev)
        info["evaluations"] += inf["evaluations"]
        if best is None or inf["cost"] < best[1]["cost"]:
            best = (Q.updated(xv), inf, yaw, probB.terms(xv))
    Q, inf, info["yaw_start"], tv = best
    # stage C: with the silhouette, weaker prior
    if mask is not None and mask.any() and w.human_silhouette > 0:
        # occlusion-aware: human samples over the object mask may be hidden there
        allowed = mask | obs.masks["object"] if "object" in obs.masks else mask
        # the silhouette alone would favour a person too small for the mask
        # (every sample inside it): the coverage of the mask's contour
        # (away from the object, which may hide the person) balances it
        contour = evidence.contour_points(mask, obs.masks.get("object"), n=N_CONTOUR["human"])
        coverage = bool(len(contour)) and w.human_coverage > 0

        def blocks_c(v, inp, K, px):
            samples = terms.primitive_samples(h.pose_values(v).raw)
            out = {"keypoints": (w.keypoints, _keypoint_block(terms.human_keypoints_3d(h, v), inp, K, px)),
                   "pose_prior": (w.human_pose_prior, prior_block(v)),
                   "human_silhouette": (w.human_silhouette, terms.silhouette_residuals(
                       samples, K, inp.map("allowed"), w.silhouette_sigma_px))}
            if coverage:
                pts, valid = _contour_inputs(inp, "contour", N_CONTOUR["human"])
                out["human_coverage"] = (w.human_coverage, [r * px for r in terms.coverage_residuals(
                    pts, samples, K, valid=valid)])
            return out

        probC = problem("C", Q, blocks_c, (coverage,))
        probC = probC.bind(maps={"allowed": evidence.outside_distance(allowed) / obs.scale}, **cam, fixed=_fixed(Q),
                           keypoints=kp, keypoints_sigma=[sigma],
                           **(_contour_values(contour, "contour", N_CONTOUR["human"]) if coverage else {}))
        lo, hi = Q.bounds()
        xv, inf = probC.solve(Q.vector(), lo, hi, opts.max_nfev)
        info["evaluations"] += inf["evaluations"]
        Q, tv = Q.updated(xv), probC.terms(xv)
    _restore_vary(Q, h)
    check_depth(Q, "human")
    info.update(success=inf["success"], message=inf["message"], seconds=time.perf_counter() - t0)
    return Q, info, tv


# --------------------------------------------------------------------------
# object
def floor_from_human(ph):
    """A point on the floor and the up direction (camera frame) from a fitted
    human: the floor is level with the lowest point of the feet."""
    h = _human_template()
    m = h.pose(ph)
    R = matrix_from_axis_angle([ph[f"rot_{a}"].value for a in "xyz"])
    up = R @ np.array([0.0, 1.0, 0.0])
    pts = np.vstack([m.primitives[n].surface(terms.SAMPLE_ETA, terms.SAMPLE_OMEGA) for n in ("left_foot", "right_foot")])
    return pts[np.argmin(pts @ up)], up


WRISTS = (COCO17.index("left_wrist"), COCO17.index("right_wrist"))


#: Near: an object of a non-contact category (the person watches it) lies
#: within this many times its training scenes' median wrist-to-surface
#: distance of the nearest keypoint (the statistics keep only the median;
#: the watched laptops of the benchmark stand 0.7-1.6 m from the person,
#: median 0.92 m to the wrist).
NEAR_FACTOR = 2.0


def near_radius(stats):
    """The radius (metres) of the near term for a category's HOI statistics."""
    return NEAR_FACTOR * float(stats["wrist_to_surface_m"])


def keypoints_from_human(ph):
    """The fitted human's 17 keypoints (17, 3), camera frame."""
    return np.asarray(terms.human_keypoints_3d(_human_template(), ph.values()), float).reshape(17, 3)


def wrists_from_human(ph):
    """The fitted human's two wrists (2, 3), camera frame."""
    return keypoints_from_human(ph)[list(WRISTS)]


@lru_cache(maxsize=1)
def _human_template():
    from ..templates.template import load_template

    return load_template("human")


def part_label_map(template, part_masks):
    """Label image (template part index + 1) from ``{part: mask}``."""
    lab = None
    for i, p in enumerate(template.parts):
        m = part_masks.get(p.name)
        if m is None:
            continue
        if lab is None:
            lab = np.zeros(m.shape, np.int32)
        lab[np.asarray(m, bool)] = i + 1
    return lab


def fit_object(t, obs, opts, human_params=None):
    """Search and refine the object; returns ``(params, info, search)``.

    With the human fitted and HOI in use, the expected direction of the
    object's front seen from the person (training statistics) weighs against
    the front/back flip."""
    t0 = time.perf_counter()
    given = obs.parts if (obs.parts and opts.use_parts) else None
    labels = part_label_map(t, given) if given else None
    search = ObjectSearch(t, obs.camera, obs.masks["object"], obs.masks.get("human"), labels, opts.weights,
                          rigid=opts.rigid, scale_prior=opts.weights.scale_prior)
    stats = hoi_statistics().get(t.name)
    if human_params is not None and opts.use_hoi and stats and opts.weights.hoi > 0:
        Rh = matrix_from_axis_angle([human_params[f"rot_{a}"].value for a in "xyz"])
        search.front_prior = (Rh, np.asarray(stats["front_in_human"]), 0.1 * opts.weights.hoi)
    if human_params is not None and opts.use_hoi and stats and stats.get("contact") and opts.weights.contact > 0:
        search.contact_prior = (wrists_from_human(human_params), opts.weights.contact)
    if human_params is not None and opts.use_hoi and stats and not stats.get("contact") and opts.weights.contact > 0:
        search.near_prior = (keypoints_from_human(human_params), near_radius(stats), opts.weights.contact)
    sup = t.data.get("support_height")
    if human_params is not None and stands_on_floor(t) and opts.weights.floor > 0:
        search.floor_prior = (*floor_from_human(human_params), float(sup),
                              float(np.abs(t.root.matrix @ t.root.size)[1]), opts.weights.floor)
    edges = evidence.image_edges(obs.image) if (labels is None and opts.use_iuv) else None
    hyps = []
    hand_starts = []
    # an object the person attends to is near them (at the depth of the
    # keypoint nearest the mask), a held one at the depth of the hand: start
    # there too
    for prior in (search.near_prior, search.contact_prior):
        if prior is not None:
            c, ray, _ = search.mask_geometry
            pts = prior[0]
            near = pts[np.argmin(np.linalg.norm(obs.camera.project(pts) - c, axis=1))]
            hand_starts.append(ray * (near[2] / ray[2]))
    for R in rotation_hypotheses(opts.yaw_hypotheses, opts.elevation_hypotheses):
        for start in [initial_translation(search, R), *hand_starts]:
            z = search.initial_z(R, start)
            hyps.append((search.loss(z), z))
    hyps.sort(key=lambda a: a[0])
    n_leaves = len(t.leaves)
    coarse = []
    for _, z in hyps[: max(2 * opts.keep_hypotheses, 4)]:
        zt, v = search.optimise(z, [3, 4, 5, 6, 7, 8], 40, step=np.r_[[0.1] * 3, [0.05, 0.05, 0.2], [0.1] * 3, [0.2] * n_leaves])
        coarse.append((v, zt))
    coarse.sort(key=lambda a: a[0])
    full = list(range(9 + n_leaves))
    step = np.r_[[0.15] * 3, [0.03, 0.03, 0.1], [0.1] * 3, [0.3] * n_leaves]
    refined = []
    for _, z in coarse[: opts.keep_hypotheses]:
        zt, v = search.optimise(z, full, opts.search_evals, step=step)
        refined.append((v, zt))
    refined.sort(key=lambda a: a[0])
    best_v, best_z = refined[0]
    if edges is not None and opts.proxy_rounds > 0 and n_leaves > 0:
        # IUV proxy: segment the object mask along image edges, seeded by the
        # current hypothesis' part layout, then refit the parts against it
        for _ in range(opts.proxy_rounds):
            expected = search.render(best_z)
            search.part_labels = evidence.iuv_proxy_labels(edges, obs.masks["object"], expected)
            cand = [search.optimise(z, full, opts.search_evals // 2, step=step) for _, z in refined[:2]]
            cand.sort(key=lambda a: a[1])
            best_z, best_v = cand[0]
            refined = [(best_v, best_z)] + refined[1:]
    P = search.params(best_z)
    check_depth(P, "object")
    info = {"evaluations": search.evals, "seconds": time.perf_counter() - t0, "success": True,
            "message": "", "hypotheses": len(hyps), "loss": float(best_v)}
    return P, info, search


# --------------------------------------------------------------------------
# joint
#: Joint stage: the human's root stays this near its own stage's solution
#: (a fraction of its depth for the translation, radians for the rotation
#: vector), so that the object's terms refine the person but cannot drag it
#: away from its keypoints (unbounded, a diverged root went to 135 m).
NEAR_ROOT_DEPTH_FRACTION = 0.1
NEAR_ROOT_RAD = 0.35


def _near_root(Q):
    """Bounds of ``Q``'s varying root parameters near their current values."""
    lo, hi = Q.bounds()
    z = abs(Q["tz"].value)
    for k, p in enumerate(q for q in Q if q.vary):
        r = NEAR_ROOT_DEPTH_FRACTION * z + 0.05 if p.name in ("tx", "ty", "tz") else NEAR_ROOT_RAD
        lo[k], hi[k] = max(lo[k], p.value - r), min(hi[k], p.value + r)
    return lo, hi


def fit_joint(h, ph, t, po, obs, opts, search):
    """Refine object pose, size and joints together with the human's root."""
    t0 = time.perf_counter()
    w = opts.weights
    hum = obs.masks.get("human")
    allowed = obs.masks["object"] | (hum if hum is not None else False)
    contour = evidence.contour_points(obs.masks["object"], hum, n=N_CONTOUR["object"])
    obj_free = {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz", *(f"{t.root.name}.{a}" for a in ("sx", "sy", "sz"))}
    if not opts.rigid:
        obj_free |= {f"{p.name}.q" for p in t.leaves}
    Qo = _subset_problem(po, obj_free)
    human_free = {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz"} if ph is not None else set()
    Qh = _subset_problem(ph, human_free) if ph is not None else None
    no, nh = len(Qo.vector()), (len(Qh.vector()) if Qh is not None else 0)
    labels = search.part_labels if search is not None else None
    stats = hoi_statistics().get(t.name)
    sup = t.data.get("support_height")
    # what the problem's structure depends on (the rest are its inputs)
    use = {
        "coverage": bool(len(contour)),
        "parts": labels is not None and w.parts > 0 and opts.use_parts,
        "floor": Qh is not None and stands_on_floor(t) and w.floor_joint > 0,
        "shared_up": Qh is not None and stands_on_floor(t) and w.shared_up > 0,
        "level": w.level_camera > 0,
        "keypoints": Qh is not None and obs.keypoints is not None,
        "hoi": Qh is not None and opts.use_hoi and bool(stats) and w.hoi > 0,
        "object_keypoints": opts.use_object_keypoints and obs.object_keypoints is not None,
    }
    use["contact"] = use["hoi"] and bool(stats.get("contact")) and w.contact_joint > 0
    use["near"] = (Qh is not None and opts.use_hoi and bool(stats) and not stats.get("contact")
                   and w.reach_joint > 0)
    use["interpenetration"] = Qh is not None and w.interpenetration > 0

    def build():
        inputs = Inputs()
        x = ca.SX.sym("x", no + nh)
        K, px = _camera_inputs(inputs)
        vo = _open(Qo, x[:no], inputs, "fixed_object")
        # leaves keep the root's size in the search; let them follow it here too
        for p in t.leaves:
            for a in ("sx", "sy", "sz"):
                vo[f"{p.name}.{a}"] = vo[f"{t.root.name}.{a}"]
        raw_o = t.pose_values(vo).raw
        samples_o = terms.primitive_samples(raw_o)
        blocks = {"object_silhouette": (w.object_silhouette,
                                        terms.silhouette_residuals(samples_o, K, inputs.map("allowed")))}
        if use["coverage"]:
            pts, valid = _contour_inputs(inputs, "contour", N_CONTOUR["object"])
            blocks["object_coverage"] = (w.object_coverage * 0.05, [r * px for r in terms.coverage_residuals(
                pts, samples_o, K, valid=valid)])
        if use["parts"]:
            pres = []
            for i in range(len(t.parts)):
                pres += terms.silhouette_residuals([samples_o[i]], K, inputs.map(f"part{i}"))
            blocks["parts"] = (w.parts * 0.05, pres)
        blocks["scale_prior"] = (w.scale_prior * 10.0, terms.scale_prior_residuals(
            [ca.log(vo[f"{t.root.name}.{a}"]) for a in ("sx", "sy", "sz")]))
        R_o = _root_matrix(vo)
        if use["level"] and stands_on_floor(t):
            blocks["object_level"] = (w.level_camera, terms.level_residuals(R_o))
        if Qh is not None:
            vh = _open(Qh, x[no:], inputs, "fixed_human")
            kp3 = terms.human_keypoints_3d(h, vh)
            R_h = _root_matrix(vh)
            if use["level"]:
                blocks["level"] = (w.level_camera, terms.level_residuals(R_h))
            if use["shared_up"]:
                blocks["shared_up"] = (w.shared_up, terms.shared_up_residuals(R_h, R_o))
            if use["floor"]:
                # the root's height above the floor under the person's feet;
                # the floor moves with the person's root (its point is given
                # in the root's frame)
                local = inputs.array("floor_local", (3,))
                t_h = ca.vertcat(vh["tx"], vh["ty"], vh["tz"])
                p0 = t_h + R_h @ ca.vertcat(*local)
                a_y = float(np.abs(t.root.matrix @ t.root.size)[1])
                h_exp = float(sup) + a_y * (vo[f"{t.root.name}.sy"] - 1.0)
                blocks["floor"] = (w.floor_joint, terms.floor_residuals(
                    [vo[f"t{a}"] for a in "xyz"], [R_h[k, 1] for k in range(3)], [R_o[k, 1] for k in range(3)],
                    [p0[k] for k in range(3)], h_exp))
            if use["keypoints"]:
                blocks["keypoints"] = (w.keypoints, _keypoint_block(kp3, inputs, K, px))
            if use["hoi"]:
                centres = terms.object_part_centres(t, vo)
                gate = (np.asarray(stats["distance"]) < stats["gate_m"]).astype(float)
                blocks["hoi"] = (w.hoi, terms.hoi_residuals(kp3, centres, R_o, stats["direction"], gate))
            if use["contact"]:
                wr = [kp3[i] for i in WRISTS]
                d = terms.contact_distance(wr, raw_o)
                blocks["contact"] = (w.contact_joint, terms.contact_residuals(wr, raw_o, distance=d))
                blocks["reach"] = (w.reach_joint, terms.reach_residuals(wr, raw_o, distance=d))
            if use["near"]:
                blocks["near"] = (w.reach_joint, terms.reach_residuals(kp3, raw_o, reach=near_radius(stats)))
            if use["interpenetration"]:
                raw_h = h.pose_values(vh).raw
                blocks["interpenetration"] = (w.interpenetration, terms.interpenetration_residuals(
                    terms.primitive_samples(raw_o, coarse=True), raw_h) + terms.interpenetration_residuals(
                    terms.primitive_samples(raw_h, coarse=True), raw_o))
        if use["object_keypoints"]:
            blocks["object_keypoints"] = (max(w.object_keypoints, 1.0), _keypoint_block(
                terms.object_part_centres(t, vo), inputs, K, 1.0, "object_keypoints"))
        return LeastSquares(x, blocks, inputs)

    key = ("joint", t.fingerprint, h.fingerprint, _structure(Qo), _structure(Qh) if Qh is not None else None, w,
           tuple(sorted(use.items())))
    maps = {"allowed": evidence.outside_distance(allowed) / obs.scale}
    values = {**_camera_values(obs), "fixed_object": _fixed(Qo)}
    if use["coverage"]:
        values.update(_contour_values(contour, "contour", N_CONTOUR["object"]))
    if use["parts"]:
        for i in range(len(t.parts)):
            region = labels == i + 1
            # a part the labels do not show costs nothing (a zero map)
            maps[f"part{i}"] = (evidence.outside_distance(region | (hum if hum is not None else False)) / obs.scale
                                if region.any() else np.zeros(labels.shape))
    if use["floor"]:
        p0, _ = floor_from_human(ph)
        R_h0 = matrix_from_axis_angle([ph[f"rot_{a}"].value for a in "xyz"])
        values["floor_local"] = R_h0.T @ (p0 - np.array([ph[f"t{a}"].value for a in "xyz"]))
    if Qh is not None:
        values["fixed_human"] = _fixed(Qh)
    if use["keypoints"]:
        values.update(keypoints=obs.keypoints, keypoints_sigma=[w.keypoint_sigma_px * obs.scale])
    if use["object_keypoints"]:
        values.update(object_keypoints=obs.object_keypoints, object_keypoints_sigma=[w.keypoint_sigma_px * obs.scale])
    prob = PROBLEMS.get(key, build).bind(maps=maps, **values)
    lo_h, hi_h = _near_root(Qh) if Qh is not None else ([], [])
    lo = np.r_[Qo.bounds()[0], lo_h]
    hi = np.r_[Qo.bounds()[1], hi_h]
    x0 = np.r_[Qo.vector(), Qh.vector() if Qh is not None else []]
    before = prob.terms(x0)
    xv, inf = prob.solve(x0, lo, hi, opts.max_nfev)
    po2 = Qo.updated(xv[:no])
    for p in t.leaves:
        for a in ("sx", "sy", "sz"):
            po2.set(f"{p.name}.{a}", po2[f"{t.root.name}.{a}"].value, clip=True)
    ph2 = Qh.updated(xv[no:]) if Qh is not None else None
    if ph2 is not None:
        _restore_vary(ph2, h)
    _restore_vary(po2, t)
    check_depth(po2, "object (joint stage)")
    if ph2 is not None:
        check_depth(ph2, "human (joint stage)")
    info = {"evaluations": inf["evaluations"], "seconds": time.perf_counter() - t0, "success": inf["success"],
            "message": inf["message"], "cost_before": float(sum(before.values())), "cost_after": inf["cost"]}
    return ph2, po2, info, prob.terms(xv)
