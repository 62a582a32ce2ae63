import casadi as ca
import numpy as np
import pytest
import trimesh

from sqfit import Superquadric
from sqfit.geometry import superquadric as sq
from sqfit.geometry.rotations import matrix_from_axis_angle, matrix_from_quaternion

from conftest import random_primitive


@pytest.mark.parametrize("seed", range(6))
def test_implicit_is_one_and_radial_distance_zero_on_samples(seed):
    rng = np.random.default_rng(seed)
    p = random_primitive(rng)
    pts, ew = p.sample(500, rng)
    assert np.allclose(p.implicit(pts), 1.0, atol=1e-6)
    assert np.allclose(p.radial_distance(pts), 0.0, atol=1e-7)
    # the returned angles reproduce the points
    assert np.allclose(p.surface(ew[:, 0], ew[:, 1]), pts, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_inside_outside_and_radial_distance_off_surface(seed):
    rng = np.random.default_rng(seed)
    p = random_primitive(rng)
    pts, _ = p.sample(300, rng)
    c = p.translation
    for k in (0.5, 0.9):
        assert np.all(p.implicit(c + k * (pts - c)) < 1)
    for k in (1.1, 2.0):
        out = c + k * (pts - c)
        assert np.all(p.implicit(out) > 1)
        # along the ray through the centre the radial distance is exact
        expected = (k - 1) * np.linalg.norm(pts - c, axis=1)
        assert np.allclose(p.radial_distance(out), expected, rtol=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_normals_are_orthogonal_to_the_surface(seed):
    rng = np.random.default_rng(seed)
    p = random_primitive(rng, 0.3, 1.7)
    eta = rng.uniform(-1.3, 1.3, 200)
    om = rng.uniform(-np.pi, np.pi, 200)
    # keep away from the seams where the surface has corners
    om = om[np.abs(np.sin(2 * om)) > 0.2]
    eta = eta[: len(om)]
    h = 1e-6
    x = p.surface(eta, om)
    d_eta = (p.surface(eta + h, om) - p.surface(eta - h, om)) / (2 * h)
    d_om = (p.surface(eta, om + h) - p.surface(eta, om - h)) / (2 * h)
    n = p.normals(x)
    assert np.allclose(np.linalg.norm(n, axis=1), 1)
    t1 = d_eta / np.linalg.norm(d_eta, axis=1, keepdims=True)
    t2 = d_om / np.linalg.norm(d_om, axis=1, keepdims=True)
    assert np.abs(np.sum(n * t1, axis=1)).max() < 1e-4
    assert np.abs(np.sum(n * t2, axis=1)).max() < 1e-4
    # outward: points a little along the normal are outside
    assert np.all(p.implicit(x + 1e-3 * n) > 1)
    # the explicit normal formula agrees with the gradient
    nl = np.stack(sq.normal_local(eta, om, p.size, p.eps), axis=-1) @ p.matrix.T
    nl /= np.linalg.norm(nl, axis=1, keepdims=True)
    assert np.allclose(nl, n, atol=1e-6)


def test_one_formula_serves_numpy_and_casadi(rng):
    """The same functions build CasADi expressions with the numpy values."""
    xs = ca.SX.sym("x", 11)
    size, eps, t, rv = xs[0:3], xs[3:5], xs[5:8], xs[8:11]
    pts = rng.uniform(-0.5, 0.5, (50, 3))
    F = ca.Function("F", [xs], [sq.inside_outside(pts, size, eps, t, matrix_from_axis_angle(rv))])
    D = ca.Function("D", [xs], [sq.radial_distance(pts, size, eps, t, matrix_from_axis_angle(rv))])
    for _ in range(5):
        v = np.r_[rng.uniform(0.1, 0.4, 3), rng.uniform(0.2, 1.8, 2), rng.uniform(-0.1, 0.1, 3),
                  rng.normal(size=3)]
        R = matrix_from_axis_angle(v[8:11])
        assert np.allclose(np.asarray(F(v)).ravel(), sq.inside_outside(pts, v[:3], v[3:5], v[5:8], R))
        assert np.allclose(np.asarray(D(v)).ravel(), sq.radial_distance(pts, v[:3], v[3:5], v[5:8], R))
    # and the derivative exists and is finite everywhere, including at x = 0
    J = ca.Function("J", [xs], [ca.jacobian(sq.inside_outside(np.zeros((1, 3)), size, eps, t,
                                                               matrix_from_axis_angle(rv)), xs)])
    assert np.all(np.isfinite(np.asarray(J(np.r_[0.2, 0.2, 0.2, 1, 1, 0, 0, 0, 0, 0, 0]))))


def test_vectorised_over_primitives_and_points(rng):
    prims = [random_primitive(rng) for _ in range(4)]
    pts = rng.uniform(-1, 1, (30, 3))
    size = np.stack([p.size for p in prims])
    eps = np.stack([p.eps for p in prims])
    t = np.stack([p.translation for p in prims])
    R = np.stack([p.matrix for p in prims])
    F = sq.inside_outside(pts, size, eps, t, R)
    assert F.shape == (4, 30)
    for k, p in enumerate(prims):
        assert np.allclose(F[k], p.implicit(pts))


def _bin_distribution(points, lo, hi, bins=5):
    h, _ = np.histogramdd(points, bins=bins, range=list(zip(lo, hi)))
    return h.ravel() / h.sum()


@pytest.mark.parametrize("eps", [(0.1, 0.1), (1.0, 1.0), (0.3, 1.5), (1.8, 0.5)])
def test_sampling_is_close_to_uniform_in_area(eps):
    p = Superquadric((0.3, 0.2, 0.1), eps, (0.1, 0, 0), (0.9, 0.1, 0.3, 0.2))
    mesh = p.to_trimesh(120, 240)
    ref, _ = trimesh.sample.sample_surface(mesh, 100000, seed=1)
    ours, _ = p.sample(100000, 2)
    lo, hi = ref.min(0) - 1e-6, ref.max(0) + 1e-6
    tv = 0.5 * np.abs(_bin_distribution(ours, lo, hi) - _bin_distribution(ref, lo, hi)).sum()
    assert tv < 0.03
    if eps == (0.1, 0.1):
        # a plain eta/omega grid is far from uniform: the check can fail
        e, w = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 200), np.linspace(-np.pi, np.pi, 300))
        naive = p.surface(e.ravel(), w.ravel())
        tv_naive = 0.5 * np.abs(_bin_distribution(naive, lo, hi) - _bin_distribution(ref, lo, hi)).sum()
        assert tv_naive > 3 * tv


