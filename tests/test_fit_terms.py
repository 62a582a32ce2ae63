"""Each fitting term alone: zero at the truth, positive away from it, and a
least-squares solve on that term recovers a known perturbation."""

import casadi as ca
import numpy as np
import pytest

import sqfit
from sqfit import Camera
from sqfit.fit import FitOptions, terms
from sqfit.fit.terms import image as image_terms
from sqfit.fit.problem import DenseEvaluator, Inputs, LeastSquares, bilinear, dt_lookup
from sqfit.geometry.superquadric import radial_distance
from sqfit.observe.maps import outside_distance
from sqfit.render import render

_O = FitOptions()
SIGMA, REACH, SCALE, TAU = _O.contact_sigma_m, _O.reach_m, _O.reach_scale_m, _O.contact_tau_m


def _contact(points, raw):
    return terms.contact_residuals(terms.contact_distance(points, raw, TAU), SIGMA)


def _reach(points, raw):
    return terms.reach_residuals(terms.contact_distance(points, raw, TAU), REACH, SCALE)


@pytest.fixture(scope="module")
def human():
    h = sqfit.load_template("human")
    P = h.parameters()
    P.set("tz", 3.5)
    P.set("left_upper_arm.rz", -1.2)
    P.set("right_forearm.ry", 0.8)
    return h, P


def solve_translation(template, P, blocks_fn, start_offset, maps=None):
    Q = P.copy()
    for p in list(Q):
        Q.set(p.name, vary=p.name in ("tx", "ty", "tz"))
    for ax, d in zip("xyz", start_offset):
        Q.set(f"t{ax}", Q[f"t{ax}"].value + d)
    x = ca.SX.sym("x", 3)
    m = template.pose(Q, x)
    if maps is None:
        prob = LeastSquares(x, blocks_fn(m, Q.values(x)))
    else:  # the terms read image maps through the problem's inputs
        inputs = Inputs()
        prob = LeastSquares(x, blocks_fn(m, Q.values(x), inputs), inputs).bind(maps=maps)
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
    r_true = terms.silhouette_residuals(terms.primitive_samples(m.raw), cam.K, dt_lookup(dt))
    assert np.mean(r_true) < 0.3  # samples inside the silhouette (up to interpolation at its edge)
    P2 = P.copy()
    P2.set("tx", P["tx"].value + 0.2)
    r_off = terms.silhouette_residuals(terms.primitive_samples(h.pose(P2).raw), cam.K, dt_lookup(dt))
    assert np.mean(r_off) > 5 * max(np.mean(r_true), 0.1)
    xv, _ = solve_translation(h, P, lambda mm, v, inp: {"sil": (1.0, image_terms.outside(
        inp, *terms.sample_projections(terms.primitive_samples(mm.raw), cam.K), "dt"))}, (0.08, 0.05, 0.0), maps={"dt": dt})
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
    logs = [0.0, np.log(1.2), np.log(0.9)]
    r = terms.scale_prior_residuals(logs)
    assert r == logs  # at share 1, the log scales themselves ...
    split = terms.scale_prior_residuals(logs, 1.0 - 1e-12)  # ... and the split's squares sum to theirs there
    assert sum(v * v for v in split) == pytest.approx(sum(v * v for v in logs))
    # the proportions cost less at a lower share; the overall size costs the same
    assert sum(v * v for v in terms.scale_prior_residuals(logs, 0.25)) < sum(v * v for v in r)
    same = [np.log(1.1)] * 3  # a uniformly larger object has no proportions to weigh
    def cost(logs, share=1.0):
        return sum(v * v for v in terms.scale_prior_residuals(logs, share))
    assert cost(same, 0.25) == pytest.approx(cost(same))
    x = ca.SX.sym("x", 3)  # numpy and CasADi give the same numbers
    f = ca.Function("f", [x], terms.scale_prior_residuals([x[0], x[1], x[2]], 0.25))
    assert np.ravel(f(logs)).tolist() == pytest.approx(terms.scale_prior_residuals(logs, 0.25))
    with pytest.raises(ValueError, match="scale_aspect_share"):
        FitOptions(scale_aspect_share=-1.0)
    assert terms.pose_prior_residuals({"a": 0.5}, ["a"], [0.1], [0.2]) == [pytest.approx(2.0)]


def test_contact_term_pulls_a_held_object_to_the_hand():
    box = sqfit.Superquadric([0.1, 0.15, 0.03], [0.2, 0.2], [0.0, 0.0, 2.5])
    raw = {"b": (box.size, box.eps, box.translation, box.matrix)}
    wrist = (0.0, 0.0, 2.5 - 0.03)  # on the box's front face
    far_wrist = (5.0, 0.0, 2.5)
    r_touch = _contact([wrist, far_wrist], raw)[0]
    assert 0.0 <= r_touch < 0.1  # within 3 cm: about d / sigma
    r_near = _contact([(0.0, 0.0, 2.3)], raw)[0]  # 17 cm off
    r_far = _contact([(0.0, 0.0, 0.5)], raw)[0]  # 2 m off
    assert r_touch < r_near < r_far <= 1.0  # grows with the distance, bounded by 1
    # numpy and CasADi give the same number
    x = ca.SX.sym("x", 3)
    f = ca.Function("f", [x], _contact([(x[0], x[1], x[2])], raw))
    assert float(f([0.0, 0.0, 2.3])) == pytest.approx(r_near, rel=1e-9)
    # a least-squares solve on the contact term alone brings the box back to the hand
    t = ca.SX.sym("t", 3)
    moved = {"b": (box.size, box.eps, t, box.matrix)}
    prob = LeastSquares(t, {"contact": (1.0, _contact([wrist], moved))})
    tv, _ = prob.solve(np.array([0.0, 0.0, 2.75]), np.full(3, -10.0), np.full(3, 10.0), 100)
    def gap(t):  # the wrist's distance to the box's front face
        return t[2] - box.size[2] - wrist[2]

    # from 25 cm away to touching, up to the soft minimum's bias (tau log 2 = 2 cm)
    assert gap(np.array([0.0, 0.0, 2.75])) > 0.2 and abs(gap(tv)) < 0.025


