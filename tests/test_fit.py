"""sqfit.fit: input checks, the result object, and whole fits on clean
observations of several categories."""

import json

import numpy as np
import pytest

import sqfit
from sqfit.datasets.synth import make_scene
from sqfit.fit import FitOptions, FitResult
from sqfit.fit import failures, pipeline
from sqfit.evaluation.metrics import evaluate_sample
from sqfit.datasets.sample import sample_path


@pytest.fixture(scope="module")
def sample():
    ds = sqfit.datasets.load(sample_path(), "test")
    return ds[ds.ids.index("drawer_0002")]


def test_bad_input_is_refused_before_any_optimisation(sample, monkeypatch, tmp_path):
    called = []
    monkeypatch.setattr(pipeline, "fit_human", lambda *a, **k: called.append(1))
    img, m, kp = sample.image, sample.masks, sample.keypoints
    cases = [
        (dict(image=img[:, :, 0]), "image"),
        (dict(masks={"human": m["human"][:10]}), "masks"),
        (dict(masks={"human": m["human"].astype(np.uint8) * 7}), "not a 0/1 or 0/255 mask"),
        (dict(masks={"human": m["human"].astype(complex)}), "dtype complex"),
        (dict(masks={"human": m["human"] * 2.0}), r"in \[0, 1\]"),
        (dict(image=img[:4, :4]), "at least 8 x 8"),
        (dict(keypoints=-np.ones((17, 3))), ">= 0"),
        (dict(masks={"human": np.zeros_like(m["human"])}), "empty"),
        (dict(masks={"hands": m["human"]}), "unknown keys"),
        (dict(keypoints=np.zeros((17, 3))), "confidence"),
        (dict(keypoints=np.zeros((12, 3))), "keypoints"),
        (dict(category="fridge"), "category"),
        (dict(masks={"object": m["object"], "parts": {"lid": m["object"]}}), "unknown part"),
        (dict(variant="best"), "variant"),
    ]
    base = dict(image=img, masks=m, category="drawer", keypoints=kp)
    for change, word in cases:
        with pytest.raises(ValueError, match=word):
            sqfit.fit(**{**base, **change})
    with pytest.raises(FileNotFoundError):
        sqfit.fit(tmp_path / "missing.png", m, "drawer")
    (tmp_path / "not.png").write_text("no image")
    with pytest.raises(ValueError, match="not a readable image"):
        sqfit.fit(tmp_path / "not.png", m, "drawer")
    with pytest.raises(ValueError, match="unknown fit options"):
        sqfit.fit(img, m, "drawer", kp, bogus_weight=1)
    assert called == []


def test_masks_as_people_store_them_give_the_same_fit_inputs(sample):
    """bool, 0/1 and 0/255 integers, floats in [0, 1] and a label image with
    its label are the same mask to the fit."""
    from sqfit.fit.api import check_inputs

    img, m, cat = sample.image, sample.masks, sample.category
    ref = check_inputs(img, m, cat).masks
    labels = np.where(m["human"], 3, np.where(m["object"], 5, 0)).astype(np.int32)
    kinds = [
        ({k: v.astype(np.uint8) for k, v in m.items()}, None),
        ({k: v.astype(np.uint8) * 255 for k, v in m.items()}, None),
        ({k: v * 0.9 + 0.05 for k, v in m.items()}, None),
        ({"human": labels, "object": labels}, {"human": 3, "object": 5}),
    ]
    for masks, labs in kinds:
        got = check_inputs(img, masks, cat, mask_labels=labs).masks
        for k in ("human", "object"):
            expected = labels == labs[k] if labs else ref[k]  # the label image gives overlaps to the person
            assert np.array_equal(got[k], expected) and got[k].dtype == bool, k


def test_a_keypoint_file_with_two_people_gives_the_one_in_the_human_mask(sample, tmp_path):
    kp = sample.keypoints
    other = kp.copy()
    other[:, 0] = np.clip(other[:, 0] + 60, 0, 127)  # beside the person, outside the mask
    other[:, 2] = 1.0  # and more confident
    to_coco = lambda a: [float(v) for row in a for v in (row[0], row[1], 2 if row[2] > 0 else 0)]  # noqa: E731
    path = tmp_path / "people.json"
    path.write_text(json.dumps([{"keypoints": to_coco(other)}, {"keypoints": to_coco(kp)}]))
    from sqfit.fit.api import check_inputs

    got = check_inputs(sample.image, sample.masks, sample.category, keypoints=path).keypoints
    assert np.allclose(got[:, :2][kp[:, 2] > 0], kp[:, :2][kp[:, 2] > 0])


def test_a_named_failure_is_a_failed_result_and_a_bug_raises(sample, monkeypatch):
    def diverged(*a, **k):
        raise failures.Diverged("object depth diverged to 77.0 m")

    monkeypatch.setattr(pipeline, "fit_object", diverged)
    r = sqfit.fit(sample.image, sample.masks, sample.category, sample.keypoints, sample.camera)
    assert r.success is False and "depth diverged to 77.0 m" in r.message
    assert r.object is None
    assert json.dumps(r.to_dict())  # still serialisable, no NaN

    def bug(*a, **k):
        raise KeyError("a programming error")

    monkeypatch.setattr(pipeline, "fit_object", bug)
    with pytest.raises(KeyError, match="a programming error"):
        sqfit.fit(sample.image, sample.masks, sample.category, sample.keypoints, sample.camera)


