"""Contact as a decision from the image: the per-hand probabilities, their
gates on the terms, the generator's non-contact scenes and their ground
truth, and the evaluation's contact scores."""

import numpy as np
import pytest

from sqfit import Camera
from sqfit.datasets.synth import CONTACT_GT_M, NONCONTACT_FRACTION, make_scene
from sqfit.evaluation.metrics import HAND_CLEAR_M, contact_scores
from sqfit.fit import FitOptions
from sqfit.fit.api import Observations
from sqfit.fit.contact import contact_probabilities, gate_values
from sqfit.templates.human import COCO17

LW, RW = COCO17.index("left_wrist"), COCO17.index("right_wrist")


def _obs(left, right):
    """A 200 px tall person (mask rows 20..219) and an object mask at
    columns 150..199; wrists at the given (u, v, confidence)."""
    human = np.zeros((256, 256), bool)
    human[20:220, 60:120] = True
    obj = np.zeros((256, 256), bool)
    obj[100:200, 150:200] = True
    kp = np.zeros((17, 3))
    kp[:, :2], kp[:, 2] = 90.0, 1.0
    kp[LW], kp[RW] = left, right
    return Observations(np.zeros((256, 256, 3), np.uint8), {"human": human, "object": obj}, None, kp,
                        Camera.default(256, 256))


def test_a_wrist_on_the_mask_touches_one_far_away_does_not_and_a_missing_one_is_undecided():
    o = FitOptions()
    p = contact_probabilities(_obs((160.0, 150.0, 1.0), (20.0, 150.0, 0.9)), o)
    assert p["left"] > 0.95  # on the object mask
    assert p["right"] < 0.01  # 130 px, two thirds of the person's height, from it
    # the outside-distance map is the 3 x 3 chamfer distance transform (0.955 a pixel across)
    assert p["gaps"]["left"] == 0.0 and p["gaps"]["right"] == pytest.approx(0.955 * 130 / 200, abs=0.005)
    near = contact_probabilities(_obs((140.0, 150.0, 1.0), (130.0, 150.0, 1.0)), o)
    assert 0.5 < near["left"] < p["left"] and near["right"] < near["left"]  # 10 and 20 px off: less sure
    missing = contact_probabilities(_obs((160.0, 150.0, 0.0), (0.0, 0.0, 0.0)), o)
    assert missing["left"] == missing["right"] == 0.5 and missing["gaps"]["left"] is None
    assert np.allclose(gate_values(p), [p["left"], p["right"], p["left"]])



def test_a_person_almost_hidden_gets_a_probability_not_an_overflow():
    """A human mask a few pixels tall makes the wrist's gap thousands of
    heights: the probability is 0, not a math range error."""
    obs = _obs((20.0, 150.0, 1.0), (150.0, 150.0, 1.0))
    obs.masks["human"][:] = False
    obs.masks["human"][30:32, 60:62] = True
    p = contact_probabilities(obs, FitOptions())
    assert p["gaps"]["left"] > 50 and p["left"] == 0.0
    assert p["right"] > 0.95  # on the mask

def test_the_gates_switch_the_contact_terms_per_hand():
    """The contact and reach terms of a hand whose probability is 0 cost
    nothing; the HOI term follows the likelier hand."""
    import sqfit
    from sqfit.fit.context import HumanPose, ObjectPose, TermContext
    from sqfit.fit.problem import NumericInputs
    from sqfit.fit.scene import hoi_statistics
    from sqfit.fit.terms import TERMS

    h, t = sqfit.load_template("human"), sqfit.load_template("refrigerator")
    P, Po = h.parameters(), t.parameters()
    P.set("tz", 3.0)
    Po.set("tz", 5.0)  # two metres behind the person: far from both hands
    ctx = TermContext(FitOptions(), t, hoi_statistics()["refrigerator"], HumanPose(h, P.values()),
                      ObjectPose(t, Po.values()))
    res = {}
    for gates in ((1.0, 1.0), (1.0, 0.0), (0.0, 0.0)):
        inputs = NumericInputs({"contact_p": [*gates, max(gates)]})
        res[gates] = {k: np.asarray(TERMS[k](ctx, inputs)) for k in ("contact", "reach", "hoi")}
    assert np.all(res[(1.0, 1.0)]["contact"] > 0.5) and np.all(res[(1.0, 1.0)]["reach"] > 1.0)
    assert res[(1.0, 0.0)]["contact"][1] == 0 and res[(1.0, 0.0)]["contact"][0] == res[(1.0, 1.0)]["contact"][0]
    assert not np.any(res[(0.0, 0.0)]["contact"]) and not np.any(res[(0.0, 0.0)]["reach"])
    assert not np.any(res[(0.0, 0.0)]["hoi"]) and np.allclose(res[(1.0, 0.0)]["hoi"], res[(1.0, 1.0)]["hoi"])