@pytest.mark.parametrize("eps", [(0.1, 0.1), (1.0, 1.0), (1.9, 1.9), (0.5, 1.2)])
def test_mesh_is_watertight_with_the_closed_form_volume(eps):
    p = Superquadric((0.2, 0.3, 0.4), eps, (1, 2, 3), (0.5, 0.5, 0.5, 0.5))
    m = p.to_trimesh(48, 96)
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume > 0  # outward facing
    assert abs(m.volume - p.volume) / p.volume < 0.02


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(size=(0.1, 0.1), eps=(1, 1)), "size"),
        (dict(size=(0.1, -0.1, 0.1), eps=(1, 1)), "size"),
        (dict(size=(0.1, np.nan, 0.1), eps=(1, 1)), "size"),
        (dict(size=(0.1, 0.1, 0.1), eps=(0.05, 1)), "eps"),
        (dict(size=(0.1, 0.1, 0.1), eps=(1, 2.5)), "eps"),
        (dict(size=(0.1, 0.1, 0.1), eps=(1, 1), rotation=(0, 0, 0, 0)), "rotation"),
        (dict(size=(0.1, 0.1, 0.1), eps=(1, 1), translation=(0, np.inf, 0)), "translation"),
    ],
)
def test_bad_parameters_raise_naming_the_argument(kwargs, word):
    with pytest.raises(ValueError, match=word):
        Superquadric(**kwargs)


def test_non_unit_quaternion_is_normalised_and_points_checked():
    p = Superquadric((0.1, 0.1, 0.1), (1, 1), rotation=(2, 0, 0, 0))
    assert np.allclose(p.rotation, (1, 0, 0, 0))
    with pytest.raises(ValueError, match="points"):
        p.implicit(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="points"):
        p.implicit([[np.nan, 0, 0]])


def test_record_round_trip(rng):
    p = random_primitive(rng)
    q = Superquadric.from_record(p.to_record("x"))
    assert np.allclose(q.matrix, p.matrix) and np.allclose(q.size, p.size)
    assert np.allclose(matrix_from_quaternion(p.rotation), p.matrix)