def test_bilinear_lookup_and_its_derivatives():
    from scipy.ndimage import map_coordinates

    rng = np.random.default_rng(0)
    img = rng.random((20, 30))
    u, v = rng.uniform(-2, 31, 200), rng.uniform(-2, 21, 200)
    val, du, dv = bilinear(img, u, v)
    ref = map_coordinates(img, [np.clip(v, 0, 19), np.clip(u, 0, 29)], order=1, mode="nearest")
    assert np.allclose(val, ref)
    # derivatives against central differences, away from pixel boundaries and the border
    inside = (u > 0.5) & (u < 28.5) & (v > 0.5) & (v < 18.5) & (np.abs(u - np.round(u)) > 0.01) \
        & (np.abs(v - np.round(v)) > 0.01)
    h = 1e-4
    fd_u = (bilinear(img, u + h, v)[0] - bilinear(img, u - h, v)[0]) / (2 * h)
    fd_v = (bilinear(img, u, v + h)[0] - bilinear(img, u, v - h)[0]) / (2 * h)
    assert np.allclose(du[inside], fd_u[inside], atol=1e-6) and np.allclose(dv[inside], fd_v[inside], atol=1e-6)
    assert np.all(du[(u < 0) | (u > 29)] == 0)  # clamped: flat outside


def assert_jacobian_matches_differences(prob, x0, J, eps=1e-6):
    """Each column of ``J`` against central differences of the residuals."""
    for k in range(len(x0)):
        d = np.zeros_like(x0)
        d[k] = eps
        fd = (prob.residuals(x0 + d) - prob.residuals(x0 - d)) / (2 * eps)
        assert np.allclose(J[:, k], fd, atol=1e-3 * max(1.0, np.abs(fd).max()))


def test_a_problem_with_map_inputs_has_the_exact_jacobian(human):
    """The linearised lookup gives the bilinear map's value and derivative
    at every point: residuals match the numpy term and the Jacobian matches
    finite differences of the residuals."""
    h, P = human
    cam = Camera.default(128, 128)
    dt = outside_distance(render({"human": h.pose(P)}, cam).instance == 1)
    Q = P.copy()
    for p in list(Q):
        Q.set(p.name, vary=p.name in ("tx", "ty", "tz", "left_upper_arm.rz"))
    x = ca.SX.sym("x", len(Q.vector()))
    inputs = Inputs()
    res = image_terms.outside(inputs, *terms.sample_projections(terms.primitive_samples(h.pose(Q, x).raw), cam.K), "dt", 3.0)
    prob = LeastSquares(x, {"sil": (1.0, res)}, inputs).bind(maps={"dt": dt})
    x0 = Q.vector() + np.array([0.07, -0.04, 0.1, 0.2])
    Q0 = Q.updated(x0)
    r_np = terms.silhouette_residuals(terms.primitive_samples(h.pose(Q0).raw), cam.K, dt_lookup(dt), 3.0)
    assert np.allclose(prob.residuals(x0), r_np, atol=1e-9)
    J = prob.jacobian(x0)
    assert_jacobian_matches_differences(prob, x0, J)
    with pytest.raises(RuntimeError, match="bind"):
        LeastSquares(x, {"sil": (1.0, res)}, inputs).residuals(x0)
    with pytest.raises(ValueError, match="maps missing"):
        LeastSquares(x, {"sil": (1.0, res)}, inputs).bind()


def test_a_pointwise_block_matches_the_graph_and_its_jacobian(human):
    """Coverage through ``Inputs.pointwise`` (compiled for one contour point,
    chained with the projections' Jacobian in numpy) gives the residuals of
    the numeric formula and of the same residuals built into the graph, the
    same Jacobian as the graph's, and one that finite differences confirm;
    its weight scales it like any block's."""
    from sqfit.observe.maps import contour_points

    h, P = human
    cam = Camera.default(128, 128)
    contour = contour_points(render({"human": h.pose(P)}, cam).instance == 1, n=12)
    Q = P.copy()
    for p in list(Q):
        Q.set(p.name, vary=p.name in ("tx", "ty", "tz", "left_upper_arm.rz"))
    x = ca.SX.sym("x", len(Q.vector()))
    samples = terms.primitive_samples(h.pose(Q, x).raw)
    inputs = Inputs()
    pts = inputs.array("contour", (12, 2))
    us, vs = terms.sample_projections(samples, cam.K)
    n = len(us)
    pw = inputs.pointwise(lambda z, row: terms.soft_coverage(z[:n], z[n:], row[0], row[1], 1.0), us + vs, pts)
    prob = LeastSquares(x, {"cov": (4.0, pw)}, inputs).bind(contour=contour)
    graph = LeastSquares(x, {"cov": (4.0, terms.coverage_residuals(contour, samples, cam.K, 1.0))})
    x0 = Q.vector() + np.array([0.05, -0.03, 1.5, 0.3])
    r_np = terms.coverage_residuals(contour, terms.primitive_samples(h.pose(Q.updated(x0)).raw), cam.K, 1.0)
    r = prob.residuals(x0)
    assert r.shape == (12,) and np.abs(r).max() > 1.0  # pushed back 1.5 m: uncovered
    assert np.allclose(r, 2.0 * np.asarray(r_np), atol=1e-9)
    assert np.allclose(r, graph.residuals(x0), atol=1e-9)
    J = prob.jacobian(x0)
    assert J.shape == (12, 4) and np.allclose(J, graph.jacobian(x0), atol=1e-8)
    assert_jacobian_matches_differences(prob, x0, J)
    assert prob.terms(x0)["cov"] == pytest.approx(float(np.sum(r ** 2)))
    with pytest.raises(ValueError, match="rows"):
        inputs.pointwise(lambda z, row: z[0], us, np.zeros((0, 2)))


