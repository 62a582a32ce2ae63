import json
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

import sqfit
from sqfit.datasets import DatasetError, load, load_behave_frame
from sqfit.datasets.corrupt import NoiseModel, corrupt_mask, detect_keypoints
from sqfit.datasets.synth import ARM_PARTS, make_scene, split_ids, synthesize
from sqfit.evaluation.metrics import mask_iou, primitives
from sqfit.observe.readers import BODY25_TO_COCO17, read_keypoints
from sqfit.render import render
from sqfit.datasets.sample import sample_path


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    synthesize(out, 3, seed=11, size=96, workers=1, categories=["laptop", "drawer"], progress=False)
    return out


def test_objects_nobody_holds_lie_flat_on_the_floor():
    """A hand-held category's object in a scene apart from the person lies
    on the floor on its broadest face: its lowest surface point at the
    floor (y = 0 of the world, the standing person's soles), nothing below
    it, and its root's thinnest axis vertical."""
    from sqfit.evaluation.metrics import sample_model
    from sqfit.fit.scene import floor_from_human
    from sqfit.geometry.rotations import matrix_from_quaternion

    h, seen = sqfit.load_template("human"), set()
    for c, indices in (("big_scissors", (2, 8, 15)), ("book", (16,)), ("pizza_box", (3, 8, 9))):
        t = sqfit.load_template(c)
        for s in (make_scene(c, i, 2474, size=64) for i in indices):
            if s.gt["scene"]["interaction"] != "apart" or s.gt["scene"]["posture"] != "standing":
                continue
            P = h.parameters()
            for k, v in s.gt["human"]["parameters"].items():
                P.set(k, v)
            p0, up = floor_from_human(P)
            height = (sample_model(s.gt["object"]["primitives"], 4000, 0)[0] - p0) @ up
            assert -0.01 < height.min() < 0.01, (c, height.min())
            R = matrix_from_quaternion(s.gt["object"]["rotation"]) @ t.root.matrix
            assert abs(R[:, int(np.argmin(t.root.size))] @ up) > 0.95  # the sizes' jitter keeps the thinnest axis
            seen.add(c)
    assert seen == {"big_scissors", "book", "pizza_box"}


def test_seated_people_have_their_feet_on_the_floor():
    """A person seated on a chair (apart from the object, or watching a
    laptop) rests both soles on the floor that the chair stands on: the
    chair's lowest point is level with the lowest point of the feet."""
    from sqfit.evaluation.metrics import sample_model
    from sqfit.fit.scene import floor_from_human

    h = sqfit.load_template("human")
    for c, i in (("door", 7), ("big_scissors", 0)):
        s = make_scene(c, i, 2474, size=64)
        assert s.gt["scene"]["posture"] == "seated" and s.gt["furniture"]
        P = h.parameters()
        for k, v in s.gt["human"]["parameters"].items():
            P.set(k, v)
        p0, up = floor_from_human(P)
        chair = (sample_model(s.gt["furniture"], 4000, 0)[0] - p0) @ up
        assert abs(chair.min()) < 0.01, (c, chair.min())


def test_scenes_are_deterministic_in_the_seed():
    a, b = make_scene("microwave", 3, 5, 64), make_scene("microwave", 3, 5, 64)
    assert np.array_equal(a.image, b.image) and np.array_equal(a.keypoints, b.keypoints)
    assert json.dumps(a.gt) == json.dumps(b.gt)
    c = make_scene("microwave", 4, 5, 64)
    assert not np.array_equal(a.image, c.image)


def test_split_proportions_are_70_30_and_deterministic():
    tr, te = split_ids("door", 20, 3)
    assert len(tr) == 14 and len(te) == 6 and not set(tr) & set(te)
    assert (tr, te) == split_ids("door", 20, 3)
    assert split_ids("door", 20, 4) != (tr, te)


