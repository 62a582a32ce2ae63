"""Each fitting term alone: zero at the truth, positive away from it, and a
least-squares solve on that term recovers a known perturbation."""

import casadi as ca
import numpy as np
import pytest

import sqfit
from sqfit import Camera
from sqfit.fit import terms
from sqfit.fit.problem import LeastSquares, dt_lookup
from sqfit.observe import outside_distance
from sqfit.render import render


@pytest.fixture(scope="module")
def human():
    h = sqfit.load_template("human")
    P = h.parameters()
    P.set("tz", 3.5)
    P.set("left_upper_arm.rz", -1.2)
    P.set("right_forearm.ry", 0.8)
    return h, P


def solve_translation(template, P, blocks_fn, start_offset):
    Q = P.copy()
    for p in list(Q):
        Q.set(p.name, vary=p.name in ("tx", "ty", "tz"))
    for ax, d in zip("xyz", start_offset):
        Q.set(f"t{ax}", Q[f"t{ax}"].value + d)
    x = ca.SX.sym("x", 3)
    m = template.pose(Q, x)
    prob = LeastSquares(x, blocks_fn(m, Q.values(x)))
    lo, hi = Q.bounds()
    xv, info = prob.solve(Q.vector(), lo, hi, 100)
    return xv, prob


def test_keypoint_term_recovers_a_translation(human):
    h, P = human
    cam = Camera.default(256, 256)
    kp3 = np.asarray(terms.human_keypoints_3d(h, P.values()), float).reshape(17, 3)
    obs = np.c_[cam.project(kp3), np.ones(17)]
    obs[3, 2] = 0.0  # a missing keypoint is skipped
    r0 = terms.keypoint_residuals([tuple(p) for p in kp3], cam.K, obs, 8.0)
    assert len(r0) == 16 and np.allclose(r0, 0, atol=1e-4)
    shifted = [tuple(p + [0.05, 0, 0]) for p in kp3]
    assert np.all(np.asarray(terms.keypoint_residuals(shifted, cam.K, obs, 8.0)) > 1)
    # bounded: a wild outlier costs at most sigma^2 * confidence
    far = [tuple(p + [5, 0, 0]) for p in kp3]
    assert np.max(np.abs(terms.keypoint_residuals(far, cam.K, obs, 8.0))) <= 8.0
    xv, _ = solve_translation(h, P, lambda m, v: {"kp": (1.0, terms.keypoint_residuals(
        terms.human_keypoints_3d(h, v), cam.K, obs, 8.0))}, (0.1, -0.05, 0.4))
    assert np.allclose(xv, [P["tx"].value, P["ty"].value, P["tz"].value], atol=2e-3)


def test_silhouette_term_recovers_a_translation(human):
    h, P = human
    cam = Camera.default(128, 128)
    m = h.pose(P)
    mask = render({"human": m}, cam).instance == 1
    dt = outside_distance(mask)
    r_true = terms.silhouette_residuals(terms.primitive_samples(m.raw), cam.K, dt_lookup(dt, False))
    assert np.mean(r_true) < 0.3  # samples inside the silhouette (up to interpolation at its edge)
    P2 = P.copy()
    P2.set("tx", P["tx"].value + 0.2)
    r_off = terms.silhouette_residuals(terms.primitive_samples(h.pose(P2).raw), cam.K, dt_lookup(dt, False))
    assert np.mean(r_off) > 5 * max(np.mean(r_true), 0.1)
    look = dt_lookup(dt, True)
    xv, _ = solve_translation(h, P, lambda mm, v: {"sil": (1.0, terms.silhouette_residuals(
        terms.primitive_samples(mm.raw), cam.K, look))}, (0.08, 0.05, 0.0))
    assert abs(xv[0] - P["tx"].value) < 0.02 and abs(xv[1] - P["ty"].value) < 0.02


def test_terms_give_the_same_numbers_for_numpy_and_casadi(human):
    h, P = human
    cam = Camera.default(128, 128)
    x = ca.SX.sym("x", len(P.vector()))
    ms = h.pose(P, x)
    kp_sym = terms.human_keypoints_3d(h, ms.values)
    kp_num = terms.human_keypoints_3d(h, P.values())
    obs = np.c_[np.full((17, 2), 60.0), np.ones(17)]
    f = ca.Function("f", [x], [ca.vertcat(*terms.keypoint_residuals(kp_sym, cam.K, obs, 8.0))])
    assert np.allclose(np.asarray(f(P.vector())).ravel(), terms.keypoint_residuals(kp_num, cam.K, obs, 8.0))