def test_one_built_problem_serves_any_observations(human):
    """Keypoints as inputs: the same built problem, bound to two sets of
    detections, gives the residuals of the numeric term for each (missing
    keypoints cost nothing)."""
    h, P = human
    cam = Camera.default(256, 256)
    x = ca.SX.sym("x", len(P.vector()))
    inputs = Inputs()
    kp_in = inputs.array("kp", (17, 3))
    sig = inputs.array("sigma", (1,))[0]
    prob = LeastSquares(x, {"kp": (1.0, terms.keypoint_residuals(
        terms.human_keypoints_3d(h, P.values(x)), cam.K, kp_in, sig))}, inputs)
    kp3 = terms.human_keypoints_3d(h, P.values())
    rng = np.random.default_rng(3)
    for trial in range(2):
        obs = np.c_[cam.project(np.asarray(kp3, float)) + rng.normal(0, 4, (17, 2)), rng.uniform(0.2, 1, 17)]
        obs[rng.integers(17), 2] = 0.0
        sigma = 8.0 + 4 * trial
        r = prob.bind(kp=obs, sigma=[sigma]).residuals(P.vector())
        ref = terms.keypoint_residuals(kp3, cam.K, obs, sigma)
        assert np.allclose(np.sort(np.abs(r))[1:], np.sort(np.abs(ref)), atol=1e-9)  # one zero row: the missing one
        assert np.isclose(np.sum(r ** 2), np.sum(np.square(ref)))
    with pytest.raises(ValueError, match="inputs missing"):
        prob.bind(kp=obs)


def test_robust_silhouette_is_bounded_by_its_scale():
    dt = np.tile(np.arange(50, dtype=float), (10, 1))  # distance grows to the right
    samples = [(np.array([0.0, 0.5, 2.0]), np.zeros(3), np.full(3, 3.0))]
    K = Camera.default(50, 10).K
    plain = np.asarray(terms.silhouette_residuals(samples, K, dt_lookup(dt)))
    robust = np.asarray(terms.silhouette_residuals(samples, K, dt_lookup(dt), 4.0))
    assert np.all(np.diff(plain) > 0) and plain.max() > 20
    assert np.all(robust <= 4.0) and np.all(np.diff(robust) > 0)
    assert robust[0] == pytest.approx(plain[0] * 4 / np.sqrt(16 + plain[0] ** 2))


def test_coverage_term_sees_a_model_too_small_for_its_mask(human):
    """Contour points of the mask with model samples around them cost
    nothing; a model too small (too far) for its mask leaves them uncovered.
    With a chunk of the mask lost, the robust silhouette and the coverage
    together bring a start 0.8 m too far back to the person."""
    from sqfit.observe.maps import contour_points

    h, P = human
    cam = Camera.default(256, 256)
    mask = render({"human": h.pose(P)}, cam).instance == 1
    contour = contour_points(mask, n=32)
    assert len(contour) == 32
    far = P.copy()
    far.set("tz", P["tz"].value + 1.0)
    cov = [np.sum(np.square(terms.coverage_residuals(contour, terms.primitive_samples(h.pose(Q).raw), cam.K, 1.0)))
           for Q in (P, far)]
    assert np.sqrt(cov[0] / 32) < 1.0  # covered to within a pixel (rms) at the truth
    assert cov[1] > 20 * cov[0]
    valid = np.r_[np.ones(16), np.zeros(16)]
    half = terms.coverage_residuals(contour, terms.primitive_samples(h.pose(far).raw), cam.K, 1.0, valid=valid)
    assert np.all(np.asarray(half[16:]) == 0) and np.sum(np.square(half[:16])) > 0
    # a segmentation that lost the top third of the person
    ys = np.nonzero(mask)[0]
    cut = mask.copy()
    cut[: int(ys.min() + 0.33 * np.ptp(ys))] = False
    contour = contour_points(cut, n=32)

    def blocks(coverage):
        def fn(mm, v, inp):
            s = terms.primitive_samples(mm.raw)
            out = {"sil": (1.0, image_terms.outside(inp, *terms.sample_projections(s, cam.K), "dt", 4.0))}
            if coverage:
                out["cov"] = (1.0, terms.coverage_residuals(contour, s, cam.K, 1.0))
            return out
        return fn

    alone, _ = solve_translation(h, P, blocks(False), (0.0, 0.0, 0.8), maps={"dt": outside_distance(cut)})
    both, _ = solve_translation(h, P, blocks(True), (0.0, 0.0, 0.8), maps={"dt": outside_distance(cut)})
    assert alone[2] - P["tz"].value > 2.0  # nothing stops the silhouette alone from shrinking the person away
    # with coverage it comes back; the third of the contour that was lost
    # leaves it somewhat too far (measured 0.17 m)
    assert abs(both[2] - P["tz"].value) < 0.25


def test_reach_term_is_zero_within_reach_and_unbounded_beyond():
    box = sqfit.Superquadric([0.1, 0.15, 0.03], [0.2, 0.2], [0.0, 0.0, 2.5])
    raw = {"b": (box.size, box.eps, box.translation, box.matrix)}
    near = _reach([(0.0, 0.0, 2.5 - 0.03 - 0.2)], raw)[0]  # 20 cm from the face
    assert near == 0.0
    r1 = _reach([(0.0, 0.0, 2.5 - 0.03 - 1.25)], raw)[0]  # 1.25 m: 1 m beyond reach
    r2 = _reach([(0.0, 0.0, 2.5 - 0.03 - 2.25)], raw)[0]
    assert r1 == pytest.approx(1.0 / SCALE, rel=0.02)
    assert r2 == pytest.approx(2.0 / SCALE, rel=0.02)
    # the nearer wrist counts
    assert _reach([(0.0, 0.0, 0.2), (0.0, 0.0, 2.3)], raw)[0] == 0.0