def test_gt_primitives_are_in_the_camera_frame():
    """Re-rendering gt.json's records reproduces the clean visible masks."""
    for cat, idx in (("refrigerator", 0), ("book", 1), ("murphy_bed", 2)):
        s = make_scene(cat, idx, 21, 128)
        models = [(1, primitives(s.gt["human"]["primitives"])), (2, primitives(s.gt["object"]["primitives"]))]
        r = render(models, s.camera)
        assert mask_iou(r.instance == 1, s.gt_masks["human"]) > 0.99
        assert mask_iou(r.instance == 2, s.gt_masks["object"]) > 0.99
        t = sqfit.load_template(cat)
        assert set(s.gt["object"]["part_states"]) == {p.name for p in t.leaves}
        for leaf in t.leaves:
            lo, hi = leaf.joint.limits
            assert lo - 1e-9 <= s.gt["object"]["part_states"][leaf.name] <= hi + 1e-9


def test_interactions_touch_or_keep_their_distance():
    reach = [s for s in (make_scene(c, i, 31, 64) for c in ("refrigerator", "drawer", "microwave") for i in range(4))
             if s.gt["scene"]["interaction"] == "reach"]  # not the people standing apart
    assert len(reach) >= 6
    d = [s.gt["scene"]["hand_to_handle_m"] for s in reach]
    assert np.median(d) < 0.05  # inverse kinematics puts the hand on the handle
    postures = set()
    for i in range(6):
        s = make_scene("laptop", i, 31, 64)
        assert s.gt["scene"]["interaction"] == "watch"
        h = np.vstack([p.sample(300, 0)[0] for p in primitives(s.gt["human"]["primitives"])])
        o = np.vstack([p.sample(300, 0)[0] for p in primitives(s.gt["object"]["primitives"])])
        gap = np.min(np.linalg.norm(h[:, None] - o[None], axis=-1))
        postures.add(s.gt["scene"]["posture"])
        if s.gt["scene"]["posture"] == "standing":
            assert gap > 0.3  # watching a laptop from in front of its table
        else:  # seated at the table, the hands on it beside the laptop: near it, and so recorded
            assert gap < 0.3
            assert min(s.gt["contact"]["left_m"], s.gt["contact"]["right_m"]) < 0.3
    assert postures == {"standing", "seated"}


def test_reaching_people_stand_outside_the_object_and_are_seen_as_recorded():
    """An open hood's or lid's free edge lies over the car (or the can):
    the person reaching for it stands clear of the object, arms aside, and
    the recorded visible share of the person is what the image shows."""
    scenes = [make_scene(c, i, 31, 128) for c in ("car_hood", "car_trunk", "trashcan") for i in range(4)]
    reach = [s for s in scenes if s.gt["scene"]["interaction"] == "reach"]
    assert len(reach) >= 6
    for s in reach:
        obj = primitives(s.gt["object"]["primitives"])
        for rec in s.gt["human"]["primitives"]:
            if rec["name"] not in ARM_PARTS:
                centre = np.asarray(rec["translation"], float)[None]
                assert min(float(o.implicit(centre)[0]) for o in obj) > 1.0, (s.gt["id"], rec["name"])
    for s in scenes:
        alone = render([(1, primitives(s.gt["human"]["primitives"]))], s.camera).instance == 1
        seen = np.count_nonzero(s.gt_masks["human"]) / np.count_nonzero(alone)
        assert abs(s.gt["scene"]["visible_fraction_human"] - seen) < 0.05, s.gt["id"]


