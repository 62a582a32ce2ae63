"""The shading term: the faces of the parts' boxes against the image's colours."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import sqfit
from sqfit.datasets.synth import make_scene
from sqfit.fit import FitOptions, recipes
from sqfit.fit.object import shading_inputs
from sqfit.fit.search import ObjectSearch
from sqfit.geometry.camera import Camera
from sqfit.geometry.placement import yaw as yaw_matrix
from sqfit.geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle
from sqfit.observe.maps import region_variance_share
from sqfit.render.fast import render_faces, visible_faces
from sqfit.render.scene import SceneArrays


def _box(size, R, t):
    return SceneArrays(np.array([size], float), np.array([[0.1, 0.1]]), np.array([t], float), np.array([R], float),
                       np.array([2]), np.array([0]), ["box"])


def test_a_box_facing_the_camera_shows_one_face_and_turned_shows_two():
    _, _, index = visible_faces([[0.5, 0.5, 0.5]], [np.eye(3)], [[0.0, 0.0, 5.0]])
    assert index.tolist() == [5]  # the -z face, towards the camera
    R = yaw_matrix(math.radians(40))
    corners, centres, index = visible_faces([[0.5, 0.5, 0.5]], [R], [[0.0, 0.0, 5.0]])
    assert len(index) == 2 and 2 not in index and 3 not in index  # two side faces, neither top nor bottom
    assert np.all(np.einsum("ij,ij->i", centres - [0.0, 0.0, 5.0], centres) < 0.5 * 25.0)  # the near halves


def test_face_render_covers_the_projected_face():
    cam = Camera(np.array([[100.0, 0, 49.5], [0, 100.0, 49.5], [0, 0, 1]]), 100, 100)
    lab = render_faces(_box([0.5, 0.25, 0.5], np.eye(3), [0.0, 0.0, 5.0]), cam)
    # the -z face at depth 4.5: 2 * 100 * 0.5 / 4.5 by 2 * 100 * 0.25 / 4.5 pixels, and the
    # pixels on its edges (cv2.fillConvexPoly fills those too)
    w, h = 100 / 4.5, 50 / 4.5
    assert set(np.unique(lab)) == {0, 6}
    assert w * h <= np.count_nonzero(lab) <= (w + 2) * (h + 2)


def test_region_variance_share_is_zero_for_piecewise_constant_values_and_one_for_a_wrong_split():
    rng = np.random.default_rng(0)
    labels = rng.integers(1, 4, 300)
    values = np.array([[0.1, 0.2, 0.3], [0.9, 0.1, 0.5], [0.4, 0.7, 0.2]])[labels - 1]
    assert region_variance_share(values, labels) == pytest.approx(0.0, abs=1e-9)
    other = rng.integers(1, 4, 300)  # regions unrelated to the values
    assert region_variance_share(values, other) > 0.9
    assert region_variance_share(values, np.zeros(300, int)) == 1.0  # nothing seen


def _shading_search(s, t):
    opts = FitOptions().with_overrides(search_shading=1.0)
    uses = [u for u in recipes.stage("object_search").terms if u.term == "search_shading"]
    search = ObjectSearch(t, s.camera, s.gt_masks["object"], None, opts, uses)
    obs = SimpleNamespace(image=s.image, masks={"object": s.gt_masks["object"]}, camera=s.camera)
    search.inputs.values.update(shading_inputs(obs, opts))
    return search


@pytest.mark.parametrize("category, idx", [("refrigerator", 0), ("washing_machine", 1), ("oven", 3)])
def test_shading_term_alone_finds_the_true_turn_about_the_up_axis(category, idx):
    """The true pose turned about the object's up axis by -40 to 40
    degrees: the shading term alone is lowest within 8 degrees of the
    truth in these scenes, where two faces of different brightness show.
    (It does not decide everywhere: a view with one bright face, such as
    microwave 1 of this seed, leaves it flat.)"""
    s, t, search, z_true = _scene_search(category, idx)
    turns = np.arange(-40.0, 41.0, 2.0)
    values = [search.loss_terms(_turned(z_true, a))["search_shading"] for a in turns]
    assert abs(turns[int(np.argmin(values))]) <= 8.0


def test_shading_term_tells_an_open_refrigerator_from_its_half_turn():
    """Turned half round, the refrigerator's open doors go behind its body
    and the door pixels of the mask are left to the body's faces (or to no
    face): the colours are explained worse than at the truth."""
    s, t, search, z_true = _scene_search("refrigerator", 0)
    assert search.loss_terms(z_true)["search_shading"] < search.loss_terms(_turned(z_true, 180.0))["search_shading"]


def _scene_search(category, idx):
    s = make_scene(category, idx, 77, 160)
    t = sqfit.load_template(category)
    search = _shading_search(s, t)
    return s, t, search, search.space.from_params(t.parameters_at(s.gt["object"]["parameters"]))


def _turned(z, degrees):
    """The search vector ``z`` turned by ``degrees`` about its own up axis."""
    R = matrix_from_axis_angle(z[:3])
    out = z.copy()
    out[:3] = axis_angle_from_matrix(matrix_from_axis_angle(R[:, 1] * math.radians(degrees)) @ R)
    return out