def _solve_box_translation(blocks_fn, t0):
    """Least squares on a box's translation alone; returns the solution."""
    x = ca.SX.sym("x", 3)
    prob = LeastSquares(x, blocks_fn((x[0], x[1], x[2])))
    xv, info = prob.solve(np.asarray(t0, float), np.full(3, -10.0), np.full(3, 10.0), 200)
    return xv, prob


def test_hoi_term_alone_recovers_an_object_translation():
    """The expected keypoint-to-centre directions from three keypoints fix
    the object's centre: a solve on the HOI term alone brings a moved centre
    back."""
    kp = [(0.0, 0.0, 3.0), (0.4, 0.0, 3.0), (0.0, -0.5, 3.2)]
    truth = np.array([0.3, -0.2, 2.6])
    exp = [[list((truth - p) / np.linalg.norm(truth - p))] for p in np.asarray(kp)]
    gate = [[1.0]] * 3
    xv, prob = _solve_box_translation(lambda c: {"hoi": (1.0, terms.hoi_residuals(kp, [c], np.eye(3), exp, gate))},
                                      truth + [0.25, 0.15, -0.3])
    assert np.allclose(xv, truth, atol=2e-3)
    assert prob.terms(xv)["hoi"] < 1e-8


def test_interpenetration_term_alone_pushes_a_box_out():
    """A box moved into another: a solve on the interpenetration term alone
    (both directions) ends with no overlap, a short way from where it
    started."""
    big = sqfit.Superquadric([0.3, 0.3, 0.3], [0.3, 0.3], [0.0, 0.0, 3.0])
    raw_big = {"big": (big.size, big.eps, big.translation, big.matrix)}
    size, eps = np.array([0.1, 0.1, 0.1]), np.array([0.3, 0.3])
    start = np.array([0.3, 0.0, 3.0])  # half inside the big box's +x face

    def blocks(c):
        raw_small = {"small": (size, eps, ca.vertcat(*c), np.eye(3))}
        return {"pen": (1.0, terms.interpenetration_residuals(terms.primitive_samples(raw_small, coarse=True), raw_big)
                        + terms.interpenetration_residuals(terms.primitive_samples(raw_big, coarse=True), raw_small))}

    xv, prob = _solve_box_translation(blocks, start)
    assert prob.terms(start)["pen"] > 1e-3
    assert prob.terms(xv)["pen"] < 1e-6
    assert xv[0] > start[0] and np.linalg.norm(xv - start) < 0.3


def test_the_wrists_soft_distances_share_one_set_of_weights():
    """Each wrist's soft distance and the nearer wrist's come from the same
    surface weights: numeric and CasADi agree, each is within ``tau log n``
    of the nearest primitive's distance, and the nearer wrist's is below
    both wrists' own."""
    boxes = {"a": (np.array([0.1, 0.15, 0.03]), np.array([0.2, 0.2]), np.array([0.0, 0.0, 2.5]), np.eye(3)),
             "b": (np.array([0.3, 0.1, 0.1]), np.array([0.5, 0.5]), np.array([0.4, 0.1, 2.8]), np.eye(3))}
    wrists = [(0.05, 0.3, 2.5), (0.9, 0.1, 2.7)]
    w = terms.surface_weights(wrists, boxes, TAU)
    each, nearer = terms.soft_min_distances(w, TAU), terms.soft_min_distance(w, TAU)
    np.testing.assert_allclose(each, terms.contact_distances(wrists, boxes, TAU))
    assert nearer == pytest.approx(terms.contact_distance(wrists, boxes, TAU))
    hard = [min(float(np.ravel(radial_distance(np.array([p]), *b))[0]) for b in boxes.values()) for p in wrists]
    for d, h in zip(each, hard):
        assert h - TAU * np.log(len(boxes)) - 1e-9 <= d <= h + 1e-9
    assert nearer < min(each)
    x = ca.SX.sym("x", 3)
    sym = terms.soft_min_distances(terms.surface_weights([tuple(x[k] for k in range(3)), wrists[1]], boxes, TAU), TAU)
    f = ca.Function("f", [x], [ca.vertcat(*sym)])
    np.testing.assert_allclose(np.asarray(f(wrists[0])).ravel(), each, rtol=1e-9)


def test_reach_term_alone_brings_a_far_object_within_reach():
    box = sqfit.Superquadric([0.1, 0.15, 0.03], [0.2, 0.2], [0.0, 0.0, 2.5])
    wrist = (0.0, 0.0, 2.0)

    def blocks(c):
        raw = {"b": (box.size, box.eps, ca.vertcat(*c), box.matrix)}
        return {"reach": (1.0, _reach([wrist], raw))}

    xv, prob = _solve_box_translation(blocks, [0.5, 0.3, 4.5])  # about 2.5 m from the wrist
    assert prob.terms([0.5, 0.3, 4.5])["reach"] > 50
    d = terms.contact_distance([wrist], {"b": (box.size, box.eps, xv, box.matrix)}, TAU)
    assert d <= REACH + 0.01


def _solve_rotation(blocks_fn, r0):
    """Least squares on a rotation vector alone; returns the solution."""
    from sqfit.geometry.rotations import matrix_from_axis_angle

    x = ca.SX.sym("x", 3)
    prob = LeastSquares(x, blocks_fn(matrix_from_axis_angle(x)))
    xv, info = prob.solve(np.asarray(r0, float), np.full(3, -4.0), np.full(3, 4.0), 200)
    return matrix_from_axis_angle(xv), prob


