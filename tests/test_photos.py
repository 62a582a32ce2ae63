"""A user's own photos: a plain folder with no ground truth, batch-fitted and
listed by sqfit eval."""

import json

import cv2
import numpy as np
import pytest

import sqfit
from sqfit.cli.main import main
from sqfit.datasets.synth import make_scene

CATS = ("laptop", "door", "drawer", "book", "refrigerator", "trashcan", "microwave", "cardboard")
# cheap fits (the mask guard off: a cheap search may miss the mask, and the guard is not under test here)
FAST = ["yaw_hypotheses=4", "keep_hypotheses=1", "search_evals=30", "max_nfev=8", "human_flip=False",
        "proxy_rounds=0", "elevation_hypotheses=[15.0]", "object_iou_min=0.0"]


def coco(kp):
    """A COCO person annotation of COCO-17 (17, 3): flat x, y, v."""
    return {"keypoints": [float(v) for x, y, c in kp for v in (x, y, 2 if c > 0 else 0)], "category_id": 1}


def write_photo_folder(root, cats=CATS, size=96):
    (root / "images").mkdir(parents=True)
    (root / "masks").mkdir()
    (root / "keypoints").mkdir()
    rows = ["id,category"]
    for k, cat in enumerate(cats):
        s = make_scene(cat, k, 31, size)
        sid = f"photo{k:02d}"
        cv2.imwrite(str(root / "images" / f"{sid}.jpg"), s.image[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])
        for which in ("human", "object"):
            cv2.imwrite(str(root / "masks" / f"{sid}_{which}.png"), s.masks[which].astype(np.uint8) * 255)
        # a detector's output: the person, and a spurious one beside them
        other = s.keypoints.copy()
        other[:, 0] = np.clip(other[:, 0] + 40, 0, size - 1)
        (root / "keypoints" / f"{sid}.json").write_text(json.dumps([coco(other), coco(s.keypoints)]))
        rows.append(f"{sid},{cat}")
    (root / "categories.csv").write_text("\n".join(rows) + "\n")
    return root


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    return write_photo_folder(tmp_path_factory.mktemp("photos") / "my_photos")


def test_a_photo_folder_loads_as_samples_without_ground_truth(photos):
    ds = sqfit.datasets.load(photos)
    assert len(ds) == len(CATS) and ds.ids[0] == "photo00"
    s = ds[0]
    assert s.category == "laptop" and s.gt is None and s.image.shape == (96, 96, 3)
    assert s.masks["human"].dtype == bool and s.masks["human"].any()
    assert s.camera.width == 96 and s.keypoints.shape == (17, 3)
    with pytest.raises(ValueError, match="only the split 'test'"):
        sqfit.datasets.load(photos, "train")


def test_a_folder_of_photos_batch_fits_and_eval_lists_it(photos, tmp_path, capsys):
    out = tmp_path / "R"
    args = ["-q", "batch", str(photos), "--out", str(out), "--workers", "2", "--overlays"]
    assert main(args + [a for o in FAST for a in ("--option", o)]) == 0
    results = sorted(p.name for p in out.glob("photo*.json"))
    assert results == [f"photo{k:02d}.json" for k in range(len(CATS))]
    for k, cat in enumerate(CATS):
        d = json.loads((out / f"photo{k:02d}.json").read_text())
        assert d["success"] and d["category"] == cat and d["human"] and d["object"]
        assert cv2.imread(str(out / f"photo{k:02d}.png")).shape == (256, 3 * 256, 3)
    capsys.readouterr()
    assert main(["eval", str(out), "--format", "json"]) == 0
    captured = capsys.readouterr()
    assert "nothing to score" in captured.err
    rows = json.loads(captured.out)
    assert len(rows) == len(CATS) and all(r["success"] for r in rows)
    ious = [r["human_mask_iou"] for r in rows]
    assert all(0.0 <= v <= 1.0 for v in ious) and np.median(ious) > 0.3  # the fits explain their masks


def test_a_photo_without_an_object_mask_or_a_category(tmp_path):
    root = write_photo_folder(tmp_path / "p", cats=("laptop", "door"), size=64)
    (root / "masks" / "photo00_object.png").unlink()  # a photo of a person alone
    (root / "categories.csv").write_text("id,category\nphoto00,laptop\n")  # photo01 has none
    out = tmp_path / "R"
    assert main(["-q", "batch", str(root), "--out", str(out), "--workers", "1"]
                + [a for o in FAST for a in ("--option", o)]) == 1
    alone = json.loads((out / "photo00.json").read_text())
    assert alone["success"] and alone["human"] and alone["object"] is None
    err = json.loads((out / "photo01.error.json").read_text())
    assert err["kind"] == "input" and "photo01" in err["message"] and "categories.csv" in err["message"]
    # one category for the whole folder fits both
    out2 = tmp_path / "R2"
    assert main(["-q", "batch", str(root), "--out", str(out2), "--workers", "1", "--category", "door"]
                + [a for o in FAST for a in ("--option", o)]) == 0
    assert json.loads((out2 / "photo01.json").read_text())["category"] == "door"


def test_png_masks_stored_as_0_1_and_jpeg_masks_read_alike(tmp_path):
    from sqfit.observe.readers import read_mask_image

    m = np.zeros((40, 50), np.uint8)
    m[10:30, 5:25] = 1
    cv2.imwrite(str(tmp_path / "a.png"), m)
    cv2.imwrite(str(tmp_path / "b.png"), m * 255)
    cv2.imwrite(str(tmp_path / "c.jpg"), m * 255, [cv2.IMWRITE_JPEG_QUALITY, 70])
    a, b, c = (read_mask_image(tmp_path / n) for n in ("a.png", "b.png", "c.jpg"))
    assert np.array_equal(a, m > 0) and np.array_equal(b, m > 0)
    assert np.mean(c == (m > 0)) > 0.98  # the JPEG's smeared edges thresholded at 127


def test_a_photo_batch_resumes(tmp_path):
    root = write_photo_folder(tmp_path / "p", cats=("laptop", "door", "drawer"), size=64)
    out = tmp_path / "R"
    fast = [a for o in FAST for a in ("--option", o)]
    assert main(["-q", "batch", str(root), "--out", str(out), "--workers", "1"] + fast) == 0
    kept = (out / "photo00.json").read_text()
    (out / "photo01.json").unlink()  # as if the batch had been killed before writing it
    assert main(["-q", "batch", str(root), "--out", str(out), "--workers", "1", "--resume"] + fast) == 0
    assert (out / "photo01.json").exists() and (out / "photo00.json").read_text() == kept  # only the missing one refitted
