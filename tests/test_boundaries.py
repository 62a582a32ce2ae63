"""Property tests at sqfit's boundaries: whatever comes in, the answer is a
ValueError or FileNotFoundError that names the argument, or a valid value;
never a traceback from deep inside, and never NaN in a successful result."""

import json

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import sqfit
from sqfit.fit.api import check_inputs
from sqfit.observe.readers import read_people

H, W = 24, 32
ARGUMENTS = ("image", "masks", "keypoints", "camera", "category", "object_keypoints", "mask_labels")
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

dtypes = st.sampled_from([np.bool_, np.uint8, np.int32, np.int64, np.float32, np.float64, np.complex64])
floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
masks_any = st.one_of(
    hnp.arrays(dtypes, st.sampled_from([(H, W), (H, W, 1), (H, W, 3), (W, H), (H,), (0, 0)])),
    hnp.arrays(np.uint8, (H, W), elements=st.sampled_from([0, 1, 255, 7])),
    st.builds(lambda m: m.astype(np.uint8) * 255, hnp.arrays(np.bool_, (H, W))),
    st.builds(lambda m: m.astype(float), hnp.arrays(np.bool_, (H, W))),
    st.just(np.ones((H, W), bool)), st.just(np.zeros((H, W), bool)), st.none(), st.text(max_size=3),
)
keypoints_any = st.one_of(
    st.none(), hnp.arrays(np.float64, st.sampled_from([(17, 3), (17, 2), (25, 3), (0,)]), elements=floats),
    hnp.arrays(np.float64, (17, 3), elements=st.floats(-100, 200)), st.lists(st.integers(), max_size=5),
)
cameras_any = st.one_of(
    st.none(), st.just(sqfit.Camera.default(W, H)),
    st.fixed_dictionaries({"K": hnp.arrays(np.float64, st.sampled_from([(3, 3), (2, 2)]), elements=floats).map(
        lambda a: a.tolist()), "width": st.integers(-5, 40) | floats | st.text(max_size=2),
        "height": st.integers(-5, 40)}),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2), st.integers(),
)


def _names_an_argument(exc):
    return any(a in str(exc) for a in ARGUMENTS)


@settings(max_examples=300, **SETTINGS)
@given(human=masks_any, obj=masks_any, keypoints=keypoints_any, camera=cameras_any,
       category=st.sampled_from(["laptop", "door", "fridge", ""]))
def test_fit_inputs_are_checked_at_the_boundary(human, obj, keypoints, camera, category):
    image = np.full((H, W, 3), 128, np.uint8)
    masks = {k: v for k, v in (("human", human), ("object", obj)) if v is not None}
    try:
        obs = check_inputs(image, masks, category, keypoints, camera)
    except (ValueError, FileNotFoundError) as exc:
        assert _names_an_argument(exc), str(exc)
        return
    assert obs.masks and all(m.dtype == bool and m.shape == (H, W) and m.any() for m in obs.masks.values())
    assert obs.keypoints is None or (obs.keypoints.shape == (17, 3) and np.all(np.isfinite(obs.keypoints)))
    assert np.all(np.isfinite(obs.camera.K)) and (obs.camera.width, obs.camera.height) == (W, H)


json_values = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=4),
                           lambda kids: st.lists(kids, max_size=20) | st.dictionaries(
                               st.sampled_from(["people", "pose_keypoints_2d", "keypoints", "annotations",
                                                "body_joints", "format", "x"]), kids, max_size=4), max_leaves=60)


@settings(max_examples=300, **SETTINGS)
@given(doc=json_values, cut=st.integers(0, 400))
def test_keypoint_files_give_people_or_an_error_naming_the_file(tmp_path, doc, cut):
    path = tmp_path / "kp.json"
    text = json.dumps(doc)
    path.write_text(text[: cut] if cut < len(text) and cut % 3 == 0 else text)  # truncated now and then
    try:
        people = read_people(path)
    except ValueError as exc:
        assert str(path) in str(exc)
        return
    assert people and all(p.shape == (17, 3) and np.all(np.isfinite(p)) for p in people)