def test_level_term_is_zero_without_roll_and_alone_removes_a_roll():
    from sqfit.geometry.rotations import matrix_from_axis_angle
    from sqfit.geometry.placement import yaw

    # an upright person seen by a level camera, at any yaw and elevation
    upright = matrix_from_axis_angle([np.pi, 0, 0])
    for a, e in ((0.3, 0.0), (2.0, 0.4), (-1.0, -0.2)):
        R = matrix_from_axis_angle([e, 0, 0]) @ upright @ yaw(a)
        assert abs(terms.level_residuals(R)[0]) < 1e-12
    rolled = matrix_from_axis_angle([0, 0, 0.3]) @ upright @ yaw(0.7)
    assert terms.level_residuals(rolled)[0] == pytest.approx(np.sin(0.3), rel=1e-6)
    from sqfit.geometry.rotations import axis_angle_from_matrix

    R, prob = _solve_rotation(lambda R: {"level": (1.0, terms.level_residuals(R))}, axis_angle_from_matrix(rolled))
    assert prob.terms(axis_angle_from_matrix(rolled))["level"] > 0.05
    assert abs((R @ [0, 1, 0])[0]) < 1e-4


def test_shared_up_term_alone_tilts_an_object_onto_the_persons_floor():
    from sqfit.geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle

    R_h = matrix_from_axis_angle([np.pi + 0.2, 0, 0])  # a person, camera looking down 0.2 rad
    tilted = matrix_from_axis_angle([0.25, 0.1, -0.2]) @ R_h
    assert np.allclose(terms.shared_up_residuals(R_h, R_h), 0)
    r = np.asarray(terms.shared_up_residuals(R_h, tilted))
    up_a, up_b = R_h[:, 1], tilted[:, 1]
    assert np.linalg.norm(r) == pytest.approx(np.linalg.norm(up_a - up_b))
    R, prob = _solve_rotation(lambda R: {"up": (1.0, terms.shared_up_residuals(R_h, R))},
                              axis_angle_from_matrix(tilted))
    assert np.degrees(np.arccos(np.clip(R[:, 1] @ R_h[:, 1], -1, 1))) < 0.05


def test_up_to_object_term_alone_turns_a_tilted_person_to_the_objects_up():
    from sqfit.geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle

    R_o = matrix_from_axis_angle([np.pi + 0.3, 0, 0])  # a fridge, camera looking down 0.3 rad
    up = R_o[:, 1]
    tilted = matrix_from_axis_angle([0.5, 0.0, 0.1]) @ R_o  # a person fitted 30 degrees off it
    assert np.allclose(terms.up_residuals(R_o, up), 0)
    r = np.asarray(terms.up_residuals(tilted, up))
    assert r @ r == pytest.approx(2 - 2 * tilted[:, 1] @ up)  # 2 - 2 cos of the angle
    assert np.allclose(terms.shared_up_residuals(tilted, R_o), r)  # one formula for both terms
    R, prob = _solve_rotation(lambda R: {"up": (1.0, terms.up_residuals(R, up))}, axis_angle_from_matrix(tilted))
    assert prob.terms(axis_angle_from_matrix(tilted))["up"] > 0.1
    assert np.degrees(np.arccos(np.clip(R[:, 1] @ up, -1, 1))) < 0.05


def test_dense_evaluator_matches_casadi_and_keeps_threads_apart():
    from concurrent.futures import ThreadPoolExecutor

    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    r = ca.vertcat(ca.sin(x[0]) * p[0], x[1] * x[2] + p[1], ca.exp(x[2]))
    f = ca.Function("f", [x, p], [ca.densify(r), ca.densify(ca.jacobian(r, x))])
    ev = DenseEvaluator(f)
    rng = np.random.default_rng(0)
    args = [(rng.normal(size=3), rng.normal(size=2)) for _ in range(64)]
    for xv, pv in args[:4]:
        a, J = ev(xv, pv)
        ra, rJ = f(xv, pv)
        assert np.array_equal(a, np.asarray(ra)) and np.array_equal(J, np.asarray(rJ))
    first = ev(*args[0])[1]
    ev(*args[1])
    assert np.array_equal(first, np.asarray(f(*args[0])[1]))  # a result is a copy, not the buffer
    with ThreadPoolExecutor(4) as pool:
        outs = list(pool.map(lambda a: ev(*a), args))
    for (xv, pv), (a, J) in zip(args, outs):
        assert np.array_equal(J, np.asarray(f(xv, pv)[1]))


def test_problem_cache_keeps_the_most_recently_used():
    from sqfit.fit.problem import ProblemCache

    cache = ProblemCache(maxsize=2)
    built = []

    def build(k):
        return lambda: built.append(k) or k

    assert cache.get("a", build("a")) == "a" and cache.get("b", build("b")) == "b"
    assert cache.get("a", build("a")) == "a"  # a hit: not built again, now the most recent
    cache.get("c", build("c"))  # evicts b, the least recently used
    cache.get("a", build("a"))
    cache.get("b", build("b"))
    assert built == ["a", "b", "c", "b"] and (cache.hits, cache.misses) == (2, 4)


def test_part_prior_recovers_the_regressor_state_alone():
    """The part prior alone, on a laptop's lid and a drawer's slide started
    a tenth of the range from a joint limit, brings each leaf to the state
    the estimate gives (fractions of the range), in joint units; its
    residual is the fraction's error over the spread, numbers or CasADi."""
    from sqfit.fit.context import ObjectPose, TermContext
    from sqfit.fit.problem import NumericInputs
    from sqfit.fit.terms import TERMS

    for category, fraction in (("laptop", 0.3), ("drawer", 0.8)):
        t = sqfit.load_template(category)
        P = t.parameters()
        leaves = [p.name for p in t.leaves]
        for name in leaves:
            a, b = t.part(name).joint.limits
            P.set(f"{name}.q", a + 0.1 * (b - a))
        for p in list(P):
            P.set(p.name, vary=p.name.endswith(".q"))
        est = np.array([[fraction, 0.1]] * len(leaves))
        x = ca.SX.sym("x", len(P.vector()))
        inputs = Inputs()
        ctx = TermContext(_O, t, object=ObjectPose(t, P.values(x)))
        prob = LeastSquares(x, {"part_prior": (1.0, TERMS["part_prior"](ctx, inputs))}, inputs).bind(
            regressor_parts=est)
        lo, hi = P.bounds()
        xv, info = prob.solve(P.vector(), lo, hi, 50)
        Q = P.updated(xv)
        for name in leaves:
            a, b = t.part(name).joint.limits
            assert Q[f"{name}.q"].value == pytest.approx(a + fraction * (b - a), abs=1e-6 * (b - a))
        start = TERMS["part_prior"](TermContext(_O, t, object=ObjectPose(t, P.values())),
                                    NumericInputs({"regressor_parts": est}))
        assert np.allclose(start, (0.1 - fraction) / 0.1)


