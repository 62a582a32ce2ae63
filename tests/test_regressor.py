"""The feature regressor: features, training, the model file, sqfit.regress
and the fit's use of it."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import sqfit
from sqfit.datasets.sample import sample_path
from sqfit.geometry.rotations import matrix_from_axis_angle, rotation_angle_between
from sqfit.geometry.view import view_angles, view_rotation
from sqfit.regressor import ModelError, Regression, Regressor, load_model, regress
from sqfit.regressor.features import BLOCKS, FEATURE_VERSION, LENGTH, features
from sqfit.regressor.model import YAW_BINS, fit_ridge, fit_softmax, soft_labels, softmax_probs, with_bias
from sqfit.regressor.targets import sample_targets
from sqfit.regressor.training import train


@pytest.fixture(scope="module")
def embedded():
    return sqfit.datasets.load(sample_path(), "test")


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A small generated training set and the model trained on it."""
    from sqfit.datasets.synth import synthesize

    root = tmp_path_factory.mktemp("reg") / "ds"
    synthesize(root, 12, 321, size=96, train_fraction=1.0, categories=["laptop", "refrigerator"], progress=False)
    ds = sqfit.datasets.load(root, "train")
    return root, ds, train(ds, seed=3, command="test")


def test_features_are_deterministic_and_of_fixed_length(embedded):
    s = embedded[0]
    x = features(s.image, s.masks, s.category, s.keypoints, s.camera)
    assert x.shape == (LENGTH,) == (sum(n for _, n in BLOCKS),)
    assert np.all(np.isfinite(x))
    assert np.array_equal(x, features(s.image, s.masks, s.category, s.keypoints, s.camera))
    # the keypoint blocks move with the keypoints, the category block with the category
    y = features(s.image, s.masks, s.category, None, s.camera)
    start = sum(n for name, n in BLOCKS[:[b for b, _ in BLOCKS].index("keypoints_touching")])
    assert not np.array_equal(x[start:start + 102], y[start:start + 102])
    other = "door" if s.category != "door" else "laptop"
    assert not np.array_equal(x[-18:], features(s.image, s.masks, other, s.keypoints, s.camera)[-18:])


def _block(x, name):
    names = [b for b, _ in BLOCKS]
    start = sum(n for _, n in BLOCKS[:names.index(name)])
    return x[start:start + dict(BLOCKS)[name]]


def test_the_keypoints_go_to_the_touching_block_when_a_wrist_is_on_the_object(embedded):
    """The same keypoint layout, its right wrist moved onto the object mask's
    centre or a person's height away from the mask: the layout goes into
    keypoints_touching in the first case and keypoints_apart in the second,
    split by the fit's contact probability."""
    from sqfit.regressor.features import touching

    s = next(s for s in embedded if s.keypoints is not None and s.masks.get("human") is not None)
    ys, xs = np.nonzero(s.masks["object"])
    wrist = 10  # COCO17 right_wrist
    height = np.ptp(np.nonzero(s.masks["human"].any(axis=1))[0])
    on, far = s.keypoints.copy(), s.keypoints.copy()
    on[:, 2] = far[:, 2] = 0.9
    on[:, :2] += np.array([xs.mean(), ys.mean()]) - s.keypoints[wrist, :2]
    far[:, 0] += xs.max() + 1.5 * height - s.keypoints[:, 0].min()  # every keypoint right of the mask
    p_on, p_far = (touching(s.image, s.masks, k, s.camera) for k in (on, far))
    assert p_on > 0.95 and p_far < 0.05
    for kp, p in ((on, p_on), (far, p_far)):
        x = features(s.image, s.masks, s.category, kp, s.camera)
        whole = _block(x, "keypoints_touching") + _block(x, "keypoints_apart")
        assert np.allclose(_block(x, "keypoints_touching"), p * whole)
        assert np.abs(whole).sum() > 1.0
    assert touching(s.image, s.masks, None, s.camera) == 0.5


def test_features_refuse_an_empty_or_missing_object_mask(embedded):
    s = embedded[0]
    with pytest.raises(ValueError, match=r"masks\['object'\] is empty"):
        features(s.image, {**s.masks, "object": np.zeros_like(s.masks["object"])}, s.category)
    with pytest.raises(ValueError, match=r"masks\['object'\] is missing"):
        features(s.image, {"human": s.masks["human"]}, s.category)
    with pytest.raises(ValueError, match="category must be one of"):
        features(s.image, s.masks, "sofa")


