import copy
import json
import math

import numpy as np
import pytest

from sqfit import metrics
from sqfit.geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle, quaternion_from_matrix
from sqfit.datasets.sample import sample_path


@pytest.fixture(scope="module")
def gt():
    p = sample_path() / "samples" / "refrigerator_0001" / "gt.json"
    return json.loads(p.read_text())


def shifted(records, d):
    out = copy.deepcopy(records)
    for r in out:
        r["translation"] = (np.asarray(r["translation"]) + d).tolist()
    return out


def test_chamfer_of_a_model_with_itself_is_zero(gt):
    for key in ("human", "object"):
        assert metrics.chamfer_cm(gt[key]["primitives"], gt[key]["primitives"]) == 0.0
    row = metrics.evaluate_sample(gt, gt)
    for k in ("human_chamfer_cm", "object_chamfer_cm", "rotation_error_deg", "part_state_error",
              "translation_error_cm"):
        assert row[k] == pytest.approx(0.0, abs=1e-9)
    assert row["human_chamfer_aligned_cm"] < 0.05 and row["flip"] is False


@pytest.mark.parametrize("d_cm", [3.0, 10.0])
def test_a_known_translation_of_a_sphere(d_cm):
    """A sphere of radius r moved by d << r: a point's distance to the moved
    surface is d |cos theta|, whose mean over the sphere is d / 2 (plus the
    sampling floor, about 0.1 cm)."""
    rec = [{"name": "s", "size": [0.5, 0.5, 0.5], "eps": [1, 1], "translation": [0, 0, 3], "rotation": [1, 0, 0, 0]}]
    c = metrics.chamfer_cm(shifted(rec, [0, 0, d_cm / 100]), rec)
    assert c == pytest.approx(0.5 * d_cm, rel=0.1)


@pytest.mark.parametrize("d_cm", [2.0, 10.0])
def test_a_known_translation_of_a_scene(gt, d_cm):
    """Every point has a partner exactly d away, so Chamfer <= d; sliding along
    flat sides makes it smaller (0.1 d to 0.9 d measured), never zero."""
    for key in ("human", "object"):
        for direction in np.eye(3):
            c = metrics.chamfer_cm(shifted(gt[key]["primitives"], direction * d_cm / 100), gt[key]["primitives"])
            assert 0.05 * d_cm < c <= 1.02 * d_cm


def test_human_height_normalisation(gt):
    g = copy.deepcopy(gt)
    g["human"]["height"] = 1.75 / 2  # a GT human half as tall: distances doubled
    pred = {"human": {"primitives": shifted(gt["human"]["primitives"], [0.05, 0, 0])}}
    a = metrics.evaluate_sample(pred, gt)["human_chamfer_cm"]
    b = metrics.evaluate_sample(pred, g)["human_chamfer_cm"]
    assert b == pytest.approx(2 * a)


def test_procrustes_alignment_removes_a_similarity(gt):
    R = matrix_from_axis_angle([0.1, -0.2, 0.05])
    s, t = 1.1, np.array([0.3, -0.1, 0.4])
    pred = {k: metrics.transform_records(gt[k]["primitives"], s, R, t) for k in ("human", "object")}
    ref = {k: gt[k]["primitives"] for k in ("human", "object")}
    al = metrics.aligned_chamfer_cm(pred, ref)
    assert al["human"] < 0.1 and al["object"] < 0.1
    assert metrics.chamfer_cm(pred["object"], ref["object"]) > 10


def test_rotation_flip_and_part_state_errors(gt):
    R = matrix_from_axis_angle([0, math.radians(150), 0])
    q = quaternion_from_matrix(R)
    assert metrics.rotation_error_deg(q, [1, 0, 0, 0]) == pytest.approx(150)
    assert metrics.is_flip(150) and not metrics.is_flip(30)
    e = metrics.part_state_errors({"door": 0.5, "drawer": 0.30}, {"door": 0.4, "drawer": 0.25},
                                  {"door": "revolute", "drawer": "prismatic"})
    assert e["door"] == pytest.approx(math.degrees(0.1)) and e["drawer"] == pytest.approx(5.0)
    assert metrics.mask_iou(np.ones((4, 4), bool), np.eye(4, dtype=bool)) == pytest.approx(0.25)
    with pytest.raises(ValueError, match="shape"):
        metrics.mask_iou(np.ones((4, 4)), np.ones((3, 3)))


def test_tables_per_category_and_mean():
    rows = [
        {"category": "door", "human_chamfer_cm": 1.0, "object_chamfer_cm": 4.0, "flip": False, "rotation_error_deg": 10.0},
        {"category": "door", "human_chamfer_cm": 3.0, "object_chamfer_cm": 6.0, "flip": True, "rotation_error_deg": 170.0},
        {"category": "laptop", "human_chamfer_cm": 2.0, "object_chamfer_cm": None, "flip": None, "rotation_error_deg": None},
    ]
    summ = metrics.summarise(rows)
    assert summ["categories"]["door"]["human_chamfer_cm"] == 2.0
    assert summ["categories"]["door"]["flip"] == 0.5
    assert summ["categories"]["laptop"]["object_chamfer_cm"] is None
    assert summ["mean"]["human_chamfer_cm"] == 2.0  # mean over categories
    md = metrics.format_table(summ)
    assert "| door | 2 |" in md and "| mean |" in md
    assert metrics.format_table(summ, "csv").splitlines()[0].startswith("category,n,")
    assert json.loads(metrics.format_table(summ, "json"))["mean"]["n"] == 3


