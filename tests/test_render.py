import numpy as np
import pytest

from sqfit import Camera, Superquadric, categories, load_template
from sqfit.render import render, render_labels, render_masks, scene_arrays


def random_scene(rng, size=128):
    """A human beside a random object in a random state, seen from a random
    direction, with a randomly perturbed body pose (no interpenetration)."""
    from sqfit.render.pictures import scene_params

    cam = Camera.default(size, size)
    cat = categories()[rng.integers(18)]
    (obj, po), (hum, ph) = scene_params(cat, azimuth=rng.uniform(-180, 180), elevation=rng.uniform(-10, 40))
    for leaf in obj.leaves:
        lo, hi = leaf.joint.limits
        po.set(f"{leaf.name}.q", rng.uniform(lo, hi))
    for p in ph:
        if p.vary and p.name.endswith((".rx", ".ry", ".rz")):
            ph.set(p.name, rng.uniform(p.min, p.max) * 0.3, clip=True)
    return {"human": hum.pose(ph), "object": obj.pose(po)}, cam


def iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


def test_fast_silhouettes_agree_with_exact_render():
    """Measured on these 12 scenes (benchmarks/fast_vs_exact.py): silhouette
    IoU median 0.987, min 0.974; the worst are the smallest silhouettes, where
    a pixel of boundary weighs most."""
    union, per_instance = [], []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        models, cam = random_scene(rng, 256)
        exact = render(models, cam)
        fast = render_masks(models, cam)
        union.append(iou(exact.instance > 0, fast["human"] | fast["object"]))
        per_instance += [iou(exact.mask(k), fast[k]) for k in ("human", "object") if exact.mask(k).sum() > 500]
    assert np.median(union) >= 0.98
    assert np.min(union) >= 0.95
    assert np.median(per_instance) >= 0.97


def test_sphere_depth_normals_and_uv():
    cam = Camera.default(101, 101)
    s = Superquadric((0.5, 0.5, 0.5), (1, 1), (0, 0, 3))
    r = render([(2, [s])], cam)
    c = 50
    assert np.isclose(r.depth[c, c], 2.5, atol=1e-4)
    assert np.allclose(r.normal[c, c], [0, 0, -1], atol=1e-3)
    hit = r.instance == 2
    assert np.all(np.isinf(r.depth[~hit])) and np.all(r.part[~hit] == -1)
    uv = r.uv[hit]
    assert np.all((uv >= 0) & (uv <= 1))
    # silhouette radius of a sphere of radius r at distance d: f * r / sqrt(d^2 - r^2)
    radius = cam.K[0, 0] * 0.5 / np.sqrt(3.0**2 - 0.5**2)
    assert abs(hit.sum() - np.pi * radius**2) / (np.pi * radius**2) < 0.03
    # the hit points lie on the surface
    ys, xs = np.nonzero(hit)
    pts = cam.rays(np.stack([xs, ys], 1).astype(float)) * r.depth[ys, xs, None]
    assert np.allclose(s.implicit(pts), 1, atol=1e-5)


def test_nearer_primitive_wins_in_both_renderers():
    cam = Camera.default(64, 64)
    far = Superquadric((0.5, 0.5, 0.5), (1, 1), (0, 0, 4))
    near = Superquadric((0.2, 0.2, 0.2), (1, 1), (0, 0, 2))
    r = render([(1, [far]), (2, [near])], cam)
    assert r.instance[32, 32] == 2
    assert render_labels(scene_arrays([(1, [far]), (2, [near])]), cam)[32, 32] == 2


def test_iuv_part_index_and_background():
    cam = Camera.default(128, 128)
    t = load_template("laptop")
    P = t.parameters()
    P.set("tz", 0.8)
    bg = np.full((128, 128, 3), 10, np.uint8)
    r = render({"object": t.pose(P)}, cam, background=bg)
    assert set(np.unique(r.part[r.instance == 2])) == {0, 1}
    assert np.all(r.rgb[r.instance == 0] == 10)
    with pytest.raises(ValueError, match="background"):
        render({"object": t.pose(P)}, cam, background=bg[:10])


def test_a_fit_above_its_truth_shows_a_depth_error_from_the_side():
    """against_truth: the fit's three panels above the truth's, seen along
    the same directions; with the fit at the truth the two rows agree, and
    an object moved along the camera ray shows in the side view."""
    from sqfit.render.pictures import against_truth, fit_views

    models, cam = random_scene(np.random.default_rng(3), 128)
    truth = {k: m.records() for k, m in models.items()}
    image = np.full((128, 128, 3), 90, np.uint8)
    fit = fit_views(image, cam, truth, size=128)
    same = against_truth(fit, image, cam, truth)
    assert same.shape == (256, fit.shape[1], 3)
    assert np.array_equal(same[20:128], same[148:])  # below the labels
    nearer = {"human": truth["human"],
              "object": [{**r, "translation": list(np.multiply(r["translation"], 0.8))} for r in truth["object"]]}
    moved = against_truth(fit_views(image, cam, nearer, size=128), image, cam, truth)
    w = fit.shape[1] - 2 * 128  # the first panel's width; then the side view, then the top view
    side_fit, side_truth = moved[20:128, w:w + 128], moved[148:, w:w + 128]
    assert np.mean(np.any(side_fit != side_truth, axis=2)) > 0.01