def test_keypoint_noise_rates_match_the_documented_model():
    noise = NoiseModel()
    rng = np.random.default_rng(0)
    H = W = 256
    depth = np.full((H, W), 5.0)  # nothing in front: every keypoint visible
    n_img = 3000
    drops = swaps_all = swapped_pairs = 0
    err = []
    for _ in range(n_img):
        kp2 = rng.uniform(20, 230, (17, 2))
        det, info = detect_keypoints(kp2, np.full(17, 3.0), depth, rng, noise)
        drops += info["dropped"].sum()
        if info["swapped"].sum() == 16:
            swaps_all += 1
        elif info["swapped"].any():
            swapped_pairs += info["swapped"].sum() / 2
        ok = ~info["dropped"] & ~info["swapped"] & ~info["outlier"]
        err.append((det[ok, :2] - kp2[ok]).ravel())
        assert np.all(det[info["dropped"]] == 0)
        c = det[~info["dropped"], 2]
        assert np.all((c >= noise.kp_conf_visible[0]) & (c <= noise.kp_conf_visible[1]))
    n = 17 * n_img
    rate = drops / n
    assert abs(rate - noise.kp_drop_visible) < 4 * np.sqrt(noise.kp_drop_visible / n)
    assert abs(swaps_all / n_img - noise.kp_swap_all_rate) < 4 * np.sqrt(noise.kp_swap_all_rate / n_img)
    pair_rate = swapped_pairs / (8 * n_img * (1 - noise.kp_swap_all_rate))
    assert abs(pair_rate - noise.kp_swap_pair_rate) < 0.01
    assert abs(np.std(np.concatenate(err)) - noise.kp_sigma_px) < 0.1
    # occluded and outside keypoints
    depth2 = np.full((H, W), 1.0)
    kp2 = np.vstack([rng.uniform(20, 230, (16, 2)), [[-50.0, 10.0]]])
    det, info = detect_keypoints(kp2, np.full(17, 3.0), depth2, rng, noise)
    assert info["occluded"][:16].all() and not info["inside"][16] and np.all(det[16] == 0)


def test_mask_noise_stays_within_its_model():
    noise = NoiseModel()
    rng = np.random.default_rng(1)
    m = np.zeros((256, 256), bool)
    cv2.ellipse(m.view(np.uint8), (128, 128), (60, 90), 0, 0, 360, 1, -1)
    ious, holes = [], 0
    for _ in range(300):
        c = corrupt_mask(m, rng, noise)
        ious.append(mask_iou(c, m))
        inner = cv2.erode(m.astype(np.uint8), np.ones((25, 25), np.uint8)).astype(bool)
        holes += (~c & inner).any()
    ious = np.array(ious)
    assert np.median(ious) > 0.9 and ious.min() > 0.5
    # holes inside the mask appear at about the documented rate (chunks add a few)
    rate = holes / 300
    assert noise.mask_hole_rate - 0.1 < rate < noise.mask_hole_rate + noise.mask_chunk_rate + 0.1
    assert np.array_equal(corrupt_mask(np.zeros((8, 8), bool), rng), np.zeros((8, 8), bool))


def test_loader_round_trip(small_dataset):
    meta = json.loads((small_dataset / "dataset.json").read_text())
    assert meta["format_version"] == 1 and meta["counts"]["laptop"] == {"train": 2, "test": 1}
    test = load(small_dataset, "test")
    assert len(test) == 2 and len(load(small_dataset, "train")) == 4
    s = test[0]
    scene = make_scene(s.category, int(s.id.rsplit("_", 1)[1]), 11, 96)
    assert np.array_equal(s.image, scene.image)
    assert np.array_equal(s.masks["human"], scene.masks["human"])
    assert np.allclose(s.keypoints, scene.keypoints)
    assert np.allclose(s.camera.K, scene.camera.K)
    assert s.gt["object"]["part_states"] == scene.gt["object"]["part_states"]
    parts = s.part_masks("object")
    assert set(parts) == set(scene.gt["iuv_index"]["object"])
    for name, m in parts.items():
        assert np.array_equal(m, scene.gt_masks["parts"][f"object/{name}"])
    hp = s.part_masks("human")
    assert np.array_equal(hp["head"], scene.gt_masks["parts"]["human/head"])
    d = s.depth()
    assert np.allclose(d[np.isfinite(d)], scene.depth[np.isfinite(scene.depth)], atol=6e-4)


