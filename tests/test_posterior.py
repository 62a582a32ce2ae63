"""The posterior: mode weights on a toy, flips of symmetric and asymmetric
scenes, reproducibility, the HDF backend, the JSON form and bad input."""

import math

import numpy as np
import pytest

import sqfit
from sqfit.fit.result import FitResult
from sqfit.geometry.camera import Camera, look_at
from sqfit.posterior.sampling import sample_modes
from sqfit.posterior.settings import SamplerSettings
from sqfit.posterior.weights import mode_evidence


class Toy:
    """Two separated Gaussian modes in 3-D of masses 0.25 and 0.75 (the
    second twice as wide)."""

    names, groups = ["a", "b", "c"], ["translation"] * 3
    ndim = 3
    lo, hi = np.full(3, -20.0), np.full(3, 20.0)
    centres = (np.array([-6.0, 0.0, 1.0]), np.array([6.0, 2.0, -1.0]))
    sds = (0.5, 1.0)
    masses = (0.25, 0.75)

    def join(self, z):
        return np.asarray(z, float)

    def __call__(self, x):
        x = np.array([x[n] for n in self.names]) if isinstance(x, dict) else np.asarray(x, float)
        if np.any(x < self.lo) or np.any(x > self.hi):
            return -np.inf
        terms = [math.log(m) - 3 * math.log(s) - 0.5 * np.sum((x - c) ** 2) / s**2
                 for c, s, m in zip(self.centres, self.sds, self.masses)]
        return float(np.logaddexp(*terms))


def test_toy_two_modes_weights_recovered():
    toy = Toy()
    settings = SamplerSettings().with_overrides(start_spread=(("translation", 0.1),))
    chains, mass, dropped = sample_modes(toy, list(toy.centres), 16, 400, np.random.default_rng(1), settings)
    assert mass.weights == pytest.approx([0.25, 0.75], abs=0.05) and not dropped
    # the chains stay in their own modes, and the walker fractions (1/2 each) are not the answer
    assert np.abs(chains[0].flat.mean(axis=0) - toy.centres[0]).max() < 0.3
    assert np.abs(chains[1].flat.std(axis=0) - 1.0).max() < 0.25


def test_bridge_evidence_of_a_gaussian_is_its_integral():
    lp = lambda x: -0.5 * float(np.sum(np.asarray(x) ** 2))  # noqa: E731
    rng = np.random.default_rng(0)
    chain = rng.standard_normal((3000, 2)) * [1.0, 1.0]
    logz = mode_evidence(lp, chain, [lp(x) for x in chain], rng, 1000)
    assert logz == pytest.approx(math.log(2 * math.pi), abs=0.05)
    # a proposal that fits badly (half the posterior's width) still bridges to the right value
    logz = mode_evidence(lp, chain, [lp(x) for x in chain], rng, 1000, inflation=0.5)
    assert logz == pytest.approx(math.log(2 * math.pi), abs=0.1)


def _scene(category, states, gaps=False):
    """An object alone before a plain wall, its leaves at ``states``
    (radians), seen from the front, 12 degrees above (its mask rendered by
    sqfit's fast renderer), in one flat colour, or with ``gaps`` with the
    gaps between its parts drawn darker (0.55 of the colour)."""
    from sqfit.geometry.placement import yaw
    from sqfit.geometry.rotations import axis_angle_from_matrix
    from sqfit.observe.maps import part_seams
    from sqfit.render.fast import render_labels, render_masks

    cam = Camera.default(128, 128)
    t = sqfit.load_template(category)
    e = math.radians(12)
    R, _ = look_at(np.array([0.0, math.sin(e), math.cos(e)]), np.zeros(3))
    P = t.parameters()
    for a, v in zip("xyz", axis_angle_from_matrix(R @ yaw(0.35))):
        P.set(f"rot_{a}", v)
    for a, v in zip("xyz", (0.1, 0.1, 3.2)):
        P.set(f"t{a}", v)
    for leaf, q in zip(t.leaves, states):
        P.set(f"{leaf.name}.q", q)
    mask = render_masks({"object": t.pose(P)}, cam)["object"]
    image = np.full((128, 128, 3), 180, np.uint8)
    image[mask] = (90, 110, 160)
    if gaps:
        image[part_seams(render_labels({"object": t.pose(P)}, cam))] = (50, 60, 88)
    return image, mask, cam