def test_hoi_term_is_zero_for_the_expected_directions_and_grows_with_the_angle():
    kp = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)]
    centres = [(0.0, 0.0, 1.0)]
    R = np.eye(3)
    exp = [[list(np.array(c) - p) / np.linalg.norm(np.array(c) - p)] for p in kp for c in centres]
    gate = [[1.0], [1.0]]
    assert np.allclose(terms.hoi_residuals(kp, centres, R, exp, gate), 0, atol=1e-9)
    moved = [(0.0, 0.0, 1.0)]  # the part centre moves: keypoint 0 still sees it ahead...
    r = terms.hoi_residuals(kp, [(0.5, 0.0, 1.0)], R, exp, gate)
    assert r[0] > 0 and r[1] > 0
    assert terms.hoi_residuals(kp, centres, R, exp, [[0.0], [1.0]]) == pytest.approx([0.0], abs=1e-9)
    # turning the object turns the expected directions with it
    Ry = sqfit.geometry.rotations.matrix_from_axis_angle([0, np.pi / 2, 0])
    rot_c = [tuple(Ry @ np.array(centres[0]))]
    rot_kp = [tuple(Ry @ np.array(p)) for p in kp]
    assert np.allclose(terms.hoi_residuals(rot_kp, rot_c, Ry, exp, gate), 0, atol=1e-9)
    del moved


def test_interpenetration_term_penalises_only_points_inside():
    box = (np.array([0.2, 0.2, 0.2]), np.array([0.5, 0.5]), np.array([0, 0, 3.0]), np.eye(3))
    outside = [(np.array([0.5, 0.0]), np.array([0.0, 0.3]), np.array([3.0, 3.0]))]
    inside = [(np.array([0.05, 0.1]), np.array([0.0, 0.0]), np.array([3.0, 3.05]))]
    assert np.allclose(terms.interpenetration_residuals(outside, {"b": box}), 0)
    r_in = np.asarray(terms.interpenetration_residuals(inside, {"b": box}))
    assert np.all(r_in > 0)
    deeper = [(np.array([0.0]), np.array([0.0]), np.array([3.0]))]
    assert terms.interpenetration_residuals(deeper, {"b": box})[0] > r_in.max()


def test_scale_and_pose_priors():
    assert terms.scale_prior_residuals([0.0, np.log(1.2)]) == [0.0, np.log(1.2)]
    assert terms.pose_prior_residuals({"a": 0.5}, ["a"], [0.1], [0.2]) == [pytest.approx(2.0)]


def test_contact_term_pulls_a_held_object_to_the_hand():
    box = sqfit.Superquadric([0.1, 0.15, 0.03], [0.2, 0.2], [0.0, 0.0, 2.5])
    raw = {"b": (box.size, box.eps, box.translation, box.matrix)}
    wrist = (0.0, 0.0, 2.5 - 0.03)  # on the box's front face
    far_wrist = (5.0, 0.0, 2.5)
    r_touch = terms.contact_residuals([wrist, far_wrist], raw)[0]
    assert 0.0 <= r_touch < 0.03
    r_near = terms.contact_residuals([(0.0, 0.0, 2.3)], raw)[0]  # 17 cm off
    r_far = terms.contact_residuals([(0.0, 0.0, 0.5)], raw)[0]  # 2 m off
    assert r_touch < r_near < r_far <= 0.3  # grows with the distance, bounded by sigma
    # numpy and CasADi give the same number
    x = ca.SX.sym("x", 3)
    f = ca.Function("f", [x], terms.contact_residuals([(x[0], x[1], x[2])], raw))
    assert float(f([0.0, 0.0, 2.3])) == pytest.approx(r_near, rel=1e-9)
    # a least-squares solve on the contact term alone brings the box back to the hand
    t = ca.SX.sym("t", 3)
    moved = {"b": (box.size, box.eps, t, box.matrix)}
    prob = LeastSquares(t, {"contact": (1.0, terms.contact_residuals([wrist], moved))})
    tv, _ = prob.solve(np.array([0.0, 0.0, 2.75]), np.full(3, -10.0), np.full(3, 10.0), 100)
    def gap(t):  # the wrist's distance to the box's front face
        return t[2] - box.size[2] - wrist[2]

    # from 25 cm away to touching, up to the soft minimum's bias (tau log 2 = 2 cm)
    assert gap(np.array([0.0, 0.0, 2.75])) > 0.2 and abs(gap(tv)) < 0.025