def test_loader_errors_name_the_sample_and_file(small_dataset, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(small_dataset, bad)
    sid = load(bad, "test").ids[0]
    (bad / "samples" / sid / "object_mask.png").unlink()
    with pytest.raises(DatasetError, match=f"{sid}.*object_mask.png"):
        load(bad, "test")[0]
    (bad / "samples" / sid / "object_mask.png").write_bytes(b"not a png")
    with pytest.raises(DatasetError, match=f"{sid}.*corrupt image object_mask.png"):
        load(bad, "test")[0]
    (bad / "samples" / sid / "object_mask.png").write_bytes((small_dataset / "samples" / sid / "object_mask.png").read_bytes())
    (bad / "samples" / sid / "gt.json").write_text("{")
    with pytest.raises(DatasetError, match=f"{sid}.*corrupt JSON gt.json"):
        load(bad, "test")[0]
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "nowhere")
    (bad / "splits" / "test.txt").unlink()
    with pytest.raises(DatasetError, match="splits/test.txt"):
        load(bad, "test")


def test_behave_style_capture(tmp_path):
    frame = tmp_path / "Date01_Sub01_laptop_typing" / "t0003.000"
    frame.mkdir(parents=True)
    img = np.full((60, 80, 3), 100, np.uint8)
    cv2.imwrite(str(frame / "k1.color.jpg"), img)
    person = np.zeros((60, 80), np.uint8)
    person[10:50, 10:30] = 255
    obj = np.zeros((60, 80), np.uint8)
    obj[20:40, 40:70] = 255
    cv2.imwrite(str(frame / "k1.person_mask.jpg"), person, [cv2.IMWRITE_JPEG_QUALITY, 60])
    cv2.imwrite(str(frame / "k1.obj_mask.jpg"), obj, [cv2.IMWRITE_JPEG_QUALITY, 60])
    body25 = np.zeros((25, 3))
    body25[:, 0] = np.arange(25)  # x = BODY_25 index, to check the mapping
    body25[:, 2] = 0.9
    (frame / "k1.color.json").write_text(json.dumps({"body_joints": body25.ravel().tolist()}))
    s = load_behave_frame(frame)
    assert s.category == "laptop" and s.gt is None
    assert mask_iou(s.masks["human"], person > 127) > 0.97
    assert mask_iou(s.masks["object"], obj > 127) > 0.97
    assert np.array_equal(s.keypoints[:, 0], np.array(BODY25_TO_COCO17, float))
    assert s.camera.width == 80 and s.camera.height == 60
    (frame / "k1.obj_mask.jpg").unlink()
    with pytest.raises(DatasetError, match="k1.obj_rend_mask.jpg"):
        load_behave_frame(frame)


def behave_capture(root, sequence, kinect="k2", size=(96, 128)):
    """A frame in BEHAVE's layout: sequences/<sequence>/t0001.000/kN.* and
    calibs/<Date>/intrinsics/<N>/calibration.json for a 2048 x 1536 colour camera."""
    H, W = size
    frame = root / "sequences" / sequence / "t0001.000"
    frame.mkdir(parents=True)
    cv2.imwrite(str(frame / f"{kinect}.color.jpg"), np.full((H, W, 3), 90, np.uint8))
    person, obj = np.zeros((H, W), np.uint8), np.zeros((H, W), np.uint8)
    person[10:80, 20:50] = 255
    obj[40:90, 70:120] = 255
    cv2.imwrite(str(frame / f"{kinect}.person_mask.jpg"), person)
    cv2.imwrite(str(frame / f"{kinect}.obj_rend_mask.jpg"), obj)
    inside, outside = np.zeros((25, 3)), np.zeros((25, 3))
    inside[:, :2], inside[:, 2] = (35.0, 45.0), 0.6  # in the person mask
    outside[:, :2], outside[:, 2] = (100.0, 10.0), 0.9  # a more confident bystander
    people = [{"pose_keypoints_2d": p.ravel().tolist()} for p in (outside, inside)]
    (frame / f"{kinect}.color.json").write_text(json.dumps({"people": people}))
    calib = root / "calibs" / sequence.split("_")[0] / "intrinsics" / kinect[1:]
    calib.mkdir(parents=True)
    (calib / "calibration.json").write_text(json.dumps({"color": {
        "width": 2048, "height": 1536, "fx": 979.8, "fy": 979.8, "cx": 1018.9, "cy": 779.5}}))
    return frame


