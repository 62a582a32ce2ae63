"""The stages and the IUV proxy on their own."""

import math

import numpy as np
import pytest

import sqfit
from sqfit.datasets.synth import make_scene
from sqfit.fit import FitOptions, failures, joint, pipeline, recipes, scene
from sqfit.fit import object as object_stage
from sqfit.fit.api import check_inputs
from sqfit.fit.context import HumanPose
from sqfit.fit.search import ObjectSearch
from sqfit.fit.terms.interaction import near_radius
from sqfit.fit.terms.priors import stands_on_floor
from sqfit.geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle
from sqfit.observe.maps import iuv_proxy_labels


def test_iuv_proxy_follows_the_seam_not_the_hypothesis():
    H, W = 60, 80
    edges = np.zeros((H, W))
    edges[:, 40] = 1.0  # the seam between two parts is at x = 40
    mask = np.zeros((H, W), bool)
    mask[10:50, 10:70] = True
    truth = np.where(np.arange(W)[None, :] < 40, 1, 2) * mask
    expected = np.where(np.arange(W)[None, :] < 46, 1, 2) * mask  # hypothesis off by 6 px
    lab = iuv_proxy_labels(edges, mask, expected, erode_px=8)
    assert (lab[mask] == truth[mask]).mean() > 0.98
    assert (expected[mask] == truth[mask]).mean() < 0.91


IMAGE = ("search_silhouette", "search_coverage", "search_parts")


def object_search(t, s, terms=IMAGE, human_mask=None, human=None, stats=None, **weights):
    """An object search on the scene's exact object mask with the stage
    table's search terms ``terms`` only."""
    opts = FitOptions().with_overrides(**weights)
    uses = [u for u in recipes.stage("object_search").terms if u.term in terms]
    return ObjectSearch(t, s.camera, s.gt_masks["object"], human_mask, opts, uses, human, stats)


def human_pose(s):
    h = sqfit.load_template("human")
    H = h.parameters()
    for k, v in s.gt["human"]["parameters"].items():
        H.set(k, v, clip=True)
    return H


def clean_object_scene(cat, idx):
    s = make_scene(cat, idx, 77, 160)
    t = sqfit.load_template(cat)
    P = t.parameters()
    for k, v in s.gt["object"]["parameters"].items():
        P.set(k, v)
    return s, t, P


def test_object_search_recovers_a_joint_value_and_prefers_the_right_side():
    s, t, P = clean_object_scene("microwave", 2)
    search = object_search(t, s)
    sp = search.space
    z_true = sp.from_params(P)
    q = sp.names.index(f"{t.leaves[0].name}.q")
    # the root's per-axis scales are those of the GT; leaves follow the root in the search
    z0 = z_true.copy()
    z0[q] += 0.4 if z_true[q] < 1.0 else -0.4  # the door 23 degrees off
    z0[sp.indices("translation", "depth")] += [0.02, -0.02, 0.05]
    z, v = search.optimise(z0, sp.indices("translation", "depth", "log_scale", "joints"), 300)
    assert abs(z[q] - z_true[q]) < math.radians(8)
    # the flipped object (turned 180 degrees about its up axis) explains the mask worse
    rot = sp.indices("rotation")
    R = matrix_from_axis_angle(z_true[rot])
    up = R @ np.array([0.0, 1.0, 0.0])
    flip = z_true.copy()
    flip[rot] = axis_angle_from_matrix(matrix_from_axis_angle(np.pi * up) @ R)
    assert search.image_loss(z_true) < search.image_loss(flip)


def test_human_stage_recovers_depth_from_exact_keypoints():
    s = make_scene("drawer", 2, 77, 160)
    kp = np.c_[np.asarray(s.gt["human"]["keypoints_2d"]), np.ones(17)]
    obs = check_inputs(s.image, {"human": s.gt_masks["human"], "object": s.gt_masks["object"]}, "drawer", kp,
                       s.camera)
    h = sqfit.load_template("human")
    P, info, terms = pipeline.fit_human(h, obs, FitOptions())
    t_gt = np.array([s.gt["human"]["parameters"][f"t{a}"] for a in "xyz"])
    t_fit = np.array([P[f"t{a}"].value for a in "xyz"])
    assert np.linalg.norm(t_fit - t_gt) < 0.1
    assert set(terms) >= {"keypoints", "pose_prior"}


def test_human_stage_with_a_mask_that_lost_a_chunk():
    """A segmentation that lost the upper third of the person, exact
    keypoints: under the standing prior, the robust silhouette with the
    coverage term stays nearer the true depth than the plain one-sided
    silhouette, which lets the person shrink away from the missing part
    (measured: 0.01 m against 1.24 m off).  With the seven postures both
    settings keep the chair posture for this crouching person and come
    within 0.25 m (0.19 and 0.09 m), so the comparison runs under one
    posture, and without the hands-in-front term, which moves this
    crouching person's arms and with them the depth (the robust fit is
    then 0.17 m off, the plain one 0.05 m): the two silhouettes alone."""
    s = make_scene("drawer", 2, 77, 160)
    kp = np.c_[np.asarray(s.gt["human"]["keypoints_2d"]), np.ones(17)]
    mask = s.gt_masks["human"].copy()
    ys = np.nonzero(mask)[0]
    mask[: int(ys.min() + 0.33 * np.ptp(ys))] = False
    obs = check_inputs(s.image, {"human": mask, "object": s.gt_masks["object"]}, "drawer", kp, s.camera)
    h = sqfit.load_template("human")
    t_gt = np.array([s.gt["human"]["parameters"][f"t{a}"] for a in "xyz"])
    err = {}
    for name, kw in (("robust", {}), ("plain", {"silhouette_sigma_px": 1e6, "human_coverage": 0.0})):
        P, info, terms = pipeline.fit_human(h, obs, FitOptions(postures=("standing",)).with_overrides(hands_front=0.0,
                                                                                                      **kw))
        err[name] = np.linalg.norm(np.array([P[f"t{a}"].value for a in "xyz"]) - t_gt)
        assert ("human_coverage" in terms) == (name == "robust")
    assert err["robust"] < err["plain"]
    P, info, _ = pipeline.fit_human(h, obs, FitOptions())
    assert np.linalg.norm(np.array([P[f"t{a}"].value for a in "xyz"]) - t_gt) < 0.25


def test_a_diverged_depth_is_a_failed_fit(monkeypatch):
    h = sqfit.load_template("human")
    P = h.parameters()
    P.set("tz", -5.0)
    with pytest.raises(failures.Diverged, match="human depth diverged to -5.0 m"):
        failures.check_depth(P, "human", FitOptions())
    s = make_scene("drawer", 2, 77, 96)
    real = pipeline.fit_human

    def behind(*a, **k):
        Q, info, terms = real(*a, **k)
        Q.set("tz", -3.0)
        failures.check_depth(Q, "human", FitOptions())
        return Q, info, terms

    monkeypatch.setattr(pipeline, "fit_human", behind)
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera)
    assert not r.success and "depth diverged" in r.message and r.human is None