@pytest.mark.parametrize("theta,elevation,ray", [(0.0, 0.1, (0, 0, 1)), (2.5, 0.4, (0.3, -0.2, 1.0)),
                                                 (-1.2, -0.2, (-0.4, 0.3, 1.0)), (3.1, 0.7, (0.1, 0.5, 1.0))])
def test_view_angles_invert_view_rotation(theta, elevation, ray):
    t, e = view_angles(view_rotation(theta, elevation, ray), ray)
    assert abs((t - theta + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    assert abs(e - elevation) < 1e-9


def test_targets_describe_the_ground_truth_rotation(embedded):
    from sqfit.regressor.targets import mask_ray

    s = embedded[3]
    theta, cont, parts = sample_targets(s)
    p = s.gt["object"]["parameters"]
    R = matrix_from_axis_angle(np.array([p["rot_x"], p["rot_y"], p["rot_z"]]))
    # the embedded objects stand upright: yaw and elevation along the ray give the rotation back
    err = math.degrees(rotation_angle_between(view_rotation(theta, cont[0], mask_ray(s.masks["object"], s.camera)), R))
    assert err < 1.0
    assert all(0.0 <= u <= 1.0 for u in parts.values())


def test_soft_labels_and_ridge():
    Y = soft_labels(np.array([0.0, math.pi]))
    assert np.allclose(Y.sum(axis=1), 1.0) and Y[0].argmax() == 0 and Y[1].argmax() == YAW_BINS // 2
    rng = np.random.default_rng(0)
    Z = rng.normal(size=(80, 5))
    y = Z @ np.array([1.0, -2.0, 0.0, 0.5, 0.0]) + 3.0 + 0.01 * rng.normal(size=80)
    w, loo = fit_ridge(Z, y)
    assert loo < 0.1
    assert np.allclose(Z @ w[:-1] + w[-1], y, atol=0.2)


def test_train_predict_round_trip(small, tmp_path):
    _, ds, model = small
    assert model.meta["samples"] == len(ds) and model.meta["command"] == "test"
    path = tmp_path / "m.npz"
    model.save(path)
    loaded = Regressor.load(path)
    assert loaded.meta["command"] == "test" and loaded.meta["feature_version"] == FEATURE_VERSION
    s = ds[0]
    x = features(s.image, s.masks, s.category, s.keypoints, s.camera)
    p0, c0, *_ = model.predict(x, s.category)
    p1, c1, *_ = loaded.predict(x, s.category)
    assert np.allclose(p0, p1, atol=1e-4) and np.allclose(c0, c1, atol=1e-3)
    # it learned its training set: the true yaw's bin is far more probable than a uniform guess
    hits = []
    for k in range(len(ds)):
        s = ds[k]
        r = regress(s.image, s.masks, s.category, s.keypoints, s.camera, model=loaded)
        theta, _, _ = sample_targets(s)
        hits.append(r.yaw_probabilities[int(round(theta / (2 * math.pi / YAW_BINS))) % YAW_BINS])
    assert np.mean(hits) > 5.0 / YAW_BINS


def test_model_file_errors_say_how_to_retrain(small, tmp_path):
    _, _, model = small
    with pytest.raises(ModelError, match="sqfit train-regressor"):
        Regressor.load(tmp_path / "missing.npz")
    path = tmp_path / "m.npz"
    model.save(path)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(ModelError, match="unreadable.*sqfit train-regressor"):
        Regressor.load(truncated)
    old = Regressor(**{**model.__dict__, "meta": dict(model.meta)})
    old.save(path)
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    meta = json.loads(str(arrays["meta"]))
    meta["feature_version"] = FEATURE_VERSION + 1
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    with pytest.raises(ModelError, match=f"feature version {FEATURE_VERSION + 1}.*sqfit train-regressor"):
        Regressor.load(path)


def test_regress_with_the_shipped_model(embedded):
    s = embedded[embedded.ids.index("laptop_0001")]
    r = regress(s.image, s.masks, s.category, s.keypoints, s.camera)
    assert r.yaw_probabilities.shape == (YAW_BINS,) and abs(r.yaw_probabilities.sum() - 1) < 1e-9
    assert 0.0 <= r.flip_probability <= 1.0 and len(r.yaw_modes(2)) >= 1
    lo, hi = sqfit.load_template("laptop").part("lid").joint.limits
    assert lo <= r.part_states["lid"] <= hi
    assert r.rotation.shape == (3, 3)
    back = Regression.from_dict(json.loads(json.dumps(r.to_dict())))
    assert np.allclose(back.rotation, r.rotation)
    assert "train-regressor" in load_model().meta["command"]
    with pytest.raises(ValueError, match=r"masks\['object'\]"):
        regress(s.image, {"human": s.masks["human"]}, s.category)
    with pytest.raises(ValueError, match="category"):
        regress(s.image, s.masks, "sofa")


def test_the_fit_starts_from_the_regressor_and_can_do_without(embedded):
    s = embedded[embedded.ids.index("laptop_0001")]
    fast = dict(keep_hypotheses=1, search_evals=40, max_nfev=10, human_flip=False)
    full = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera, **fast)
    blind = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera, variant="no_regressor", **fast)
    off = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera, regressor=False, **fast)
    only = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera, variant="regressor_only", **fast)
    assert full.regression is not None and blind.regression is None and off.regression is None
    assert full.stages["object"]["hypotheses"] < blind.stages["object"]["hypotheses"]
    assert off.stages["object"]["hypotheses"] == blind.stages["object"]["hypotheses"]
    assert "joint" not in only.stages and only.success
    # regressor_only is the regressor's rotation, placed on the mask
    q = sqfit.FitResult.from_dict(only.to_dict())
    R = matrix_from_axis_angle(np.array([q.object.params[f"rot_{a}"].value for a in "xyz"]))
    assert math.degrees(rotation_angle_between(R, only.regression.rotation)) < 1e-3
    with pytest.raises(ModelError, match="sqfit train-regressor"):
        sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera, regressor_model="/nonexistent/m.npz")