@pytest.fixture(scope="module")
def symmetric():
    """The washing machine's silhouette alone: the edge term is off, since
    the flat image shows no gap around its door, and that is evidence
    (test_the_doors_gap_tells_the_front)."""
    image, mask, cam = _scene("washing_machine", [0.0])
    r = sqfit.fit(image, {"object": mask}, "washing_machine", camera=cam, search_edges=0.0)
    return r, sqfit.sample(r, nsteps=120, rng=4)


def test_the_doors_gap_tells_the_front():
    """The same closed washing machine, its silhouette alike from the front
    and the back: with the gap around its door drawn dark the fit faces
    the camera as the truth does (its front, +z, toward the camera); in
    one flat colour, a front would show a gap the image does not have, and
    the fit turns its back."""
    def facing(image, mask, cam):
        r = sqfit.fit(image, {"object": mask}, "washing_machine", camera=cam)
        assert r.success, r.message
        return r.to_dict()["object"]["rotation"]

    from sqfit.geometry.rotations import matrix_from_quaternion

    fronts = {}
    for gaps in (True, False):
        q = facing(*_scene("washing_machine", [0.0], gaps=gaps))
        fronts[gaps] = (matrix_from_quaternion(q) @ np.array([0.0, 0.0, 1.0]))[2]  # < 0: toward the camera
    assert fronts[True] < -0.5 < 0.5 < fronts[False]


def test_symmetric_scene_is_a_coin_flip(symmetric):
    r, post = symmetric
    assert len(post.weights) >= 2
    assert post.flip_probability == pytest.approx(0.5, abs=0.15)


def test_asymmetric_scene_is_not_flipped():
    """A dishwasher with its person squatting before it, a hand on its door
    (nothing in the way): the person's layout and the floor leave no doubt
    which way it faces."""
    from sqfit.datasets.sample import sample_path

    test = sqfit.datasets.load(sample_path(), "test")
    s = test[test.ids.index("dishwasher_0002")]
    assert s.gt["scene"]["interaction"] == "reach" and not s.gt["scene"]["occluder"]
    r = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera)
    post = sqfit.sample(r, nsteps=120, rng=4)
    assert post.flip_probability < 0.1


def test_seeded_runs_are_reproducible(symmetric):
    r, _ = symmetric
    a = sqfit.sample(r, nsteps=20, rng=11)
    b = sqfit.sample(r, nsteps=20, rng=11)
    c = sqfit.sample(r, nsteps=20, rng=12)
    assert np.array_equal(a.chain, b.chain) and np.array_equal(a.weights, b.weights)
    assert not np.array_equal(a.chain, c.chain)


def test_backend_resumes_to_the_same_chain(symmetric, tmp_path):
    r, _ = symmetric
    path = tmp_path / "run.h5"
    # past the pilot (50 steps), so the light modes stop and the others go on
    short = sqfit.sample(r, nsteps=60, rng=5, backend=path)
    resumed = sqfit.sample(r, nsteps=90, rng=5, backend=path)
    fresh = sqfit.sample(r, nsteps=90, rng=5)
    assert short.chain.shape[0] < resumed.chain.shape[0]
    assert np.array_equal(resumed.chain, fresh.chain)
    with pytest.raises(ValueError, match="walkers"):
        sqfit.sample(r, nsteps=90, rng=5, backend=path, nwalkers=2 * len(short.names) + 2)


def test_json_round_trip_keeps_the_summary(symmetric):
    import json

    r, post = symmetric
    r.posterior = post  # sample() attaches its posterior to the result; other tests sampled it again
    back = FitResult.from_dict(json.loads(json.dumps(r.to_dict())))
    assert back.posterior.flip_probability == pytest.approx(post.flip_probability)
    assert back.posterior.modes == json.loads(json.dumps(post.modes))
    assert back.posterior.intervals()["tz"] == pytest.approx(post.intervals()["tz"])
    assert set(back.posterior.ess) == set(post.names)
    assert "chain" not in json.dumps(r.to_dict()["posterior"])
    with pytest.raises(ValueError, match="no chain"):
        back.posterior.chain