def test_joint_stage_keeps_the_human_root_near_its_own_stage(monkeypatch):
    """A human stage that ends 1 m too deep: the joint stage's keypoints
    pull the person back, but only as far as its bounds around the human
    stage's root (a tenth of the depth plus 5 cm), so the object's terms can
    never drag the person away."""
    s = make_scene("drawer", 2, 77, 128)
    real = pipeline.fit_human
    seen = {}

    def deeper(*a, **k):
        Q, info, terms = real(*a, **k)
        Q.set("tz", Q["tz"].value + 1.0)
        seen.update({ax: Q[ax].value for ax in ("tx", "ty", "tz")})
        return Q, info, terms

    real_joint, joint_human = pipeline.fit_joint, {}

    def recorded(*a, **k):  # the joint stage's own person, kept or refused by the image rule after it
        out = real_joint(*a, **k)
        joint_human.update({ax: out[0][ax].value for ax in ("tx", "ty", "tz")})
        return out

    monkeypatch.setattr(pipeline, "fit_human", deeper)
    monkeypatch.setattr(pipeline, "fit_joint", recorded)
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera)
    assert r.success and joint_human
    tz = joint_human["tz"]
    o = FitOptions()
    radius = o.joint_root_depth_fraction * seen["tz"] + o.joint_root_slack_m
    assert seen["tz"] - radius - 1e-6 <= tz < seen["tz"] - 0.5 * radius  # pulled back, as far as allowed
    for ax in ("tx", "ty"):
        assert abs(joint_human[ax] - seen[ax]) <= radius + 1e-6


class _LineSearch:
    """A stand-in for the object search whose image loss is ``tx**2``."""

    class space:
        from_params = staticmethod(lambda P: P["tx"].value)

    @staticmethod
    def image_loss(z):
        return z * z


def _root(tx, ty=0.0):
    from sqfit.templates.articulated import Parameter, Parameters

    return Parameters([Parameter("tx", tx, -5.0, 5.0), Parameter("ty", ty, -5.0, 5.0)])


def test_a_refused_joint_step_is_kept_as_far_as_the_image_allows():
    """A step the rule refuses (image loss 0.04 against 0 plus slack 0.02)
    is taken half the way (0.01 passes), the person with it; a step no
    fraction saves leaves the search's solution."""
    o = FitOptions()
    assert not joint.accept_joint(_LineSearch, _root(0.0), _root(0.2), o)[0]
    f, ph, po, after = joint.backtrack_joint(_LineSearch, _root(0.0, 1.0), _root(0.0), _root(0.0, 2.0), _root(0.2),
                                             0.0, o)
    assert f == 0.5 and math.isclose(po["tx"].value, 0.1) and math.isclose(ph["ty"].value, 1.5)
    assert math.isclose(after, 0.01)
    assert joint.backtrack_joint(_LineSearch, None, _root(0.0), None, _root(1.0), 0.0, o) is None  # 0.25 m still 0.0625
    assert joint.backtrack_joint(_LineSearch, None, _root(0.0), None, _root(0.2), 0.0,
                                 o.with_overrides(joint_backtrack=[])) is None
    with pytest.raises(ValueError, match="joint_backtrack"):
        o.with_overrides(joint_backtrack=[1.5])


@pytest.mark.parametrize("dx, kept", [(0.1, True), (0.4, False)])
def test_a_joint_stage_that_moves_the_object_off_its_mask_is_kept_only_part_way(monkeypatch, dx, kept):
    """A joint stage that moves the drawer sideways off its mask: 10 cm is
    refused but part of it kept, and the fitted object is exactly that part
    of the way from the search's; 40 cm is refused at every fraction."""
    s = make_scene("drawer", 2, 77, 96)
    real, seen = pipeline.fit_joint, {}

    def moved(h, ph, t, po, *a):
        ph2, po2, info, terms = real(h, ph, t, po, *a)
        seen["tx"] = po["tx"].value
        return ph2, _shifted(po, dx), info, terms

    monkeypatch.setattr(pipeline, "fit_joint", moved)
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera)
    j = r.stages["joint"]
    assert r.success and not j["accepted"]
    assert ("backtrack" in j) == kept
    f = j.get("backtrack", 0.0)
    assert f in (0.0, *FitOptions().joint_backtrack)
    assert math.isclose(r.object.params["tx"].value - seen["tx"], f * dx, abs_tol=1e-9)


def test_near_prior_keeps_a_watched_object_within_the_persons_reach():
    """A laptop the person watches standing, a quarter of it hidden, looks
    the same small and far away: the near prior (non-contact categories)
    costs nothing at the true place and grows once the laptop is beyond its
    radius."""
    s = make_scene("laptop", 0, 77, 128)
    assert s.gt["scene"]["posture"] == "standing"
    t = sqfit.load_template("laptop")
    P = t.parameters()
    for k, v in s.gt["object"]["parameters"].items():
        P.set(k, v)
    stats = scene.hoi_statistics()["laptop"]
    assert not stats["contact"]
    human = HumanPose(sqfit.load_template("human"), human_pose(s).values())
    search = object_search(t, s, IMAGE + ("near",), s.gt_masks["human"], human, stats, search_contact=1.0)
    z = search.space.from_params(P)
    assert search.loss_terms(z)["near"] == 0.0
    far = z.copy()
    far[search.space.indices("translation", "depth")] *= 2.5  # along the same ray: the same place in the image, smaller
    assert search.loss_terms(far)["near"] > 25.0
    assert search.loss(far) > search.loss(z) + 20.0
    assert near_radius(FitOptions(), stats) == pytest.approx(2 * stats["wrist_to_surface_m"])


def test_floor_prior_is_zero_on_the_persons_floor_and_grows_above_it():
    """A refrigerator standing on the floor under the person's feet: the
    search's floor prior is zero there (to the sampling of the feet) and
    grows as the square of its height above or below that floor."""
    s, t, P = clean_object_scene("refrigerator", 1)
    assert stands_on_floor(t) and not stands_on_floor(sqfit.load_template("cardboard"))
    H = human_pose(s)
    p0, up = scene.floor_from_human(H)
    human = HumanPose(sqfit.load_template("human"), H.values(), floor_point=p0)
    search = object_search(t, s, IMAGE + ("floor",), s.gt_masks["human"], human, search_floor=1.0)
    z = search.space.from_params(P)
    assert search.loss_terms(z)["floor"] < 0.02**2
    for dh in (0.2, -0.3):
        lifted = z.copy()
        lifted[search.space.indices("translation", "depth")] += dh * up
        assert search.loss_terms(lifted)["floor"] == pytest.approx(dh**2, abs=0.02)


