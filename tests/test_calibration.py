"""Calibration scores of posteriors against the ground truth."""

import json

import numpy as np
import pytest

from sqfit.datasets.sample import sample_path
from sqfit.posterior import calibration


def test_ece_and_reliability_of_known_probabilities():
    p = np.array([0.1] * 10 + [0.9] * 10)
    y = np.array([0] * 9 + [1] + [1] * 9 + [0])  # both bins exactly calibrated
    assert calibration.expected_calibration_error(p, y) == pytest.approx(0.0)
    assert calibration.reliability(p, y) == [(0.1, 0.1, 10), (0.9, 0.9, 10)]
    y_wrong = 1 - y  # always wrong by 0.8
    assert calibration.expected_calibration_error(p, y_wrong) == pytest.approx(0.8)


def _posterior_about(gt, shift, width, flip_p=0.0):
    """A posterior JSON centred ``shift`` off the truth's depth with
    quantiles ``width`` wide, facing the truth's way."""
    from sqfit.geometry.rotations import axis_angle_from_matrix, matrix_from_quaternion

    R = matrix_from_quaternion(gt["object"]["rotation"])
    rv = axis_angle_from_matrix(R).tolist()
    tz = gt["object"]["parameters"]["tz"] + shift
    q = {"5%": tz - width, "25%": tz - width / 3, "50%": tz, "75%": tz + width / 3, "95%": tz + width}
    f = R[:, 2]
    mean = {**{f"rot_{a}": v for a, v in zip("xyz", rv)}, "tx": gt["object"]["translation"][0],
            "ty": gt["object"]["translation"][1], "tz": tz, "log_sx": 0.0, "log_sy": 0.0, "log_sz": 0.0}
    return {"parameters": ["rot_x", "rot_y", "rot_z", "tx", "ty", "tz"], "intervals": {"tz": q},
            "yaw_reference": float(np.arctan2(f[0], f[2])), "reference": rv + [0.0] * 3,
            "flip_probability": flip_p, "ess": {"tz": 300.0},
            "modes": [{"weight": 1.0, "front": f.tolist(), "mean": mean}]}


def test_score_reads_coverage_and_flips_from_the_json():
    gt = json.loads((sample_path() / "samples" / "laptop_0001" / "gt.json").read_text())
    inside = calibration.score(_posterior_about(gt, 0.05, 0.2), gt)
    assert inside["inside"]["tz"] == (True, True) and not inside["flipped"] and inside["mass_on_truth"] == 1.0
    assert inside["best_mode_object_chamfer_cm"] < 10.0  # the truth's pose, 5 cm deeper, at template size
    half = calibration.score(_posterior_about(gt, 0.15, 0.2), gt)
    assert half["inside"]["tz"] == (False, True)
    out = calibration.score(_posterior_about(gt, 0.5, 0.2), gt)
    assert out["inside"]["tz"] == (False, False)
    s = calibration.summarise([inside, half, out])
    assert s["depth"]["cover90"] == pytest.approx(2 / 3) and s["depth"]["cover50"] == pytest.approx(1 / 3)
    assert s["flip"]["brier"] == pytest.approx(0.0)


def test_a_symmetric_box_turned_onto_its_twin_is_not_flipped():
    """The cardboard box turned half about its up axis is the same box:
    not flipped against the truth, for the calibration as for the
    evaluation; the door turned the same way is."""
    import sqfit
    from sqfit.geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle, matrix_from_quaternion
    from sqfit.posterior.posterior import flipped, front_directions

    R = matrix_from_axis_angle([3.0, 0.2, 0.0])
    twin = axis_angle_from_matrix(R @ matrix_from_axis_angle([0.0, np.pi, 0.0]))
    box, door = sqfit.load_template("cardboard"), sqfit.load_template("door")
    np.testing.assert_allclose(front_directions(box), [[0, 0, 1], [0, 0, -1]], atol=1e-12)
    assert len(front_directions(door)) == 1 and len(front_directions()) == 1
    assert not flipped(twin, R[:, 2], front_directions(box)) and flipped(twin, R[:, 2], front_directions(door))
    assert flipped(np.array([twin, np.zeros(3)]), R[:, 2]).shape == (2,)
    gt = json.loads((sample_path() / "samples" / "laptop_0001" / "gt.json").read_text())
    post = _posterior_about(gt, 0.0, 0.2)
    post["reference"][:3] = axis_angle_from_matrix(
        matrix_from_quaternion(gt["object"]["rotation"]) @ matrix_from_axis_angle([0.0, np.pi, 0.0])).tolist()
    assert calibration.score(post, gt)["flipped"]  # a laptop has no twin
    assert not calibration.score(post, {**gt, "category": "cardboard"})["flipped"]