def test_the_generator_makes_non_contact_scenes_with_per_hand_truth():
    """About NONCONTACT_FRACTION of a contact category's scenes have a person
    apart from the object, whose hands are clear of it; reaching people
    touch with at least the reaching hand, unless the arm fell short."""
    scenes = [make_scene(c, i, 2024, size=64) for c in ("door", "drawer", "refrigerator") for i in range(10)]
    apart = [s for s in scenes if s.gt["scene"]["interaction"] == "apart"]
    assert 0.5 * NONCONTACT_FRACTION <= len(apart) / len(scenes) <= 2 * NONCONTACT_FRACTION
    for s in apart:
        c = s.gt["contact"]
        assert not c["left"] and not c["right"] and min(c["left_m"], c["right_m"]) > CONTACT_GT_M
    reach = [s for s in scenes if s.gt["scene"]["interaction"] == "reach"]
    touching = [s for s in reach if s.gt["contact"][s.gt["scene"]["hand"]]]
    assert len(touching) >= 0.6 * len(reach)
    for s in touching:
        assert s.gt["contact"][f"{s.gt['scene']['hand']}_m"] <= CONTACT_GT_M


def test_contact_scores_of_a_fit():
    gt = {"contact": {"left": True, "right": False}}
    pred = {"stages": {"object": {"contact": {"left": 0.9, "right": 0.5}}}}
    assert contact_scores(pred, gt) == (0.75, None)  # right undecided: half
    assert contact_scores({"stages": {}}, gt) == (None, None)
    assert contact_scores(pred, {}) == (None, None)


def test_hands_clear_is_scored_only_where_the_true_hands_are_clear():
    """A scene without contact scores whether the fitted hands stay clear of
    the fitted object, unless a true hand itself is within HAND_CLEAR_M of
    it (a reach that stops short): there a fit at the truth would fail."""
    s = next(s for s in (make_scene("refrigerator", i, 77, size=128) for i in range(40))
             if s.gt["scene"]["interaction"] == "apart")
    gt = s.gt
    assert min(gt["contact"]["left_m"], gt["contact"]["right_m"]) > HAND_CLEAR_M
    pred = {"human": gt["human"], "object": gt["object"]}
    assert contact_scores(pred, gt) == (None, True)
    near = {**gt, "contact": {**gt["contact"], "right_m": 0.06}}
    assert contact_scores(pred, near) == (None, None)
    old = {**gt, "contact": {"left": False, "right": False}}  # distances not recorded: scored
    assert contact_scores(pred, old) == (None, True)


def test_a_non_contact_scene_keeps_its_object_off_the_hand():
    """A person standing apart from a refrigerator: the fit decides no
    contact and leaves the fitted hands clear of the fitted object (the
    ground truth's hands are clear by more than HAND_CLEAR_M too)."""
    import sqfit
    from sqfit.evaluation.metrics import hand_gap_m

    s = next(s for s in (make_scene("refrigerator", i, 77, size=128) for i in range(40))
             if s.gt["scene"]["interaction"] == "apart")
    r = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera)
    assert r.success, r.message
    assert r.contact["left"] < 0.5 and r.contact["right"] < 0.5
    d = r.to_dict()
    assert hand_gap_m(d["human"]["primitives"], d["object"]["primitives"]) > HAND_CLEAR_M