SCENES = [(c, i) for c in ("microwave", "refrigerator", "laptop", "oven") for i in range(4)]


def _part_term_errors(use_proxy):
    """Final joint error (degrees) of the part term alone, from the joint
    23 degrees off (both ways for GT part masks), over SCENES."""
    from sqfit.observe.maps import image_edges

    errs = []
    for cat, idx in SCENES:
        s, t, P = clean_object_scene(cat, idx)
        lo, hi = t.leaves[0].joint.limits
        for by in ((0.4 if P[f"{t.leaves[0].name}.q"].value < 1.0 else -0.4,) if use_proxy else (0.4, -0.4)):
            # the part term alone can move the joint (no silhouette, no coverage)
            search = object_search(t, s, ("search_parts",))
            sp = search.space
            z_true = sp.from_params(P)
            q = sp.names.index(f"{t.leaves[0].name}.q")
            z0 = z_true.copy()
            z0[q] = np.clip(z_true[q] + by, lo, hi)
            if use_proxy:  # seeded by the wrong hypothesis
                search.part_labels = iuv_proxy_labels(image_edges(s.image), s.gt_masks["object"], search.render(z0))
            else:
                parts = {k.split("/", 1)[1]: m for k, m in s.gt_masks["parts"].items() if k.startswith("object/")}
                search.part_labels = scene.part_label_map(t, parts)
            z, _ = search.optimise(z0, [q], 100)
            errs.append(math.degrees(abs(z[q] - z_true[q])))
    return np.array(errs)


def test_part_mask_term_alone_recovers_joint_values():
    """GT part masks and the part term alone (no silhouette, no coverage):
    the door, lid or oven door comes back from 23 degrees off.  Pixel counts
    are piecewise constant and some views are ambiguous (a door seen edge-on
    at 90 or 110 degrees covers the same pixels), so the claim is about the
    median over 16 scenes and both directions.  Since laptops stand on a
    table seen from above it, two of these scenes show a nearly closed lid
    from high up, whose pixels hardly change with its angle: 18 of the 32
    starts come within 8 degrees (more than 60% did before the tables)."""
    errs = _part_term_errors(use_proxy=False)
    assert np.median(errs) < 8.0 and np.mean(errs < 8.0) > 0.5


def test_iuv_proxy_alone_recovers_joint_values():
    """The learned-free proxy, seeded by the wrong hypothesis, segments the
    image along its edges well enough that the part term alone moves the
    joint back: the median error is halved from 23 degrees."""
    errs = _part_term_errors(use_proxy=True)
    assert np.median(errs) < 11.5 and np.mean(errs < 23.0 - 1.0) > 0.5


def test_built_problems_are_reused_across_images_with_the_same_result():
    """The stage problems are built once and bound to each image's inputs: a
    fit with problems built for an earlier image equals a fit that builds
    its own."""
    from sqfit.fit.problem import PROBLEMS

    def inputs(idx):
        s = make_scene("laptop", idx, 77, 160)
        return (s.image, {"human": s.masks["human"], "object": s.masks["object"]}, "laptop", s.keypoints, s.camera)

    first, second = inputs(1), inputs(2)
    PROBLEMS.clear()
    cold = sqfit.fit(*second)
    built = PROBLEMS.misses
    # human stages A, B, C and the joint stage; the pose stage's problem serves each posture (its prior's
    # mean is an input), so a cold fit reuses it once per posture after the first
    assert built >= 3 and PROBLEMS.hits == len(FitOptions().postures) - 1
    PROBLEMS.clear()
    sqfit.fit(*first)
    misses = PROBLEMS.misses
    warm = sqfit.fit(*second)
    assert PROBLEMS.misses == misses and PROBLEMS.hits >= built  # nothing built for the second image
    a, b = cold.to_dict(), warm.to_dict()
    for model in ("human", "object"):
        assert a[model]["parameters"].keys() == b[model]["parameters"].keys()
        assert np.allclose(list(a[model]["parameters"].values()), list(b[model]["parameters"].values()), atol=1e-9)


def test_the_search_is_bounded_by_the_templates_size_and_the_fits_depth_range():
    t = sqfit.load_template("refrigerator")
    opts = FitOptions()
    from sqfit.fit.search import SearchSpace

    sp = SearchSpace(t, opts)
    for a in ("sx", "sy", "sz"):
        k = sp.names.index(f"log_{a}")
        assert (math.exp(sp.lo[k]), math.exp(sp.hi[k])) == pytest.approx(t.scale_range)
    k = sp.names.index("tz")
    assert (sp.lo[k], sp.hi[k]) == opts.depth_range
    # a hypothesis pushed past the bounds comes back within them
    s, t, P = clean_object_scene("refrigerator", 1)
    search = object_search(t, s)
    z0 = search.space.from_params(P)
    z0[search.space.indices("log_scale")] = math.log(3.0)
    z, _ = search.optimise(z0, search.space.indices("log_scale"), 20)
    assert np.all(np.exp(z[search.space.indices("log_scale")]) <= t.scale_range[1] + 1e-9)


def test_the_search_sees_a_large_image_at_its_own_smaller_size():
    """A 1024 px image is searched at search_max_px (256): the masks shrink
    with the camera, so a 3D point lands on the same place of the view, and
    the fit's part labels return to the full size for the joint stage."""
    from sqfit.fit.object import search_view

    s = make_scene("laptop", 1, 77, 1024)
    obs = check_inputs(s.image, s.masks, "laptop", s.keypoints, s.camera)
    view = search_view(obs, 256)
    assert view.image.shape[:2] == (256, 256) and view.camera.width == 256
    small = make_scene("laptop", 1, 77, 200)
    small_obs = check_inputs(small.image, small.masks, "laptop", small.keypoints, small.camera)
    assert search_view(small_obs, 256) is small_obs  # no larger than the cap: searched as it is
    p = np.array([[0.1, -0.2, 2.5]])
    (u, v), (u2, v2) = obs.camera.project(p)[0], view.camera.project(p)[0]
    assert (u2 + 0.5) == pytest.approx((u + 0.5) / 4) and (v2 + 0.5) == pytest.approx((v + 0.5) / 4)
    for k in obs.masks:
        frac = obs.masks[k].mean()
        assert view.masks[k].mean() == pytest.approx(frac, abs=0.01)
    # the detections shrink with the camera (the contact decision reads them against the view's masks)
    assert view.keypoints[:, 0] + 0.5 == pytest.approx((obs.keypoints[:, 0] + 0.5) / 4)
    assert view.keypoints[:, 2] == pytest.approx(obs.keypoints[:, 2])
    from sqfit.fit.contact import contact_probabilities

    opts = sqfit.FitOptions()
    full_p, view_p = contact_probabilities(obs, opts), contact_probabilities(view, opts)
    hands = ("left", "right")
    assert [view_p["gaps"][h] for h in hands] == pytest.approx([full_p["gaps"][h] for h in hands], abs=0.01)
    # this small laptop (715 px of the 1024 px image) is fitted far off and fails the mask guard,
    # which is not under test here
    r = sqfit.fit(s.image, s.masks, "laptop", s.keypoints, s.camera, yaw_hypotheses=8,
                  search_evals=60, object_iou_min=0.0)
    assert r.success and r.stages["object"]["evaluations"] > 0
    assert "joint/parts" in r.terms  # the IUV proxy's labels, made at 256 px, served the joint stage at 1024