def _handle_problem(t, P, wrists, gates, cam):
    """The handle term alone over the leaves' states of ``P``."""
    from sqfit.fit.context import ObjectPose, TermContext
    from sqfit.fit.terms import TERMS

    for p in list(P):
        P.set(p.name, vary=p.name.endswith(".q"))
    x = ca.SX.sym("x", len(P.vector()))
    inputs = Inputs()
    ctx = TermContext(_O, t, object=ObjectPose(t, P.values(x)))
    sigma = [0.05 * cam.height]
    prob = LeastSquares(x, {"handle": (1.0, TERMS["handle"](ctx, inputs))}, inputs).bind(
        K=cam.K, hand_wrists=wrists, hand_gates=gates, hand_sigma=sigma)
    return prob, sigma


@pytest.mark.parametrize("category, leaf, fraction", [("door", "door", 0.6), ("refrigerator", "door", 0.45),
                                                      ("drawer", "drawer", 0.7), ("car_hood", "hood", 0.5)])
def test_handle_term_alone_recovers_a_part_state(category, leaf, fraction):
    """A wrist detected where the part's handle projects at a known state:
    the handle term alone, started a fifth of the range from a limit, brings
    the part to that state (revolute and prismatic, one handle or the nearer
    of two); a hand not in contact (gate 0) adds nothing."""
    from sqfit.fit.context import ObjectPose, TermContext
    from sqfit.fit.problem import NumericInputs
    from sqfit.fit.terms import TERMS
    from sqfit.geometry.placement import set_root_pose
    from sqfit.geometry.rotations import matrix_from_axis_angle

    t = sqfit.load_template(category)
    cam = Camera.default(256, 256)
    P = t.parameters()
    depth = 2.5 + 2.0 * float(np.max(t.root.size))
    # seen from the front, a little from above (from the side, a swinging handle's image can come back
    # along its own path: two states then project the handle to one pixel)
    set_root_pose(P, np.diag([1.0, -1.0, -1.0]) @ matrix_from_axis_angle([0.3, 0.0, 0.0]), [0.1, 0.0, depth])
    a, b = t.part(leaf).joint.limits
    truth = a + fraction * (b - a)
    P.set(f"{leaf}.q", truth)
    wrist = cam.project(t.pose(P).handles()[leaf][None])[0]
    P.set(f"{leaf}.q", a + 0.2 * (b - a))
    wrists = np.array([[0.0, 0.0], wrist])
    prob, sigma = _handle_problem(t, P, wrists, [0.0, 1.0], cam)
    lo, hi = P.bounds()
    xv, _ = prob.solve(P.vector(), lo, hi, 100)
    assert P.updated(xv)[f"{leaf}.q"].value == pytest.approx(truth, abs=0.01 * (b - a))
    # numbers and CasADi agree; the hand at gate 0 adds nothing
    inputs = NumericInputs({"K": cam.K, "hand_wrists": wrists, "hand_gates": [0.0, 1.0], "hand_sigma": sigma})
    r = TERMS["handle"](TermContext(_O, t, object=ObjectPose(t, P.values())), inputs)
    assert r[0] == 0.0 and 0.0 < r[1] < 1.0
    assert r == pytest.approx(list(prob.residuals(P.vector())), abs=1e-9)


def test_handle_term_leaves_out_a_part_without_a_handle(caplog):
    """A moving part whose template has no handle point is left out of the
    handle term, said once at debug level; no error."""
    import logging

    from sqfit.fit.context import ObjectPose, TermContext, handle_leaves
    from sqfit.fit.problem import NumericInputs
    from sqfit.fit.terms import TERMS
    from sqfit.templates.template import Template

    data = sqfit.load_template("refrigerator").data
    data = {**data, "name": "refrigerator_without_a_handle",
            "parts": [{k: v for k, v in p.items() if not (k == "handle" and p["name"] == "door")}
                      for p in data["parts"]]}
    t = Template(data)
    with caplog.at_level(logging.DEBUG, logger="sqfit.fit.context"):
        assert [p.name for p in handle_leaves(t)] == ["freezer_door"]
        handle_leaves(t)
    said = [r for r in caplog.records if "no handle point" in r.getMessage()]
    assert len(said) == 1 and "door" in said[0].getMessage()
    cam = Camera.default(256, 256)
    P = t.parameters()
    P.set("tz", 4.0)
    inputs = NumericInputs({"K": cam.K, "hand_wrists": np.full((2, 2), 128.0), "hand_gates": [1.0, 1.0],
                            "hand_sigma": [12.8]})
    assert len(TERMS["handle"](TermContext(_O, t, object=ObjectPose(t, P.values())), inputs)) == 2