def test_categories_without_samples_do_not_change_the_softmax():
    """Categories absent from the training set keep zero weights, and the
    weights of the others are those of a model that knows only them."""
    rng = np.random.default_rng(4)
    Z = with_bias(rng.normal(size=(40, 6)))
    theta = np.arctan2(Z[:, 1], Z[:, 0]) % (2 * np.pi)  # a yaw the features tell
    cats = np.where(np.arange(40) < 25, 3, 7)
    Y = soft_labels(theta)
    W0, Wc = fit_softmax(Z, cats, Y, (1e-3, 1e-2), 18)
    assert not Wc[[c for c in range(18) if c not in (3, 7)]].any()
    W0_two, Wc_two = fit_softmax(Z, np.where(cats == 3, 0, 1), Y, (1e-3, 1e-2), 2)
    np.testing.assert_allclose(W0, W0_two, atol=1e-8)
    np.testing.assert_allclose(Wc[[3, 7]], Wc_two, atol=1e-8)
    P = softmax_probs(Z, cats, W0, Wc)
    assert np.mean(np.sum(Y * np.log(P), axis=1)) > np.log(1.0 / YAW_BINS) + 0.5  # it learnt the yaw


def test_train_regressor_command(small, tmp_path):
    root, _, _ = small
    out = tmp_path / "model.npz"
    r = subprocess.run([sys.executable, "-m", "sqfit", "-q", "train-regressor", str(root), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert Regressor.load(out).meta["command"] == f"sqfit -q train-regressor {root} --out {out}"
    r = subprocess.run([sys.executable, "-m", "sqfit", "train-regressor", str(tmp_path / "none")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "does not exist" in r.stderr


def test_the_posterior_also_starts_from_the_regressors_yaw_modes(embedded):
    from sqfit.posterior.sampling import regressor_starts
    from sqfit.posterior.settings import SamplerSettings

    s = embedded[embedded.ids.index("laptop_0001")]
    r = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera, keep_hypotheses=1, search_evals=40,
                  max_nfev=10, human_flip=False)
    z_fit = np.arange(9 + 1, dtype=float)  # any vector of the laptop's search space
    starts = regressor_starts(r, z_fit, SamplerSettings())
    modes = [m for m in r.regression.yaw_modes(2) if m[1] >= SamplerSettings().min_mode_weight]
    assert len(starts) == len(modes) >= 1
    for z, (theta, _) in zip(starts, modes):
        assert np.array_equal(z[3:], z_fit[3:])  # only the rotation is the regressor's
        expected = view_rotation(theta, r.regression.elevation, r.regression.ray)
        assert math.degrees(rotation_angle_between(matrix_from_axis_angle(z[:3]), expected)) < 1e-3
    no_regressor = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera, regressor=False,
                             keep_hypotheses=1, search_evals=40, max_nfev=10, human_flip=False)
    assert regressor_starts(no_regressor, z_fit, SamplerSettings()) == []