def test_behave_frames_as_they_ship(tmp_path):
    frame = behave_capture(tmp_path, "Date03_Sub04_trashbin")
    s = load_behave_frame(frame, kinect="k2")
    assert s.category == "trashcan"  # BEHAVE's trashbin
    assert s.masks["object"][60, 100] and not s.masks["object"][20, 30] and s.masks["human"][20, 30]
    assert np.allclose(s.keypoints[s.keypoints[:, 2] > 0, :2], (35.0, 45.0))  # the person in the mask
    # the capture's intrinsics, scaled to the 128 x 96 copy of the 2048 x 1536 frame
    assert s.camera.K[0, 0] == pytest.approx(979.8 / 16) and s.camera.width == 128
    assert s.camera.K[0, 2] == pytest.approx((1018.9 + 0.5) / 16 - 0.5)
    box = behave_capture(tmp_path / "b", "Date01_Sub02_boxmedium_hand", kinect="k0")
    assert load_behave_frame(box, kinect="k0").category == "cardboard"
    chair = behave_capture(tmp_path / "c", "Date01_Sub02_chairwood_sit", kinect="k0")
    with pytest.raises(ValueError, match="chairwood.*trashbin -> trashcan"):
        load_behave_frame(chair, kinect="k0")
    assert load_behave_frame(chair, kinect="k0", category="storage").category == "storage"


def test_keypoint_file_formats(tmp_path):
    kp = np.column_stack([np.arange(17.0), np.arange(17.0) + 100, np.full(17, 2.0)])
    (tmp_path / "coco.json").write_text(json.dumps({"annotations": [{"keypoints": kp.ravel().tolist()}]}))
    a = read_keypoints(tmp_path / "coco.json")
    assert np.allclose(a[:, :2], kp[:, :2]) and np.all(a[:, 2] == 1.0)
    body = np.zeros((25, 3))
    body[:, 1] = np.arange(25)
    body[:, 2] = 0.5
    (tmp_path / "op.json").write_text(json.dumps({"people": [{"pose_keypoints_2d": body.ravel().tolist()}]}))
    b = read_keypoints(tmp_path / "op.json")
    assert b[5, 1] == 5 and b[6, 1] == 2  # left shoulder is BODY_25 5, right is 2
    (tmp_path / "bad.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="not a recognised"):
        read_keypoints(tmp_path / "bad.json")


def test_synth_command_line(tmp_path):
    run = lambda *a: subprocess.run([sys.executable, "-m", "sqfit", *a], capture_output=True, text=True)  # noqa: E731
    out = tmp_path / "ds"
    for args, word in ((["--per-category", "0", "--seed", "1"], "per-category"),
                       (["--per-category", "1", "--seed", "-1"], "seed")):
        r = run("synth", str(out), *args)
        assert r.returncode == 2 and word in r.stderr
    r = run("synth", "/proc/sqfit-cannot-write", "--per-category", "1", "--seed", "1")
    assert r.returncode == 2 and "not writable" in r.stderr
    r = run("-q", "synth", str(out), "--per-category", "1", "--seed", "1", "--size", "48", "--categories", "book")
    assert r.returncode == 0, r.stderr
    r = run("-q", "synth", str(out), "--per-category", "1", "--seed", "1", "--size", "48", "--categories", "book")
    assert r.returncode == 2 and "--overwrite" in r.stderr
    r = run("-q", "synth", str(out), "--per-category", "1", "--seed", "2", "--size", "48", "--categories", "book",
            "--overwrite")
    assert r.returncode == 0
    assert json.loads((out / "dataset.json").read_text())["generator"]["seed"] == 2


def test_embedded_sample_is_complete():
    p = sample_path()
    meta = json.loads((p / "dataset.json").read_text())
    assert meta["categories"] == sqfit.categories()
    assert all(c == {"train": 2, "test": 2} for c in meta["counts"].values())
    test = load(p, "test")
    assert len(test) == 36
    s = test[0]
    assert s.image.shape == (128, 128, 3) and s.gt["category"] == s.category