def _shifted(P, dx):
    Q = P.copy()
    Q.set("tx", Q["tx"].value + dx, clip=True)
    return Q


def test_an_object_off_its_mask_fails_the_fit(monkeypatch):
    s = make_scene("drawer", 2, 77, 96)
    assert s.masks["object"].sum() >= FitOptions().object_iou_min_pixels
    real = pipeline.fit_object

    def off_the_mask(*a, **k):
        P, info, search = real(*a, **k)
        return _shifted(P, 3.0), info, search

    monkeypatch.setattr(pipeline, "fit_object", off_the_mask)
    fast = dict(keep_hypotheses=1, search_evals=30, max_nfev=10, human_flip=False, joint_stage=False)
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera, **fast)
    assert not r.success and "object mask IoU 0.000 < object_iou_min 0.5" in r.message
    # below the pixel floor the guard does not judge
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera, object_iou_min_pixels=10**6, **fast)
    assert r.success


class _Truth:
    """The ground-truth object as the mask guard renders it."""

    def __init__(self, records):
        self._records = records

    def records(self):
        return self._records


def test_the_mask_guard_forgives_a_boundary_a_pixel_off_but_not_an_object_off_its_mask():
    """Scissors a few pixels wide: a mask one pixel too thin or two pixels
    too wide halves the plain IoU of the true pose, and the guard would fail
    it; with the guard's tolerance the truth passes, and the truth moved
    0.3 m sideways still scores near 0."""
    import cv2

    s = make_scene("big_scissors", 1, 77, size=256)
    opts = FitOptions()
    truth = _Truth(s.gt["object"]["primitives"])
    moved = _Truth([dict(p, translation=list(np.add(p["translation"], [0.3, 0.0, 0.0])))
                    for p in s.gt["object"]["primitives"]])
    clean = s.gt_masks["object"].astype(np.uint8)
    for warp, k in ((cv2.erode, 3), (cv2.dilate, 5)):
        mask = warp(clean, np.ones((k, k), np.uint8)) > 0
        assert mask.sum() >= opts.object_iou_min_pixels
        obs = check_inputs(s.image, {"human": s.gt_masks["human"], "object": mask}, s.category, s.keypoints, s.camera)
        plain = pipeline.object_mask_iou(truth, obs, opts.object_iou_margin_px)
        assert plain < opts.object_iou_min
        assert pipeline._guard_iou(truth, obs, opts) > 0.9
        assert pipeline._guard_iou(moved, obs, opts) < 0.1
    # with no tolerance the guard's IoU is the plain one
    assert pipeline._guard_iou(truth, obs, opts.with_overrides(object_iou_tolerance_px=0.0)) == pytest.approx(plain)


def test_an_object_mask_of_a_few_pixels_fails_the_fit_with_the_person_kept():
    """A mask of a few pixels (an object nearly hidden, or far away) says
    where the object is but not how far: the fit fails and says why, rather
    than placing a tiny object tens of metres away; the person is fitted."""
    s = make_scene("drawer", 2, 77, 96)
    masks = dict(s.masks)
    ys, xs = np.nonzero(masks["object"])
    tiny = np.zeros_like(masks["object"])
    tiny[ys[:2], xs[:2]] = True  # 2 pixels of the object's
    masks["object"] = tiny
    fast = dict(keep_hypotheses=1, search_evals=30, max_nfev=10, human_flip=False, joint_stage=False)
    r = sqfit.fit(s.image, masks, "drawer", s.keypoints, s.camera, **fast)
    assert not r.success and "the object mask has 2 pixels, fewer than object_min_pixels 20" in r.message
    assert r.object is None and r.human is not None and "object" not in r.stages
    # the floor scales with the image area: at 96 px, 20 at 256 px is 2.8 pixels, 10 is 1.4
    r = sqfit.fit(s.image, masks, "drawer", s.keypoints, s.camera, object_min_pixels=10, **fast)
    assert r.object is not None


def test_the_search_without_the_persons_priors_rescues_an_object_off_its_mask(monkeypatch):
    """When the person's priors have pulled every solution off the object
    mask, the search runs again without them (their weights at 0) and its
    solution is kept if it explains the mask; with ``image_fallback`` off
    the fit fails."""
    s = make_scene("drawer", 2, 77, 96)
    real = pipeline.fit_object
    seen = []

    def priors_win(t, obs, options, ph=None):
        P, info, search = real(t, obs, options, ph)
        off = any(getattr(options.weights, w) > 0 for w in recipes.PERSON_PRIORS)
        seen.append(off)
        return (_shifted(P, 3.0) if off else P), info, search

    monkeypatch.setattr(pipeline, "fit_object", priors_win)
    fast = dict(keep_hypotheses=1, search_evals=60, max_nfev=10, human_flip=False, joint_stage=False)
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera, **fast)
    # the search with the IUV proxy, again without it (the guard's first
    # fallback, still with the person's priors), then without the priors
    assert seen == [True, True, False]
    assert r.success, r.message
    assert "without the person's priors kept" in r.stages["object"]["mask_guard"]
    assert r.stages["object"]["mask_iou"] >= 0.5 and r.stages["object"]["image_only"]["mask_iou"] >= 0.5
    seen.clear()
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera, image_fallback=False, **fast)
    assert seen == [True, True] and not r.success and "object mask IoU" in r.message
    seen.clear()
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera, variant="no_iuv", **fast)
    assert seen == [True, False] and r.success, r.message


def test_the_search_is_kept_when_the_joint_stage_leaves_the_mask(monkeypatch):
    s = make_scene("drawer", 2, 77, 96)
    real = pipeline._joint

    def astray(h, ph, t, po, *a):
        ph2, po2 = real(h, ph, t, po, *a)
        return ph2, _shifted(po2, 3.0)

    monkeypatch.setattr(pipeline, "_joint", astray)
    # without the contact decision: on this scene it misses the right hand's
    # contact (probability 0.29) and the search then explains only 0.31 of
    # the mask, and this test is about keeping a search that explains it
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera, contact_gating=False)
    assert r.success, r.message
    assert "the search's solution kept" in r.stages["object"]["mask_guard"]
    assert r.stages["object"]["mask_iou"] >= 0.5
    assert pipeline.object_mask_iou(r.object, check_inputs(s.image, s.masks, "drawer", s.keypoints, s.camera)) >= 0.5