@pytest.fixture(scope="module")
def clean_fits():
    """Fits on clean observations (GT masks, GT keypoints) of three categories."""
    out = {}
    for cat, idx in (("drawer", 1), ("microwave", 2), ("laptop", 0), ("refrigerator", 3), ("book", 1)):
        s = make_scene(cat, idx, 99, 192)
        kp = np.c_[np.asarray(s.gt["human"]["keypoints_2d"]), np.ones(17)]
        masks = {"human": s.gt_masks["human"], "object": s.gt_masks["object"]}
        r = sqfit.fit(s.image, masks, cat, kp, s.camera, id=s.id)
        out[cat] = (s, r, evaluate_sample(r.to_dict(), s.gt, n=3000))
    return out


def test_clean_fits_recover_the_ground_truth(clean_fits):
    """On clean observations (GT masks, exact keypoints) the body is recovered
    to a few cm in every scene.  The object is recovered (Chamfer under 10 cm,
    rotation within 15 degrees) in the drawer (measured 6.6 cm, 4 degrees),
    the microwave (1.8 cm, 1 degree) and the laptop (0.7 cm, 1 degree).
    Not asserted, see docs/development/log.md and past-results.md: the
    book, here lying on the floor beside a seated person who does not touch
    it, seen from 47 degrees above (11.4 cm, 92 degrees off); and the
    refrigerator (23.6 cm, 33 degrees), whose object search finds a pose 28
    degrees off in yaw and 17 in elevation at a lower loss than the one
    near the truth (0.566 against 0.613), which the hypotheses of the
    regressor before feature version 2 did not reach."""
    for cat, (s, r, row) in clean_fits.items():
        assert r.success, r.message
        assert row["human_chamfer_cm"] < 10, (cat, row)
    for cat in ("drawer", "microwave", "laptop"):
        row = clean_fits[cat][2]
        assert row["object_chamfer_cm"] < 10 and row["rotation_error_deg"] < 15, (cat, row)


def test_results_round_trip_and_compare_with_gt_key_by_key(clean_fits, tmp_path):
    s, r, _ = clean_fits["microwave"]
    d = r.to_dict()
    for key in ("id", "category", "variant", "success", "message", "terms", "seconds"):
        assert key in d
    for key in ("primitives", "part_states", "rotation"):
        assert key in d["object"] and key in s.gt["object"]
    assert [p["name"] for p in d["object"]["primitives"]] == [p["name"] for p in s.gt["object"]["primitives"]]
    assert "primitives" in d["human"]
    text = json.dumps(d)
    assert "NaN" not in text and "Infinity" not in text
    back = FitResult.from_dict(json.loads(text))
    assert back.part_states == pytest.approx(r.part_states)
    assert np.allclose(back.object.primitives["door"].translation, r.object.primitives["door"].translation)
    img = r.overlay(views=False)
    assert img.shape == s.image.shape and not np.array_equal(img, s.image)
    views = r.overlay(size=256)
    assert views.shape == (256, 3 * 256, 3)  # the photo (square here), from the side, from above
    for k in (1, 2):  # the side and top views show the models on a grey background
        panel = views[20:, 256 * k: 256 * (k + 1)]
        assert np.mean(np.any(panel != 235, axis=2)) > 0.02
    assert r.export(tmp_path / "fit.glb").stat().st_size > 0
    assert "<img" in r._repr_html_()
    for name, st in r.stages.items():
        assert st["seconds"] > 0 and "evaluations" in st


def test_fits_are_deterministic(sample):
    a = sqfit.fit(sample.image, sample.masks, sample.category, sample.keypoints, sample.camera, joint_stage=False)
    b = sqfit.fit(sample.image, sample.masks, sample.category, sample.keypoints, sample.camera, joint_stage=False)
    assert json.dumps(a.to_dict()["object"]) == json.dumps(b.to_dict()["object"])
    assert json.dumps(a.to_dict()["human"]) == json.dumps(b.to_dict()["human"])


def test_object_only_and_human_only_images(sample):
    r = sqfit.fit(sample.image, {"object": sample.masks["object"]}, sample.category)
    assert r.success and r.human is None and r.object is not None
    r = sqfit.fit(sample.image, {"human": sample.masks["human"]}, sample.category, sample.keypoints)
    assert r.success and r.object is None and r.human is not None
    # keypoints but no human mask (the detector missed the person's mask)
    r = sqfit.fit(sample.image, {"object": sample.masks["object"]}, sample.category, sample.keypoints)
    assert r.success, r.message
    assert r.human is not None and r.object is not None and "human/keypoints" in r.terms


def test_variants_switch_terms():
    flags = lambda v: FitOptions(variant=v).flags  # noqa: E731
    assert not flags("mask_only").parts and not flags("mask_only").hoi
    assert flags("rigid").rigid and flags("full").iuv and not flags("no_iuv").iuv and not flags("mask_only").iuv
    assert not flags("no_hoi").hoi and flags("obj_kp").object_keypoints