def test_summary_and_pictures(symmetric):
    r, post = symmetric
    text = str(post.summary())
    assert "tz" in text and "flip probability" in text
    pic = post.draw()
    assert pic.dtype == np.uint8 and pic.shape[0] > 2 * 128  # a row per mode
    ivs = post.intervals()
    assert all(v["5%"] <= v["50%"] <= v["95%"] for v in ivs.values())


def test_bad_input_is_refused(symmetric):
    r, post = symmetric
    failed = FitResult(category="washing_machine", variant="full", success=False, message="Diverged: far")
    with pytest.raises(ValueError, match="failed fit"):
        sqfit.sample(failed)
    no_object = FitResult(category="washing_machine", variant="full", observations=r.observations, options=r.options)
    with pytest.raises(ValueError, match="no object"):
        sqfit.sample(no_object)
    with pytest.raises(ValueError, match=f"at least {2 * len(post.names)}"):
        sqfit.sample(r, nwalkers=2 * len(post.names) - 1)
    with pytest.raises(ValueError, match="no observations"):
        sqfit.sample(FitResult.from_dict(r.to_dict()))
    with pytest.raises(ValueError, match="unknown sampler settings"):
        sqfit.sample(r, temprature=0.1)


def test_human_root_sampled_with_its_keypoints():
    from sqfit.datasets.sample import sample_path

    test = sqfit.datasets.load(sample_path(), "test")
    s = test[test.ids.index("trashcan_0000")]
    r = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera)
    # one yaw mode and short mode searches: the person's spread, not the object's modes, is tested here
    quick = dict(nsteps=40, rng=0, human=True, mode_yaws_deg=(0.0,), pilot_steps=20, mode_evals=60, pilot_draws=200,
                 proposal_draws=200)
    sharp = sqfit.sample(r, keypoint_noise_px=2.0, **quick)
    loose = sqfit.sample(r, keypoint_noise_px=16.0, **quick)
    assert sharp.names[-6:] == ["human.rot_x", "human.rot_y", "human.rot_z", "human.tx", "human.ty", "human.tz"]
    # the keypoints hold the person: the sharper they are, the narrower its depth
    width = {k: p.intervals()["human.tz"]["95%"] - p.intervals()["human.tz"]["5%"] for k, p in
             (("sharp", sharp), ("loose", loose))}
    assert width["sharp"] < 0.6 * width["loose"]
    q = sharp.intervals()["human.tz"]
    assert q["5%"] < r.human.params["tz"].value < q["95%"]


def test_root_frame_keypoints_follow_a_moved_root_as_the_kinematics_do():
    """The posterior moves only the person's root: keypoints taken once in
    the root's frame and moved with it equal the body's kinematics at the
    moved root, and not at another pose of the joints."""
    from sqfit.fit.context import HumanPose, root_frame_keypoints

    h = sqfit.load_template("human")
    P = h.parameters()
    for name, v in (("tz", 3.0), ("rot_x", 2.9), ("rot_y", 0.4), ("left_forearm.ry", -0.7), ("right_thigh.rx", -0.5)):
        P.set(name, v)
    local = root_frame_keypoints(h, P.values())
    Q = P.copy()
    for name, v in (("tx", 0.3), ("ty", -0.2), ("tz", 4.1), ("rot_x", 2.5), ("rot_y", -0.3), ("rot_z", 0.2)):
        Q.set(name, v)
    fast = np.asarray(HumanPose(h, Q.values(), root_keypoints=local).keypoints)
    full = np.asarray(HumanPose(h, Q.values()).keypoints)
    np.testing.assert_allclose(fast, full, atol=1e-9)
    Q.set("left_forearm.ry", 0.0)  # a joint moved: the root-frame keypoints no longer hold
    assert np.abs(fast - np.asarray(HumanPose(h, Q.values()).keypoints)).max() > 0.05


def test_diagnostics_see_walkers_that_have_not_mixed():
    from sqfit.posterior.posterior import chain_diagnostics

    rng = np.random.default_rng(0)
    iid = rng.standard_normal((300, 20, 2))
    ess, rhat = chain_diagnostics(iid)
    assert np.all(ess > 0.7 * 300 * 20) and np.all(np.abs(rhat - 1) < 0.02)
    stuck = iid + np.linspace(-2, 2, 20)[None, :, None]  # each walker about its own mean
    ess, rhat = chain_diagnostics(stuck)
    assert np.all(ess < 0.05 * 300 * 20) and np.all(rhat > 1.5)