def test_part_state_errors_by_joint_type():
    from sqfit.evaluation.report import _joint_type_section, joint_type_errors

    rows = [{"success": True, "category": "drawer", "part_state_errors": {"drawer": 3.0}},
            {"success": True, "category": "refrigerator", "part_state_errors": {"door": 10.0, "freezer_door": 20.0}},
            {"success": False, "category": "laptop", "part_state_errors": {"lid": 99.0}}]
    assert joint_type_errors(rows) == {"prismatic": [3.0], "revolute": [10.0, 20.0]}
    table = "\n".join(_joint_type_section({"full": rows, "rigid": rows[:1]}))
    assert "| full | 1 | 3.00 | 3.00 | 2 | 15.00 | 15.00 |" in table
    assert "| rigid | 1 | 3.00 | 3.00 |  | | " in table


def test_nearest_distances_are_exact_for_a_model_far_from_a_thin_sheet():
    # a door-like sheet of points and queries half a metre to a metre away:
    # where a k-d tree is slowest, the distances must still be the brute
    # force's
    rng = np.random.default_rng(3)
    sheet = np.c_[rng.uniform(0, 0.9, 3000), rng.uniform(0, 2.0, 3000), rng.normal(0, 1e-3, 3000)]
    queries = rng.normal([0.4, 1.0, 0.8], 0.3, (400, 3))
    brute = np.sqrt(((queries[:, None, :] - sheet[None]) ** 2).sum(-1)).min(1)
    np.testing.assert_allclose(metrics.nearest_distances(sheet, queries), brute, rtol=1e-12, atol=1e-15)
    assert metrics.chamfer(sheet, sheet) == 0.0


def test_a_primitives_area_and_its_samples_come_from_one_triangle_grid():
    from sqfit.geometry import superquadric as sq

    size, eps = np.array([0.3, 0.2, 0.5]), np.array([0.4, 1.3])
    # the ellipsoid's area (Thomsen's formula, within about 1%)
    a, b, c = (0.3, 0.2, 0.5)
    p = 1.6075
    ellipsoid = 4 * math.pi * (((a * b) ** p + (a * c) ** p + (b * c) ** p) / 3) ** (1 / p)
    assert sq.surface_area(size, np.array([1.0, 1.0])) == pytest.approx(ellipsoid, rel=0.015)
    # and the default grid's area is within 0.5% of a far finer grid's,
    # as surface_area says, also for a nearly square box
    for e in ([0.1, 0.1], [0.4, 1.3]):
        fine = sq.surface_area(size, np.array(e), grid=(240, 480))
        assert sq.surface_area(size, np.array(e)) == pytest.approx(fine, rel=0.005)
    area = sq.surface_area(size, eps)
    tris, twice = sq._grid_triangles(size, eps, (48, 96))
    assert len(tris) == sum(len(t) for t in twice) and not tris.flags.writeable
    assert area == pytest.approx(0.5 * sum(t.sum() for t in twice), rel=1e-12)
    pts, _ = sq.sample_surface(500, size, eps, np.zeros(3), np.eye(3), rng=0)
    F = sq.inside_outside_local((pts[:, 0], pts[:, 1], pts[:, 2]), size, eps)
    np.testing.assert_allclose(F, 1.0, atol=1e-6)


def _object_record(name, values):
    import sqfit

    t = sqfit.load_template(name)
    posed = t.pose(t.parameters_at(values))
    return {"primitives": posed.records(), "rotation": posed.records()[0]["rotation"],
            "part_states": t.part_states(t.parameters_at(values)),
            "joint_types": {p.name: p.joint.type for p in t.leaves}}


def test_a_pose_the_template_cannot_tell_from_the_truth_is_scored_as_the_truth():
    """The cardboard box turned half about its up axis with its flaps'
    states exchanged is the same surface: no rotation error, no flip, no
    part error.  The door turned the same way is a flip."""
    truth = {"rot_x": 3.0, "rot_y": 0.2, "front_flap.q": 0.3, "back_flap.q": 2.5}
    turned = {**truth, "front_flap.q": 2.5, "back_flap.q": 0.3}
    R = matrix_from_axis_angle([3.0, 0.2, 0.0]) @ matrix_from_axis_angle([0.0, math.pi, 0.0])
    turned.update(zip(("rot_x", "rot_y", "rot_z"), axis_angle_from_matrix(R)))
    gt, pred = _object_record("cardboard", truth), _object_record("cardboard", turned)
    assert metrics.chamfer_cm(pred["primitives"], gt["primitives"]) < 0.5
    plain = metrics.pose_errors(pred, gt)
    assert plain[0] == pytest.approx(180.0, abs=1e-6) and max(plain[1].values()) > 100
    rot, parts = metrics.pose_errors(pred, gt, metrics.category_template("cardboard"))
    assert rot < 1e-6 and max(parts.values()) < 1e-6
    door_truth = {"rot_x": 3.0, "rot_y": 0.2, "door.q": 0.5}
    door = _object_record("door", {**door_truth, **dict(zip(("rot_x", "rot_y", "rot_z"), axis_angle_from_matrix(
        matrix_from_axis_angle([3.0, 0.2, 0.0]) @ matrix_from_axis_angle([0.0, math.pi, 0.0]))))})
    rot, _ = metrics.pose_errors(door, _object_record("door", door_truth), metrics.category_template("door"))
    assert metrics.is_flip(rot)
    # evaluate_sample scores the same way, by the ground truth's category
    row = metrics.evaluate_sample({"object": pred}, {"category": "cardboard", "object": gt, "human": {
        "primitives": []}, "contact": None}, n=500)
    assert row["rotation_error_deg"] < 1e-6 and row["flip"] is False and row["part_state_error"] < 1e-6