def test_contact_and_reach_allow_for_the_persons_depth_error():
    """A wrist 0.5 m from the object along the line of sight costs less when
    the person is 8 m away than 2 m away (the person's depth is known only
    to contact_depth_share of it), and the reach term lets it be; without
    the share both cost the same."""
    from types import SimpleNamespace

    from sqfit.fit.problem import NumericInputs
    from sqfit.fit.terms import TERMS

    inputs = NumericInputs({"contact_p": np.array([1.0, 1.0, 1.0])})

    def cost(term, z, **overrides):
        opts = FitOptions().with_overrides(**overrides)
        wrists = [(0.0, 0.0, z), (0.3, 0.0, z)]
        ctx = SimpleNamespace(options=opts, human=SimpleNamespace(wrists=wrists), wrist_distances=[0.5, 0.5],
                              wrist_distance=0.5)
        return float(np.sum(np.square(TERMS[term](ctx, inputs))))

    share = FitOptions().contact_depth_share
    assert 0.5 - share * 8.0 - FitOptions().reach_m < 0 < 0.5 - share * 2.0 - FitOptions().reach_m
    assert cost("contact", 8.0) < 0.8 * cost("contact", 2.0)
    assert cost("reach", 8.0) == 0.0 < cost("reach", 2.0)
    assert cost("contact", 8.0, contact_depth_share=0.0) == pytest.approx(cost("contact", 2.0, contact_depth_share=0.0))
    flat = cost("reach", 2.0, contact_depth_share=0.0)
    assert flat > 0 and cost("reach", 8.0, contact_depth_share=0.0) == pytest.approx(flat)


def test_above_floor_term_alone_lifts_an_object_out_of_the_floor():
    """Scissors lying on the floor beside a standing person: the term is
    zero there and nearer along the same ray, positive when pushed 1.5
    times as far along it (the same place in the image, under the floor),
    the same in numpy and CasADi, and a solve on the term alone lifts them
    back to within ``floor_margin_m`` of the floor."""
    from sqfit.datasets.synth import make_scene
    from sqfit.fit.scene import floor_from_human

    s = make_scene("big_scissors", 8, 2474, 128)
    assert s.gt["scene"]["interaction"] == "apart" and s.gt["scene"]["posture"] == "standing"
    h, t = sqfit.load_template("human"), sqfit.load_template("big_scissors")
    H, P = h.parameters(), t.parameters()
    for M, k in ((H, "human"), (P, "object")):
        for name, v in s.gt[k]["parameters"].items():
            M.set(name, v)
    p0, up = floor_from_human(H)
    margin = FitOptions().floor_margin_m

    def residuals(values):
        samples = terms.primitive_samples(t.pose_values(values).raw, coarse=True)
        return terms.below_floor_residuals(samples, list(up), list(p0), margin)

    def at(k):
        Q = P.copy()
        for ax in "xyz":
            Q.set(f"t{ax}", k * P[f"t{ax}"].value)
        return Q

    assert max(residuals(P.values())) == 0 and max(residuals(at(0.8).values())) == 0
    far = at(1.5)
    r = np.asarray(residuals(far.values()))
    assert np.sum(r**2) > 0.05
    x = ca.SX.sym("x", len(far.vector()))
    fn = ca.Function("f", [x], [ca.vertcat(*residuals(far.values(x)))])
    assert np.allclose(np.asarray(fn(far.vector())).ravel(), r)
    xv, prob = solve_translation(t, far, lambda m, values: {"floor": (1.0, residuals(values))}, (0.0, 0.0, 0.0))
    assert prob.terms(xv)["floor"] < 1e-8
    Q = far.copy()
    for ax, v in zip("xyz", xv):
        Q.set(f"t{ax}", float(v))
    low = min(float(np.min((np.column_stack(xyz) - p0) @ up))
              for xyz in terms.primitive_samples(t.pose_values(Q.values()).raw, coarse=True))
    assert -margin - 0.01 < low < -margin + 0.05


def test_hands_front_term_alone_brings_a_touching_arm_forward():
    """A right arm swung back, its wrist behind the shoulders' plane: the
    term is positive, and a solve on it alone over the arm's joint angles
    brings the wrist hands_front_m in front; a hand at contact probability
    0 costs nothing."""
    from sqfit.fit.context import HumanPose
    from sqfit.fit.terms.interaction import hands_front

    h = sqfit.load_template("human")
    P = h.parameters()
    P.set("tz", 3.0)
    P.set("right_upper_arm.ry", -0.6)  # swung back from the T pose: the wrist behind the body

    def ahead(values, k=1):  # the wrist's distance in front of the shoulders' plane
        pose = HumanPose(h, values)
        kp, f = np.asarray(pose.keypoints, float), np.asarray(pose.R, float)[:, 2]
        return (kp[9 + k] - 0.5 * (kp[5] + kp[6])) @ f

    assert ahead(P.values()) < 0.0
    Q = P.copy()
    arm = ("right_upper_arm.ry", "right_upper_arm.rz", "right_forearm.ry")
    for p in list(Q):
        Q.set(p.name, vary=p.name in arm)
    x = ca.SX.sym("x", len(arm))
    inputs = Inputs()

    class Ctx:
        options, human = _O, HumanPose(h, Q.values(x))

    def problem(p):
        return LeastSquares(x, {"front": (1.0, hands_front(Ctx, inputs))}, inputs).bind(contact_p=np.array(p))

    prob, x0 = problem([0.0, 1.0, 1.0]), Q.vector()
    assert prob.terms(x0)["front"] > 1.0
    xv, _ = prob.solve(x0, *Q.bounds(), 100)
    assert ahead(Q.updated(xv).values()) >= _O.hands_front_m - 0.005
    assert prob.terms(xv)["front"] < 1e-4
    assert problem([0.0, 0.0, 0.0]).terms(x0)["front"] == 0.0  # no hand touches
    # the T pose's left wrist lies in the shoulders' plane: hands_front_m short
    m, s = _O.hands_front_m, _O.hands_front_scale_m
    assert problem([1.0, 0.0, 1.0]).terms(x0)["front"] == pytest.approx((m / s) ** 2)