def test_an_image_without_keypoints_or_person_has_no_hand_evidence():
    """No keypoints and no human mask: the person's height falls back to the
    image's, and the handle term's gates are zero (no wrist to tie)."""
    from sqfit.fit.contact import handle_inputs, person_height_px

    obj = np.zeros((120, 160), bool)
    obj[40:80, 50:90] = True
    obs = Observations(np.zeros((120, 160, 3), np.uint8), {"object": obj}, None, None, Camera.default(160, 120))
    assert person_height_px(obs) == 120.0
    h = handle_inputs(obs, FitOptions(), {"left": 0.5, "right": 0.5})
    assert np.all(h["hand_gates"] == 0.0) and h["hand_sigma"][0] == pytest.approx(0.05 * 120)


def test_reach_asks_for_the_nearer_hand_when_both_seem_to_touch():
    """A hand over the object's mask in the image may be a metre in front of
    it: with ``reach_hands="nearer"`` (the default) an object at one wrist
    is within reach although the other wrist is far from it, where
    ``"each"`` makes both hands pay; the contact term stays per hand."""
    import sqfit
    from sqfit.fit.context import HumanPose, ObjectPose, TermContext
    from sqfit.fit.problem import NumericInputs
    from sqfit.fit.scene import hoi_statistics
    from sqfit.fit.terms import TERMS

    h, t = sqfit.load_template("human"), sqfit.load_template("microwave")
    P, Po = h.parameters(), t.parameters()
    P.set("tz", 3.0)
    P.set("right_upper_arm.rz", -1.2)  # the right arm out to the side
    human = HumanPose(h, P.values())
    left = np.asarray(human.wrists, float)[0]
    for k, a in enumerate("xyz"):
        Po.set(f"t{a}", left[k] + (0.25 if a == "z" else 0.0))  # just behind the left wrist
    inputs = NumericInputs({"contact_p": [1.0, 1.0, 1.0]})
    out = {}
    for hands in ("each", "nearer"):
        ctx = TermContext(FitOptions(reach_hands=hands), t, hoi_statistics()["microwave"], human,
                          ObjectPose(t, Po.values()))
        d = np.asarray(ctx.wrist_distances, float)
        out[hands] = {k: np.asarray(TERMS[k](ctx, inputs), float) for k in ("reach", "contact")}
    assert d[0] < 0.1 and d[1] > FitOptions().reach_m + 0.2  # one wrist at the object, one well beyond reach
    assert np.any(out["each"]["reach"] > 0.5) and np.allclose(out["nearer"]["reach"], 0.0)
    assert np.allclose(out["each"]["contact"], out["nearer"]["contact"]) and len(out["nearer"]["contact"]) == 2
    assert FitOptions().reach_hands == "nearer"


def test_a_missing_wrist_is_judged_by_its_elbow_unless_every_wrist_is_missing():
    """A wrist the detector missed (hidden by the object, say) while it found
    the other: the elbow's gap less a forearm decides; with no wrist at all
    both hands stay undecided (the keypoints say nothing of the hands)."""
    o = FitOptions()
    LE, RE = COCO17.index("left_elbow"), COCO17.index("right_elbow")

    def probabilities(left_elbow, right_wrist):
        obs = _obs((0.0, 0.0, 0.0), right_wrist)
        obs.keypoints[LE] = left_elbow
        obs.keypoints[RE] = (20.0, 120.0, 1.0)
        return contact_probabilities(obs, o)

    on = probabilities((145.0, 150.0, 1.0), (20.0, 150.0, 1.0))  # the elbow 5 px from the mask
    assert on["from"] == {"left": "elbow", "right": "wrist"} and on["left"] > 0.8
    assert on["gaps"]["left"] == 0.0  # within a forearm (0.146 x 200 px) of the mask
    far = probabilities((20.0, 150.0, 1.0), (20.0, 150.0, 1.0))  # 130 px off: two forearms beyond
    assert far["left"] < 0.05 and far["gaps"]["left"] == pytest.approx(0.955 * 130 / 200 - 0.146, abs=0.01)
    none = probabilities((145.0, 150.0, 1.0), (0.0, 0.0, 0.0))  # no wrist detected at all
    assert none["left"] == none["right"] == 0.5 and none["from"] == {"left": None, "right": None}
    off = contact_probabilities(_obs((0.0, 0.0, 0.0), (20.0, 150.0, 1.0)), FitOptions(contact_forearm=0))
    assert off["left"] == 0.5 and off["from"]["left"] is None