@settings(max_examples=200, **SETTINGS)
@given(d=cameras_any)
def test_camera_records_give_a_camera_or_a_value_error(d):
    try:
        cam = sqfit.Camera.from_dict(d)
    except ValueError:
        return
    assert np.all(np.isfinite(cam.K)) and cam.width >= 1 and cam.height >= 1


@settings(max_examples=40, **SETTINGS)
@given(image=st.sampled_from(["ok", "truncated", "empty", "text"]), mask=st.sampled_from(["ok", "small", "none",
                                                                                          "truncated", "label"]),
       csv=st.sampled_from(["ok", "missing", "garbage", "unknown"]), kp=st.sampled_from(["none", "ok", "garbage"]))
def test_photo_folders_give_samples_or_errors_naming_the_photo(tmp_path_factory, image, mask, csv, kp):
    root = tmp_path_factory.mktemp("photos")
    for d in ("images", "masks", "keypoints"):
        (root / d).mkdir()
    png = cv2.imencode(".png", np.full((H, W, 3), 80, np.uint8))[1].tobytes()
    img = {"ok": png, "truncated": png[:40], "empty": b"", "text": b"not an image"}[image]
    (root / "images" / "p1.png").write_bytes(img)
    m = np.zeros((H, W), np.uint8)
    m[4:20, 5:15] = 255
    if mask != "none":
        data = cv2.imencode(".png", m if mask != "small" else m[:10, :10])[1].tobytes()
        (root / "masks" / "p1_human.png").write_bytes(data[:30] if mask == "truncated" else data)
    (root / "categories.csv").write_text({"ok": "id,category\np1,laptop\n", "missing": "id,category\n",
                                          "garbage": "\x00,,,\n", "unknown": "p1,fridge\n"}[csv])
    if kp != "none":
        (root / "keypoints" / "p1.json").write_text("[{\"keypoints\": [1, 2" if kp == "garbage" else
                                                    json.dumps({"keypoints": [10, 10, 2] * 17}))
    try:
        s = sqfit.datasets.load(root)[0]
    except ValueError as exc:  # DatasetError is a ValueError
        assert "p1" in str(exc) or "categories.csv" in str(exc), str(exc)
        return
    assert s.image.shape == (H, W, 3) and s.category == "laptop"
    assert all(v.dtype == bool and v.shape == (H, W) for v in s.masks.values())


@pytest.fixture(scope="module")
def sample():
    from sqfit.datasets.sample import sample_path

    ds = sqfit.datasets.load(sample_path(), "test")
    return ds[ds.ids.index("laptop_0001")]


FAST = dict(yaw_hypotheses=4, keep_hypotheses=1, search_evals=20, max_nfev=5, human_flip=False, proxy_rounds=0,
            elevation_hypotheses=(15.0,))


@settings(max_examples=12, **SETTINGS)
@given(drop=st.sets(st.sampled_from(["human", "object", "keypoints"]), max_size=2),
       erode=st.integers(0, 6), shift=st.integers(-40, 40), noise=st.floats(0, 30))
def test_a_fit_of_damaged_inputs_is_honest(sample, drop, erode, shift, noise):
    """Masks eroded or shifted off their person, keypoints moved out of the
    image: a fit either fails with a reason or succeeds, with finite numbers
    either way."""
    rng = np.random.default_rng(erode + 100 * (shift + 40))
    masks = {}
    for k in ("human", "object"):
        m = cv2.erode(sample.masks[k].astype(np.uint8), np.ones((3, 3), np.uint8), iterations=erode)
        m = np.roll(m, shift, axis=1) > 0
        if k not in drop and m.any():
            masks[k] = m
    kp = sample.keypoints.copy()
    kp[:, :2] += rng.normal(0, noise, (17, 2)) + [shift, 0]
    if not masks:
        return
    try:
        r = sqfit.fit(sample.image, masks, sample.category, None if "keypoints" in drop else kp, sample.camera, **FAST)
    except ValueError as exc:
        assert _names_an_argument(exc)
        return
    text = json.dumps(r.to_dict())
    assert "NaN" not in text and "Infinity" not in text  # a failed fit may keep the stages before the failure
    if not r.success:
        assert r.message
