"""Postures beyond standing: the authored pose-prior postures, the fit's
choice among them, and the generator's seated and kneeling people and its
furniture."""

import math

import numpy as np
import pytest

import sqfit
from sqfit.datasets.synth import make_scene
from sqfit.fit import FitOptions
from sqfit.templates.postures import load_postures, posture

SEED = 4141


def _gt_human(scene):
    h = sqfit.load_template("human")
    P = h.parameters()
    for k, v in scene.gt["human"]["parameters"].items():
        P.set(k, v)
    return h, P


def _up_and_floor(scene):
    """The world's up axis in the camera frame and the floor's height along
    it, from the ground-truth person's feet or shins (the lowest)."""
    from sqfit.fit.context import root_matrix

    h, P = _gt_human(scene)
    up = root_matrix(P.values()) @ np.array([0.0, 1.0, 0.0])
    m = h.pose(P)
    pts = np.vstack([m.primitives[n].surface(8, 16) for n in ("left_foot", "right_foot", "left_shin", "right_shin")])
    return up, float((pts @ up).min()), m


def test_every_posture_lies_within_the_joint_limits_and_standing_is_the_first():
    h = sqfit.load_template("human")
    P = h.parameters()
    post = load_postures()
    assert list(post)[0] == "standing" and set(FitOptions().postures) == set(post)
    for p in post.values():
        for name, v in p.joints.items():
            assert P[name].min <= v <= P[name].max, (p.name, name)
    with pytest.raises(ValueError, match="unknown posture 'lotus'"):
        posture("lotus")
    with pytest.raises(ValueError, match="unknown posture"):
        FitOptions(postures=("standing", "lotus"))


def _scenes(category, n):
    return [make_scene(category, i, SEED, 128) for i in range(n)]


def test_the_generator_seats_people_at_tables_and_on_chairs_and_kneels_them():
    """Seated people have the seat of the pelvis about half a metre above
    the floor and their hips flexed; kneeling people their knees on the
    floor; a seated laptop user has a table under the laptop; furniture is
    drawn but is in neither mask."""
    laptops = _scenes("laptop", 8)
    seated = [s for s in laptops if s.gt["scene"]["posture"] == "seated"]
    assert seated and len(seated) < len(laptops)
    for s in seated:
        up, floor, m = _up_and_floor(s)
        seat = min((m.primitives[n].surface(8, 16) @ up).min() for n in ("pelvis", "left_thigh", "right_thigh"))
        assert 0.35 < seat - floor < 0.6
        assert s.gt["human"]["parameters"]["left_thigh.rx"] < math.radians(-70)
        under = min(np.asarray(r["translation"]) @ up for r in s.gt["object"]["primitives"]) - floor
        tops = [np.asarray(r["translation"]) @ up - floor for r in s.gt["furniture"]]
        assert max(tops) == pytest.approx(under, abs=0.12)  # the table top just under the laptop
    kneeling = [s for s in _scenes("dishwasher", 10) if s.gt["scene"]["posture"] == "kneeling"]
    assert kneeling
    for s in kneeling:
        up, floor, m = _up_and_floor(s)
        knees = np.asarray(s.gt["human"]["keypoints_3d"])[[13, 14]] @ up - floor
        assert np.all(knees < 0.2)


def test_furniture_hides_what_is_behind_it_and_is_no_mask():
    from sqfit.geometry.primitive import Superquadric
    from sqfit.render import render

    scenes = [s for s in _scenes("door", 12) if s.gt["scene"]["occluder"]]
    assert scenes
    hid_any = False
    for s in scenes:
        fur = [Superquadric.from_record(r) for r in s.gt["furniture"]]
        alone = render([(3, fur)], s.camera)
        pair = render([(1, [Superquadric.from_record(r) for r in s.gt["human"]["primitives"]]),
                       (2, [Superquadric.from_record(r) for r in s.gt["object"]["primitives"]])], s.camera)
        assert (alone.instance == 3).any()
        hidden = (alone.instance == 3) & (alone.depth < pair.depth)
        for key, iid in (("human", 1), ("object", 2)):
            assert not np.any(s.gt_masks[key] & hidden)  # the masks are the visible pixels
            hid_any |= bool(np.any(hidden & (pair.instance == iid)))
    assert hid_any  # and the furniture does hide some of the person or the object


@pytest.mark.parametrize("category, index, truth, expected, margin", [("door", 7, "seated", "sitting_chair", None),
                                                                      ("dishwasher", 0, "kneeling", "kneeling", 0.0)])
def test_a_seated_and_a_kneeling_person_get_their_posture(category, index, truth, expected, margin):
    """A person seated on a chair beside a door and one kneeling at a
    dishwasher (generated scenes, their legs in view) are fitted in their
    posture: the seated one with the hips flexed, the kneeling one with the
    knees bent and the thighs upright; the single standing prior gives
    neither body's shape as well (Chamfer after alignment).  The depth is
    another matter: in the camera frame the seated fit is farther off than
    the standing one.  (At a table, whose top hides the legs, the posture is
    often missed: 2 of the 6 seated laptop users of this seed come out
    sitting on a chair.)  The kneeling person is fitted kneeling only
    without the standing preference (``posture_margin`` 0): at the default
    margin, 0.1, standing is kept for this person."""
    s = make_scene(category, index, SEED, 160)
    assert s.gt["scene"]["posture"] == truth
    masks = {"human": s.masks["human"]}
    extra = {} if margin is None else {"posture_margin": margin}
    r = sqfit.fit(s.image, masks, category, s.keypoints, s.camera, **extra)
    assert r.success and r.posture == expected
    q = {p.name: p.value for p in r.human.params}
    for side in ("left", "right"):
        assert q[f"{side}_shin.rx"] > math.radians(60)  # knees bent
        if truth == "seated":
            assert q[f"{side}_thigh.rx"] < math.radians(-55)  # hips flexed
        else:
            assert q[f"{side}_thigh.rx"] > math.radians(-35)  # thighs near upright
    from sqfit.evaluation.metrics import aligned_chamfer_cm, height_scale

    standing = sqfit.fit(s.image, masks, category, s.keypoints, s.camera, postures=("standing",))
    gt = {"human": s.gt["human"]["primitives"]}
    cd = [aligned_chamfer_cm({"human": x.human.records()}, gt, height_scale(s.gt))["human"] for x in (r, standing)]
    assert cd[0] < cd[1]


def test_another_posture_must_beat_the_first_by_the_margin():
    """The kneeling person of the test above: when another posture than
    the first must cost a tenth of standing's, standing is kept, and when
    kneeling comes first it is the preferred one."""
    s = make_scene("dishwasher", 0, SEED, 160)
    masks = {"human": s.masks["human"]}
    r = sqfit.fit(s.image, masks, "dishwasher", s.keypoints, s.camera, joint_stage=False, posture_margin=9.0)
    assert r.success and r.posture == "standing"
    first = ("kneeling",) + tuple(p for p in sqfit.FitOptions().postures if p != "kneeling")
    r = sqfit.fit(s.image, masks, "dishwasher", s.keypoints, s.camera, joint_stage=False, posture_margin=9.0,
                  postures=first)
    assert r.posture == "kneeling"