def test_the_fit_without_the_iuv_proxy_is_kept_when_the_proxy_leaves_the_mask(monkeypatch):
    """The default fit: when the proxy's rounds carry the object off its mask,
    the object stages run again without the proxy and their solution is
    kept; with a proxy that stays on the mask nothing runs twice."""
    s = make_scene("drawer", 2, 77, 96)
    real, calls = object_stage.proxy_rounds, []

    def astray(search, refined, *a):
        out = real(search, refined, *a)
        z = out[0][1].copy()
        z[search.space.indices("translation")[0]] += 3.0
        return [(out[0][0], z)] + out[1:]

    monkeypatch.setattr(object_stage, "proxy_rounds", lambda *a: calls.append(1) or astray(*a))
    fast = dict(keep_hypotheses=1, search_evals=30, max_nfev=10, human_flip=False, joint_stage=False,
                image_fallback=False)
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera, **fast)
    assert r.success, r.message
    assert calls == [1] and not r.stages["object"]["iuv_proxy"] and r.stages["with_proxy"]["mask_iou"] < 0.5
    assert "the fit without it kept" in r.stages["object"]["mask_guard"]
    assert pipeline.object_mask_iou(r.object, check_inputs(s.image, s.masks, "drawer", s.keypoints, s.camera)) >= 0.5
    monkeypatch.setattr(object_stage, "proxy_rounds", lambda *a: calls.append(2) or real(*a))
    r = sqfit.fit(s.image, s.masks, "drawer", s.keypoints, s.camera, **fast)
    assert r.success and calls == [1, 2] and r.stages["object"]["iuv_proxy"]
    assert "mask_guard" not in r.stages["object"]


def test_parts_the_image_edges_do_not_support_are_held_at_their_common_states():
    """The parts' evidence gate: when the IUV proxy seeded by the search's
    best layout keeps less of it than ``part_evidence_min``, the leaves are
    held at their common states through the search's last refinement and
    the joint stage; the agreement is in the result.  At 0 the gate is off;
    variant rigid, given part masks and the proxy's own labels (the
    default fit, whose rounds use the same watershed) do not use it."""
    s = make_scene("drawer", 2, 77, 96)
    t = sqfit.load_template("drawer")
    common = {p.name: p.joint.common for p in t.leaves}
    fast = dict(keep_hypotheses=1, search_evals=30, max_nfev=10, human_flip=False, image_fallback=False)
    args = (s.image, s.masks, "drawer", s.keypoints, s.camera)
    assert "part_evidence" not in sqfit.fit(*args, part_evidence_min=1.01, **fast).stages["object"]
    fast["variant"] = "no_iuv"
    held = sqfit.fit(*args, part_evidence_min=1.01, **fast)  # an agreement is at most 1: always held
    ev = held.stages["object"]["part_evidence"]
    assert held.success and ev["held"] and 0.0 < ev["agreement"] <= 1.0 and "joint" in held.stages
    assert held.part_states == pytest.approx(common)
    free = sqfit.fit(*args, part_evidence_min=0.0, **fast)
    assert "part_evidence" not in free.stages["object"]
    assert max(abs(free.part_states[n] - common[n]) for n in common) > 1e-3
    kept = sqfit.fit(*args, part_evidence_min=ev["agreement"] - 0.01, **fast)
    assert not kept.stages["object"]["part_evidence"]["held"]
    assert kept.part_states == pytest.approx(free.part_states)
    assert "part_evidence" not in sqfit.fit(*args, part_evidence_min=1.01, **{**fast, "variant": "rigid"}).stages["object"]
    parts = {k.split("/", 1)[1]: m for k, m in s.gt_masks["parts"].items() if k.startswith("object/")}
    oracle = sqfit.fit(s.image, {**s.masks, "parts": parts}, "drawer", s.keypoints, s.camera,
                       part_evidence_min=1.01, **{**fast, "variant": "oracle_parts"})
    assert "part_evidence" not in oracle.stages["object"]
    with pytest.raises(ValueError, match="part_evidence_min"):
        FitOptions(part_evidence_min=-0.5)


def test_part_seams_and_the_edges_inside_the_object_mask():
    """Seams are where two parts meet (not the outline); the image's edges
    are looked for inside the object mask, away from its outline and from
    the human mask; the edge term is zero when every seam lies on an edge
    and every edge on a seam, and grows to one when they are apart."""
    from sqfit.observe.maps import capped_mean_distance, interior_edges, outside_distance, part_seams

    labels = np.zeros((40, 60), int)
    labels[5:35, 5:30], labels[5:35, 30:55] = 1, 2
    seams = part_seams(labels)
    assert set(np.unique(np.nonzero(seams)[1])) == {29, 30} and seams[5:35, 29].all()
    image = np.zeros((40, 60, 3), np.uint8)
    image[5:35, 5:30], image[5:35, 30:55] = (90, 40, 40), (90, 40, 160)  # one grey, two colours
    human = np.zeros((40, 60), bool)
    human[:, 45:] = True
    edges, interior = interior_edges(image, labels > 0, human, 3, FitOptions().edge_thresholds)
    cols = set(np.unique(np.nonzero(edges)[1]))
    assert cols and cols <= {28, 29, 30, 31} and not interior[:, 42:].any() and not interior[:8].any()
    d = outside_distance(edges)
    assert capped_mean_distance(seams & interior, d, 8.0) < 0.15
    moved = part_seams(np.where(labels > 0, 1 + (np.arange(60)[None, :] >= 15), 0)) & interior
    assert capped_mean_distance(moved, d, 8.0) == pytest.approx(1.0)
    assert capped_mean_distance(np.zeros_like(edges), d, 8.0) == 0.0


def test_dark_lines_are_the_gaps_between_parts_not_the_creases():
    """A bright face, a crease to a darker face (a step of brightness) and a
    2-px gap darkened to 0.55 of each face: the dark lines are the gaps
    (on the dark face too: the contrast is relative), never the crease,
    and only inside the region given."""
    from sqfit.observe.maps import dark_lines

    image = np.zeros((30, 60, 3), np.uint8)
    image[:, :30], image[:, 30:] = 200, 60  # the crease at column 30
    image[:, 12:14] = 110  # a gap on the bright face ...
    image[:, 44:46] = 33  # ... and on the dark one
    inside = np.ones((30, 60), bool)
    inside[:, 50:] = False
    cols = set(np.nonzero(dark_lines(image, inside, 5, 0.15))[1].tolist())
    assert cols == {12, 13, 44, 45}
    assert not dark_lines(image, inside, 5, 0.6).any()  # gaps at 0.55 are not darker than by 0.6