def test_mirrored_wrists_keep_the_pixel_and_mirror_the_arms_depth_steps():
    from sqfit.fit.contact import mirrored_wrists
    from sqfit.templates.human import COCO17

    kp = np.zeros((17, 3))
    kp[:, 2] = 3.0
    for side, sx in (("left", 1.0), ("right", -1.0)):
        kp[COCO17.index(f"{side}_shoulder")] = (0.2 * sx, -0.3, 3.0)
        kp[COCO17.index(f"{side}_elbow")] = (0.3 * sx, -0.1, 3.2)
        kp[COCO17.index(f"{side}_wrist")] = (0.35 * sx, 0.1, 3.5)
    m = mirrored_wrists(kp)
    assert m.shape == (2, 4, 3)
    np.testing.assert_allclose(m[:, :, 2], [[3.5, 2.9, 3.1, 2.5]] * 2)  # as fitted, forearm, upper arm, both
    for k, side in enumerate(("left", "right")):
        w = kp[COCO17.index(f"{side}_wrist")]
        np.testing.assert_allclose(m[k, :, :2] / m[k, :, 2:], np.tile(w[:2] / w[2], (4, 1)))  # the same pixel


def test_contact_with_mirrored_arms_reaches_an_object_where_a_mirrored_arm_puts_the_wrist():
    """A box where the left arm mirrored in depth puts the wrist, 60 cm from
    the fitted wrist: with ``contact_mirrored_arms`` the left hand's
    distance to it is the mirrored wrist's (a few cm), without it 60 cm;
    numpy and CasADi agree."""
    from types import SimpleNamespace

    from sqfit.fit.context import HumanPose, TermContext
    from sqfit.fit.evidence import hand_local
    from sqfit.fit.contact import mirrored_wrists
    from sqfit.fit.scene import human_template

    h = human_template()
    P = h.parameters()
    P.set("tz", 3.0)
    P.set("left_upper_arm.ry", -0.8, clip=True)  # the arm reaching out of the image plane
    P.set("left_forearm.ry", -0.6, clip=True)
    kp = np.asarray(HumanPose(h, P.values()).keypoints, float)
    m = mirrored_wrists(kp)
    k = int(np.argmax(np.abs(m[0, :, 2] - m[0, 0, 2])))
    box = (np.array([0.05, 0.05, 0.05]), np.array([1.0, 1.0]), m[0, k] + [0.0, 0.0, 0.05], np.eye(3))
    obj = SimpleNamespace(raw={"b": box})
    gap = float(np.linalg.norm(m[0, k] - m[0, 0]))
    assert gap > 0.3
    on = TermContext(FitOptions(), human=HumanPose(h, P.values(), hand_local=hand_local(P)), object=obj)
    off = TermContext(FitOptions(), human=HumanPose(h, P.values()), object=obj)
    assert on.wrist_distances[0] < 0.05 < gap - 0.1 < off.wrist_distances[0]
    x = ca.SX.sym("x", 3)
    v = dict(P.values(), tx=x[0], ty=x[1], tz=x[2])
    sym = TermContext(FitOptions(), human=HumanPose(h, v, hand_local=hand_local(P)), object=obj).wrist_distances
    f = ca.Function("f", [x], [ca.vertcat(*sym)])
    np.testing.assert_allclose(np.asarray(f([P["tx"].value, P["ty"].value, 3.0])).ravel(), on.wrist_distances, rtol=1e-9)


def test_the_keypoint_scale_follows_a_small_persons_torso():
    """The keypoints' Geman-McClure scale is the weight's for a torso of
    keypoint_torso_px or more (at 256 px) and shrinks in proportion for a
    shorter one, down to keypoint_sigma_min_px; sitting does not shrink it as
    it shrinks the person's height; a missing hip or keypoint_torso_px 0
    leaves the weight as it is; the scale follows the image's size."""
    from types import SimpleNamespace

    from sqfit.fit.evidence import keypoint_sigma, torso_px
    from sqfit.fit.human import in_posture
    from sqfit.fit.options import Weights
    from sqfit.templates.human import COCO17

    h, cam = sqfit.load_template("human"), Camera.default(256, 256)
    w = Weights()

    def detections(name, tz=3.0, camera=cam):
        P = in_posture(h.parameters(), h, name)
        P.set("rot_x", np.pi)  # upright in the camera frame (y down)
        P.set("tz", tz)
        kp3 = np.asarray(terms.human_keypoints_3d(h, P.values()), float).reshape(17, 3)
        return np.c_[camera.project(kp3), np.ones(17)]

    def sigma(points, scale=1.0, weights=w, name="keypoint_sigma_px"):
        return keypoint_sigma(SimpleNamespace(keypoints=points, scale=scale), weights, name)

    near = detections("standing")
    assert torso_px(near) > w.keypoint_torso_px
    assert sigma(near) == w.keypoint_sigma_px and sigma(near, name="keypoint_sigma_wide_px") == w.keypoint_sigma_wide_px
    k = 0.5 * w.keypoint_torso_px / torso_px(near)  # half the reference torso
    far = detections("standing", 3.0 / k)
    assert torso_px(far) == pytest.approx(0.5 * w.keypoint_torso_px, rel=0.02)
    assert sigma(far) == pytest.approx(0.5 * w.keypoint_sigma_px, rel=0.02)
    assert sigma(detections("standing", 60.0)) == w.keypoint_sigma_min_px
    seated = detections("sitting_chair", 3.0 / k)
    height = lambda p: np.ptp(p[:, 1])  # noqa: E731
    assert height(seated) < 0.85 * height(far) and torso_px(seated) == pytest.approx(torso_px(far), rel=0.15)
    assert sigma(far, weights=Weights(keypoint_torso_px=0.0)) == w.keypoint_sigma_px
    no_hips = far.copy()
    no_hips[[COCO17.index("left_hip"), COCO17.index("right_hip")], 2] = 0.0
    assert torso_px(no_hips) is None and sigma(no_hips) == w.keypoint_sigma_px
    big = detections("standing", 3.0 / k, Camera.default(512, 512))  # the same view at 512 px
    assert sigma(big, scale=2.0) == pytest.approx(2.0 * sigma(far), rel=0.02)
    with pytest.raises(ValueError, match="keypoint_sigma_min_px"):
        Weights(keypoint_sigma_min_px=0.0)