@pytest.mark.parametrize("cat, idx", [("microwave", 1), ("dishwasher", 1)])
def test_the_part_scan_finds_an_open_door_the_local_solver_misses(cat, idx):
    """At the true pose, a door started shut: the local solver over the
    part's state alone stays shut (a shut door's silhouette barely changes
    as it starts to open), the scan over ``part_scan_states`` states finds
    the open door within half a step of the scan's grid."""
    from sqfit.fit.object import scan_parts

    s, t, P = clean_object_scene(cat, idx)
    search = object_search(t, s)
    sp = search.space
    z = sp.from_params(P)
    k = sp.indices("joints")[0]
    step = (sp.hi[k] - sp.lo[k]) / 4
    assert z[k] - sp.lo[k] > 2 * step  # the truth is open
    z0 = z.copy()
    z0[k] = sp.lo[k]
    local, _ = search.optimise(z0, [k], 60, sp.steps(FitOptions().search_steps))
    assert abs(local[k] - z[k]) > 2 * step
    assert abs(scan_parts(search, z0, 5)[k] - z[k]) < 0.5 * step
    np.testing.assert_array_equal(scan_parts(search, z0, 0), z0)  # 0: no scan
    with pytest.raises(ValueError, match="part_scan_states"):
        FitOptions(part_scan_states=1)


def test_the_turn_check_turns_a_flipped_washing_machine_back():
    """A washing machine whose person stands apart: refined, its twin turned
    half about the up axis explains the mask within ``turn_tolerance`` of
    the truth, so a search that finds the twin has no reason to leave it;
    the dark lines of the door's gap turn it back to within 25 degrees of
    the truth.  From the truth, the check keeps the truth, and with a
    margin no seams can reach it keeps the twin."""
    from dataclasses import replace

    from sqfit.fit.object import make_search, search_view, turn_check
    from sqfit.fit.search import turned
    from sqfit.geometry.rotations import rotation_angle_between

    s = make_scene("washing_machine", 5, 77, 160)
    assert s.gt["scene"]["interaction"] == "apart"
    # the search on the silhouette alone: the lines are the check's evidence
    t, o = sqfit.load_template("washing_machine"), FitOptions(turn_check=True).with_overrides(search_edges=0.0)
    obs = search_view(check_inputs(s.image, s.masks, s.category, None, s.camera), o.search_max_px)
    search = make_search(t, obs, o, None)
    sp = search.space
    z = sp.from_params(t.parameters_at(s.gt["object"]["parameters"]))
    full, steps = sp.indices("rotation", "translation", "depth", "log_scale", "joints"), sp.steps(o.search_steps)
    truth, truth_loss = search.optimise(z, full, o.search_evals, steps)
    twin, twin_loss = search.optimise(turned(search, z), full, o.search_evals, steps)

    def error(v):
        return math.degrees(rotation_angle_between(matrix_from_axis_angle(v[:3]), matrix_from_axis_angle(z[:3])))

    assert error(twin) > 150 and abs(twin_loss - truth_loss) < o.turn_tolerance
    loss, back, info = turn_check(search, twin_loss, twin, obs, o)
    assert info["turned"] and error(back) < 25 and loss <= twin_loss + o.turn_tolerance
    assert not turn_check(search, truth_loss, truth, obs, o)[2]["turned"]
    assert not turn_check(search, twin_loss, twin, obs, replace(o, turn_margin=2.0))[2]["turned"]


@pytest.mark.parametrize("cat, idx", [("trashcan", 9), ("door", 4)])
def test_the_persons_floor_gives_the_search_a_high_or_low_cameras_elevation(cat, idx):
    """A camera 64 degrees above the floor (the trashcan) or 19 below it (the
    door, with a seated person): the fitted person's up axis tells the
    search the elevation the regressor and the fixed grid (5 and 25 degrees)
    miss, and a rotation start near the truth is among the hypotheses."""
    from sqfit.fit.object import hypotheses, person_elevation
    from sqfit.geometry.rotations import rotation_angle_between
    from sqfit.geometry.view import view_angles

    s, t, P = clean_object_scene(cat, idx)
    assert abs(s.gt["scene"]["elevation_deg"]) > 15
    human = HumanPose(sqfit.load_template("human"), human_pose(s).values())
    search = object_search(t, s, human=human)
    R_true = matrix_from_axis_angle([P[f"rot_{a}"].value for a in "xyz"])
    truth = view_angles(R_true, search.mask_geometry[1])[1]
    assert abs(person_elevation(search) - truth) < math.radians(3)
    errors = {}
    for on in (True, False):
        opts = FitOptions(person_elevation=on, regressor=False)
        errors[on] = min(math.degrees(rotation_angle_between(R, R_true)) for R, _ in hypotheses(search, opts))
    assert errors[True] < 10 < errors[False]


def test_a_flat_object_nobody_holds_gets_hypotheses_lying_on_either_face():
    """A book lying on the floor apart from its person: the upright
    hypotheses are all far from it, the rest rotations (the template's
    ``rest_faces`` turned up, at ``rest_yaws`` yaws) hold one near it; a
    hand likely on the book (contact probability above ``rest_contact``)
    leaves them out, as a held book is upright in the hand."""
    from sqfit.fit.object import hypotheses
    from sqfit.geometry.rotations import rotation_angle_between

    s, t, P = clean_object_scene("book", 7)
    assert s.gt["scene"]["interaction"] == "apart" and len(t.rest_faces) == 2
    search = object_search(t, s)
    R_true = matrix_from_axis_angle([P[f"rot_{a}"].value for a in "xyz"])

    def nearest(**overrides):
        opts = FitOptions(regressor=False).with_overrides(**overrides)
        return min(math.degrees(rotation_angle_between(R, R_true)) for R, _ in hypotheses(search, opts))

    # within the grid's reach: half a yaw step and the elevation's gap to
    # the nearest one tried (the angle between rotations is a metric)
    o = FitOptions()
    gap = min(abs(s.gt["scene"]["elevation_deg"] - e) for e in o.elevation_hypotheses)
    reach = 180.0 / o.rest_yaws + gap + 2.0
    assert nearest() < reach < 40 and nearest(rest_yaws=0) > 60
    search.contact = {"left": 0.9, "right": 0.1}
    assert nearest() > 60
    search.contact = {"left": 0.5, "right": 0.5}  # undecided: both kinds
    assert nearest() < reach


def _human_depth_error(s, obs, **overrides):
    from sqfit.fit.human import fit_human

    P, info, tv = fit_human(scene.human_template(), obs, FitOptions().with_overrides(**overrides))
    fitted = P.values()["tz"]
    true = s.gt["human"]["parameters"]["tz"]
    return abs(fitted - true), info, tv


def test_a_human_mask_that_lost_most_of_the_person_is_not_trusted():
    """The human mask stage runs only when the mask's area is at least
    human_mask_min_share of the body the pose stage fitted to the keypoints:
    a mask eroded to a sliver (a segmenter that missed a small person) would
    pull the person away to shrink into it.  At the default mask weights the
    pull is small; it shows at four times them (the weights before they were
    lowered, and what a user who raises them gets)."""
    s = make_scene("drawer", 1, 77, 128)
    obs = check_inputs(s.image, s.masks, "drawer", s.keypoints, s.camera)
    _, info, tv = _human_depth_error(s, obs)
    assert 0.6 < info["human_mask_share"] < 1.5 and info["human_mask_stage"]
    assert any(k.startswith("human_silhouette") for k in tv)
    sliver = np.zeros_like(s.masks["human"])
    ys, xs = np.nonzero(s.masks["human"])
    keep = np.argsort(np.hypot(ys - ys.mean(), xs - xs.mean()))[: max(3, len(ys) // 10)]
    sliver[ys[keep], xs[keep]] = True  # a tenth of the person, about the middle
    cut = check_inputs(s.image, {**s.masks, "human": sliver}, "drawer", s.keypoints, s.camera)
    err, info, tv = _human_depth_error(s, cut)
    assert info["human_mask_share"] < 0.3 and not info["human_mask_stage"]
    assert not any(k.startswith("human_silhouette") for k in tv)
    trusted, _, tv = _human_depth_error(s, cut, human_mask_min_share=0.0, human_silhouette=0.05, human_coverage=0.2)
    assert any(k.startswith("human_silhouette") for k in tv)
    assert err + 0.05 < trusted  # the sliver, trusted, sends the person farther off its true depth


def _tilted(P, rad):
    """``P`` turned ``rad`` about the camera's x axis, about its pelvis."""
    Q = P.copy()
    R = matrix_from_axis_angle([rad, 0, 0]) @ matrix_from_axis_angle([Q[f"rot_{a}"].value for a in "xyz"])
    for a, v in zip("xyz", axis_angle_from_matrix(R)):
        Q.set(f"rot_{a}", float(v))
    return Q


def test_upright_stage_turns_a_tilted_person_to_the_objects_up_and_keeps_it():
    """A standing person at a fridge, exact keypoints: from the true pose
    tilted 30 degrees toward the camera, stages upright_pose and upright_mask with the true
    up axis brings the person's up axis back within a few degrees and is
    kept (its cost is below the tilted person's); with the up axis of the
    tilted person itself nothing pulls it upright, and the refit stays
    near the tilt it was given."""
    from sqfit.fit.human import upright_human

    s = make_scene("refrigerator", 1, 77, 160)
    kp = np.c_[np.asarray(s.gt["human"]["keypoints_2d"]), np.ones(17)]
    obs = check_inputs(s.image, {"human": s.gt_masks["human"], "object": s.gt_masks["object"]}, "refrigerator", kp,
                       s.camera)
    h = sqfit.load_template("human")
    truth = human_pose(s)
    up = matrix_from_axis_angle([truth[f"rot_{a}"].value for a in "xyz"])[:, 1]
    tilted = _tilted(truth, math.radians(30))
    opts = FitOptions(postures=("standing",), upright=True)

    def up_error(Q, target):
        got = matrix_from_axis_angle([Q[f"rot_{a}"].value for a in "xyz"])[:, 1]
        return math.degrees(math.acos(np.clip(got @ target, -1, 1)))

    Q, info, terms = upright_human(h, obs, opts, tilted, "standing", up)
    assert up_error(tilted, up) > 29
    assert up_error(Q, up) < 5
    assert info["kept"] and info["cost"] < info["cost_before"]
    assert "up_to_object" in terms and info["posture"] == "standing"
    own = matrix_from_axis_angle([tilted[f"rot_{a}"].value for a in "xyz"])[:, 1]
    Q2, info2, _ = upright_human(h, obs, opts, tilted, "standing", own)
    assert up_error(Q2, own) < 10


def test_the_search_before_the_upright_stages_is_the_mask_guards_last_resort(monkeypatch):
    """When the upright stages keep a new person and the object searched
    again from it leaves the mask (here moved 3 m sideways), the mask guard
    keeps the first search's object rather than failing the fit (the
    upright stages are faked to keep the person as it is)."""
    s = make_scene("refrigerator", 1, 77, 160)
    kp = np.c_[np.asarray(s.gt["human"]["keypoints_2d"]), np.ones(17)]
    masks = {"human": s.gt_masks["human"], "object": s.gt_masks["object"]}
    real, calls = pipeline.fit_object, []

    def second_astray(*a):
        P, info, search = real(*a)
        calls.append(P)
        return (_shifted(P, 3.0) if len(calls) == 2 else P), info, search

    monkeypatch.setattr(pipeline, "fit_object", second_astray)
    from sqfit.fit import human as human_module

    monkeypatch.setattr(human_module, "upright_human",
                        lambda h, obs, o, P, posture, up: (P, {"kept": True, "posture": posture}, {}))
    r = sqfit.fit(s.image, masks, "refrigerator", kp, s.camera, upright=True, upright_min_deg=0.0,
                  upright_max_person_px=0.0, joint_stage=False, search_evals=30, search_coarse_evals=10,
                  coarse_hypotheses=4, max_nfev=15)
    assert len(calls) == 2 and r.stages["upright"]["kept"]
    assert r.success, r.message
    assert "before the upright stages kept" in r.stages["object"]["mask_guard"]
    assert r.stages["object"]["mask_iou"] >= 0.5


def test_upright_stage_runs_only_when_the_up_axes_disagree_for_a_small_person():
    """On a floor-standing category the pipeline records the angle between
    the person's and the searched object's up axes and the person's upright
    height in the image; the stage runs at an angle threshold below the
    angle and not above it, and not at all when switched off or for a
    carried object.  A threshold outside 0-180 degrees, or a negative
    height, is refused."""
    s = make_scene("refrigerator", 1, 77, 160)
    kp = np.c_[np.asarray(s.gt["human"]["keypoints_2d"]), np.ones(17)]
    fast = dict(search_evals=30, search_coarse_evals=10, coarse_hypotheses=4, max_nfev=15, joint_stage=False,
                upright=True, upright_max_person_px=0.0)
    masks = {"human": s.gt_masks["human"], "object": s.gt_masks["object"]}
    r = sqfit.fit(s.image, masks, "refrigerator", kp, s.camera, upright_min_deg=0.0, **fast)
    rec = r.stages["upright"]
    assert rec["angle"] >= 0 and "kept" in rec and rec["posture_before"]
    assert r.stages["human"]["posture"] == (rec["posture"] if rec["kept"] else rec["posture_before"])
    for terms, cost in ((rec["terms"], rec["cost"]), (rec["terms_before"], rec["cost_before"])):
        assert "up_to_object" in terms and sum(terms.values()) == pytest.approx(cost)
    assert 50 < rec["person_px"] < 1000
    r = sqfit.fit(s.image, masks, "refrigerator", kp, s.camera, upright_min_deg=180.0, **fast)
    assert set(r.stages["upright"]) == {"angle", "person_px"}
    assert r.stages["upright"]["angle"] == pytest.approx(rec["angle"])
    r = sqfit.fit(s.image, masks, "refrigerator", kp, s.camera, **{**fast, "upright": False})
    assert "upright" not in r.stages
    b = make_scene("book", 1, 77, 160)
    assert not stands_on_floor(sqfit.load_template("book"))
    kpb = np.c_[np.asarray(b.gt["human"]["keypoints_2d"]), np.ones(17)]
    r = sqfit.fit(b.image, {"human": b.gt_masks["human"], "object": b.gt_masks["object"]}, "book", kpb, b.camera,
                  upright_min_deg=0.0, **fast)
    assert "upright" not in r.stages
    with pytest.raises(ValueError, match="upright_min_deg"):
        FitOptions(upright_min_deg=-1.0)
    with pytest.raises(ValueError, match="upright_max_person_px"):
        FitOptions(upright_max_person_px=-1.0)
    with pytest.raises(ValueError, match="upright_max_deg"):
        FitOptions(upright_max_deg=181.0)


@pytest.mark.parametrize("angle, px, options, runs", [
    (30.0, 80.0, {}, True),                                    # the defaults: 10 <= angle < 60, px < 100
    (5.0, 80.0, {}, False),                                    # the axes agree
    (60.0, 80.0, {}, False),                                   # at upright_max_deg: the object is not trusted
    (30.0, 100.0, {}, False),                                  # at upright_max_person_px: too tall
    (30.0, 500.0, {"upright_max_person_px": 0.0}, True),       # 0: any height
    (120.0, 80.0, {"upright_max_deg": 180.0}, True),
    (30.0, 80.0, {"upright_max_deg": 30.0}, False),
    (30.0, 80.0, {"upright_min_deg": 30.0}, True),
])
def test_the_upright_stages_gate_on_the_angle_and_the_persons_height(angle, px, options, runs):
    """upright_applies: the stages run from upright_min_deg to below
    upright_max_deg, for a person shorter than upright_max_person_px."""
    from sqfit.fit.pipeline import upright_applies

    assert upright_applies(angle, px, FitOptions(**options)) is runs


def test_a_small_persons_priors_weigh_less_in_the_object_search():
    """The search's priors from the person (recipes.PERSON_PLACED) weigh as
    the square of the person's height in the image over person_prior_px, at
    most 1: a person 10 m away at f = 250 px stands 43.75 px tall, so they
    weigh (43.75 / 150)^2 at the default; the search's other weights, a near person's
    priors, a fit without a person and person_prior_px 0 are left as
    they are."""
    from sqfit.fit.object import person_weighted
    from sqfit.geometry.camera import Camera

    s = make_scene("refrigerator", 0, 77, 256)
    camera = Camera(np.array([[250.0, 0.0, 128.0], [0.0, 250.0, 128.0], [0.0, 0.0, 1.0]]), 256, 256)
    obs = check_inputs(s.image, s.masks, "refrigerator", s.keypoints, camera)
    o = FitOptions()
    far, near = human_pose(s), human_pose(s)
    far.set("tz", 10.0, clip=True)
    near.set("tz", 2.5, clip=True)
    scaled, w = person_weighted(o, obs, far)
    assert w == pytest.approx((250 * 1.75 / 10.0 / o.person_prior_px) ** 2)
    for name in recipes.PERSON_PLACED:
        assert getattr(scaled.weights, name) == pytest.approx(getattr(o.weights, name) * w)
    assert scaled.weights.search_silhouette == o.weights.search_silhouette
    assert scaled.weights.contact == o.weights.contact  # the joint stage's are not the search's
    assert person_weighted(o, obs, near) == (o, 1.0)
    assert person_weighted(o, obs, None) == (o, None)
    assert person_weighted(o.with_overrides(person_prior_px=0.0), obs, far)[1] == 1.0
    with pytest.raises(ValueError, match="person_prior_px"):
        FitOptions(person_prior_px=-1.0)


def test_a_far_person_fitted_too_near_does_not_drag_a_car_door_with_it():
    """A person 60 px tall reaching for a car door, fitted 20% nearer the
    camera than the truth (a far person's depth is known only roughly): at
    full weight the search's priors from the person pull the car as near,
    with them weighed by the person's height in the image the car stays
    within 6% of its true depth."""
    s = make_scene("car_door", 4, 77, 160)
    t = sqfit.load_template("car_door")
    obs = check_inputs(s.image, s.masks, "car_door", s.keypoints, s.camera)
    near = human_pose(s)
    for a in ("tx", "ty", "tz"):
        near.set(a, 0.8 * near[a].value, clip=True)
    assert 55 < scene.person_height_px(human_pose(s), s.camera, obs.scale) < 65

    def depth_ratio(px):
        P, info, _ = object_stage.fit_object(t, obs, FitOptions(person_prior_px=px, regressor=False), near)
        fitted = np.linalg.norm([P[a].value for a in ("tx", "ty", "tz")])
        return fitted / np.linalg.norm([s.gt["object"]["parameters"][a] for a in ("tx", "ty", "tz")]), info

    full, _ = depth_ratio(0.0)
    weighed, info = depth_ratio(150.0)
    assert info["person_weight"] < 0.5
    assert full < 0.9 and abs(weighed - 1.0) < 0.06


def test_a_hinge_no_image_shows_stays_at_its_common_state():
    """The door's root is a post a sixth of its leaf's width across the
    hinge: the image shows where the leaf is turned to, not how that splits
    between the post and the hinge.  With ``unseen_hinge_ratio=0.5`` the
    search holds the hinge at its common state (no hypothesis, scan or
    refinement moves it), and so does the whole fit; by default (0) the
    hinge is searched."""
    from sqfit.templates.template import moving_leaves, unseen_hinges

    assert [c for c in sqfit.categories() if unseen_hinges(sqfit.load_template(c), 0.5)] == ["door"]
    s, t, P = clean_object_scene("door", 1)
    common = t.part("door").joint.common
    assert abs(P["door.q"].value - common) > 0.1  # the truth is elsewhere
    held = object_search(t, s, unseen_hinge_ratio=0.5).space
    assert held.held == {"door"} and held.indices("joints") == []
    assert held.to_params(held.from_params(P))["door.q"].value == common
    free = object_search(t, s).space
    assert free.held == set() and len(free.indices("joints")) == 1
    assert moving_leaves(t, False, 0.0) == ("door",) and moving_leaves(t, True, 0.0) == ()
    r = sqfit.fit(s.image, s.masks, "door", s.keypoints, s.camera, unseen_hinge_ratio=0.5)
    assert r.success and r.part_states["door"] == pytest.approx(common)
    assert r.stages["object"]["unseen_hinges"] == ["door"]
    assert "unseen_hinges" not in sqfit.fit(s.image, s.masks, "door", s.keypoints, s.camera).stages["object"]
