import json

import casadi as ca
import numpy as np
import pytest

import sqfit
from sqfit import Parameter, Parameters, categories, load_template
from sqfit.geometry.rotations import matrix_from_axis_angle

EXPECTED = ["door", "refrigerator", "microwave", "trashcan", "cardboard", "drawer", "car_trunk",
            "car_hood", "washing_machine", "oven", "dishwasher", "storage", "murphy_bed", "book",
            "car_door", "big_scissors", "laptop", "pizza_box"]


def test_categories_are_the_papers_18():
    assert categories() == EXPECTED


@pytest.mark.parametrize("name", EXPECTED)
def test_every_object_template_loads_with_sane_joints(name):
    t = load_template(name)
    assert t.kind == "object" and t.name == name
    assert len(t.leaves) >= 1
    assert np.allclose(t.up, [0, 1, 0]) and np.allclose(t.front, [0, 0, 1])
    for leaf in t.leaves:
        j = leaf.joint
        assert j.type in ("revolute", "prismatic")
        assert j.limits[0] <= j.common <= j.limits[1]
        assert np.isclose(np.linalg.norm(j.axis), 1)
    P = t.parameters()
    lo, hi = P.bounds()
    assert np.all(lo <= P.vector()) and np.all(P.vector() <= hi)
    assert set(t.part_states()) == {p.name for p in t.leaves}


def test_real_world_sizes_and_limits():
    fridge = load_template("refrigerator").root
    assert np.allclose(2 * fridge.size[[0, 2]], [0.7, 0.64], atol=0.1) and np.isclose(2 * fridge.size[1], 1.8)
    lap = load_template("laptop")
    assert np.allclose(2 * lap.root.size, [0.33, 0.02, 0.23])
    assert np.allclose(np.degrees(lap.part("lid").joint.limits), [0, 135])
    assert np.allclose(load_template("drawer").part("drawer").joint.limits, [0, 0.5])
    for car in ("car_trunk", "car_hood", "car_door"):
        assert load_template(car).root.name == "car_body"


def test_unknown_template_lists_valid_names():
    with pytest.raises(ValueError, match="refrigerator.*human"):
        load_template("fridge")
    with pytest.raises(ValueError, match="unknown part"):
        load_template("laptop").part("screen")


def test_human_is_175_tall_with_coco_keypoints():
    h = load_template("human")
    assert h.kind == "human" and len(h.parts) == 20
    m = h.pose()
    ys = np.concatenate([p.sample(4000, 0)[0] for p in m.primitives.values()])
    # the default pose is upright facing the camera: height along camera y
    assert abs(np.ptp(ys[:, 1]) - 1.75) < 0.01
    kp = m.keypoints()
    assert kp.shape == (17, 3)
    names = sqfit.templates.human.COCO17
    # camera y points down: head above shoulders above hips above knees above ankles
    y = dict(zip(names, kp[:, 1]))
    assert y["nose"] < y["left_shoulder"] < y["left_hip"] < y["left_knee"] < y["left_ankle"]
    # left and right are mirror images in the T-pose
    assert np.isclose(kp[names.index("left_wrist"), 0], -kp[names.index("right_wrist"), 0], atol=1e-6)
    # T-pose: wrists at shoulder height
    assert abs(y["left_wrist"] - y["left_shoulder"]) < 0.05


def _with(t, **kv):
    P = t.parameters()
    for k, v in kv.items():
        P.set(k.replace("__", "."), v)
    return P


def test_object_rest_pose_round_trips_to_the_template():
    t = load_template("microwave")
    P = _with(t, rot_x=0.0, tx=0.0, ty=0.0, tz=0.0, door__q=0.0)
    m = t.pose(P)
    for part in t.parts:
        prim = m.primitives[part.name]
        assert np.allclose(prim.translation, part.translation, atol=1e-12)
        assert np.allclose(prim.matrix, part.matrix, atol=1e-12)
        assert np.allclose(prim.size, part.size)


@pytest.mark.parametrize("name", ["door", "laptop", "refrigerator", "book", "big_scissors"])
def test_revolute_leaf_turns_rigidly_about_its_axis(name, rng):
    t = load_template(name)
    leaf = t.leaves[0]
    j = leaf.joint
    base = _with(t, rot_x=0.0, tx=0.0, ty=0.0, tz=0.0)
    pts_rest = leaf.primitive().sample(50, rng)[0]
    for q in np.linspace(j.limits[0], j.limits[1], 4):
        P = base.copy()
        P.set(f"{leaf.name}.q", q)
        m = t.pose(P)
        posed = np.stack([np.asarray(m.point(leaf.name, p)).ravel() for p in pts_rest])
        # distances to the axis line are kept, and the angle turned is q
        rel0 = pts_rest - j.pivot
        rel1 = posed - j.pivot
        d0 = np.linalg.norm(rel0 - np.outer(rel0 @ j.axis, j.axis), axis=1)
        d1 = np.linalg.norm(rel1 - np.outer(rel1 @ j.axis, j.axis), axis=1)
        assert np.allclose(d0, d1)
        assert np.allclose(rel1, rel0 @ matrix_from_axis_angle(j.axis * q).T)
        # the posed primitive is the same rigid motion of the rest one
        assert np.allclose(m.primitives[leaf.name].implicit(posed), leaf.primitive().implicit(pts_rest))


def test_prismatic_leaf_slides_along_its_axis():
    t = load_template("drawer")
    leaf = t.part("drawer")
    P = _with(t, rot_x=0.0, tx=0.0, ty=0.0, tz=0.0, drawer__q=0.3)
    assert np.allclose(t.pose(P).primitives["drawer"].translation, leaf.translation + 0.3 * leaf.joint.axis)


def test_root_scale_moves_the_pivot_and_root_pose_moves_everything():
    t = load_template("laptop")
    P = _with(t, rot_x=0.0, tx=0.0, ty=0.0, tz=0.0, lid__q=0.0, base__sz=1.2)
    piv = np.asarray(t.pose(P).point("lid", t.part("lid").joint.pivot)).ravel()
    assert np.allclose(piv, t.part("lid").joint.pivot * [1, 1, 1.2])
    R = matrix_from_axis_angle([0.3, -1.0, 0.5])
    P2 = P.copy()
    for ax, v in zip("xyz", [0.3, -1.0, 0.5]):
        P2.set(f"rot_{ax}", v)
    for ax, v in zip("xyz", [0.1, 0.2, 2.0]):
        P2.set(f"t{ax}", v)
    a, b = t.pose(P), t.pose(P2)
    for name in t.part_names:
        assert np.allclose(b.primitives[name].translation, R @ a.primitives[name].translation + [0.1, 0.2, 2.0])
        assert np.allclose(b.primitives[name].matrix, R @ a.primitives[name].matrix)


@pytest.mark.parametrize("name", ["refrigerator", "human"])
def test_symbolic_pose_matches_numeric_pose(name, rng):
    t = load_template(name)
    P = t.parameters()
    lo, hi = P.bounds()
    lo, hi = np.maximum(lo, -3), np.minimum(hi, 5)
    x_num = rng.uniform(lo, hi)
    x_sym = ca.SX.sym("x", len(x_num))
    sym = t.pose(P, x_sym)
    num = t.pose(P.updated(x_num))
    assert sym.symbolic and not num.symbolic
    pts = rng.uniform(-1, 1, (20, 3)) + [0, 0, 3]
    for part in t.part_names:
        f = ca.Function("f", [x_sym], [sym.primitives[part].implicit(pts)])
        assert np.allclose(np.asarray(f(x_num)).ravel(), num.primitives[part].implicit(pts), rtol=1e-8)


def test_human_joints_stay_connected(rng):
    t = load_template("human")
    P = t.parameters()
    lo, hi = P.bounds()
    P = P.updated(rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3)))
    m = t.pose(P)
    for part in t.parts[1:]:
        c = part.joint.center
        a = np.asarray(m.point(part.name, c)).ravel()
        b = np.asarray(m.point(part.parent, c)).ravel()
        assert np.allclose(a, b)


def test_parameters_vector_bounds_and_fixed_values():
    P = Parameters([Parameter("a", 1.0, 0, 2), Parameter("b", 5.0, vary=False), Parameter("c", -1.0, -3, 0)])
    assert np.allclose(P.vector(), [1, -1])
    lo, hi = P.bounds()
    assert np.allclose(lo, [0, -3]) and np.allclose(hi, [2, 0])
    v = P.values(np.array([1.5, -2.0]))
    assert v == {"a": 1.5, "b": 5.0, "c": -2.0}
    Q = Parameters.from_dict(P.updated([0.5, -0.5]).to_dict())
    assert np.allclose(Q.vector(), [0.5, -0.5])
    with pytest.raises(ValueError, match="outside"):
        Parameter("d", 3.0, 0, 2)
    with pytest.raises(ValueError, match="2 entries"):
        P.values(np.zeros(3))


def test_export_keeps_named_parts(tmp_path):
    import trimesh

    m = load_template("laptop").pose()
    for ext in ("glb", "obj", "ply"):
        p = m.export(tmp_path / f"laptop.{ext}")
        assert p.exists() and p.stat().st_size > 0
    scene = trimesh.load(tmp_path / "laptop.glb")
    names = set(scene.graph.nodes_geometry)
    assert {"laptop/base", "laptop/lid"} <= names
    assert scene.graph.transforms.parents["laptop/lid"] == "laptop/base"
    with pytest.raises(ValueError, match="path"):
        m.export(tmp_path / "laptop.stl")


@pytest.mark.parametrize("name", EXPECTED)
def test_every_moving_part_has_a_handle_on_its_own_surface(name):
    """A leaf's handle (the point a hand holds, template data) lies on its
    part, within the few centimetres a handle stands proud of a door, and
    nearer to it than to any other part, at both joint limits."""
    t = load_template(name)
    assert t.leaves
    for leaf in t.leaves:
        assert leaf.handle is not None, f"{name}.{leaf.name} has no handle"
    for limit in (0, 1):
        P = t.parameters()
        for leaf in t.leaves:
            P.set(f"{leaf.name}.q", leaf.joint.limits[limit])
        posed = t.pose(P)
        for leaf, h in ((t.part(n), p) for n, p in posed.handles().items()):
            gap = {n: float(np.min(np.linalg.norm(sq.sample(6000, rng=np.random.default_rng(0))[0] - h, axis=1)))
                   for n, sq in posed.primitives.items()}
            assert gap[leaf.name] < 0.04, (name, leaf.name, gap[leaf.name])
            assert min(gap, key=gap.get) == leaf.name, (name, leaf.name, gap)


def test_rest_faces_are_unit_directions_and_bad_ones_are_refused():
    """``rest_faces`` (template data) become unit vectors; a face that is
    not three finite numbers, or is zero, is refused naming the template."""
    from sqfit.templates.template import Template

    book = load_template("book")
    assert len(book.rest_faces) == 2 and np.allclose(book.rest_faces, [[0, 0, 1], [0, 0, -1]])
    assert load_template("refrigerator").rest_faces == []
    data = json.loads(json.dumps(book.data))
    data["rest_faces"] = [[0, 0, 2]]
    assert np.allclose(Template(data).rest_faces, [[0, 0, 1]])
    for bad in ([[0, 0, 0]], [[0, 1]], [[0, float("nan"), 1]]):
        data["rest_faces"] = bad
        with pytest.raises(ValueError, match="book: rest_faces"):
            Template(data)


def _surface(posed, seed):
    from sqfit.geometry import superquadric as sq

    return np.vstack([sq.sample_surface(1500, p.size, p.eps, p.translation, p.matrix, rng=seed)[0]
                      for p in posed.primitives.values()])


def test_the_declared_symmetries_are_exactly_the_half_turns_that_keep_the_shape(rng):
    """For every object template, each half turn of the root about a
    template axis, with each exchange of its leaves, is tried at three
    random part states: it keeps the surface where it was (within the
    sampling's own scatter) exactly when the template declares it."""
    import itertools

    from sqfit.evaluation.metrics import chamfer

    for name in categories():
        t = load_template(name)
        declared = {(tuple(np.round(np.diag(s.turn)).astype(int)), tuple(sorted(s.leaves.items())))
                    for s in t.symmetries}
        leaves = [p.name for p in t.leaves]
        found = set()
        for axis, perm in itertools.product(np.eye(3), itertools.permutations(leaves)):
            mapping = dict(zip(leaves, perm))
            if any(t.part(a).joint.type != t.part(b).joint.type for a, b in mapping.items()):
                continue
            same = True
            for _ in range(3):
                P = t.parameters()
                for a in "xyz":
                    P.set(f"rot_{a}", 0.0)
                for n in leaves:
                    P.set(f"{n}.q", rng.uniform(*t.part(n).joint.limits))
                Q = P.copy()
                for n in leaves:
                    Q.set(f"{n}.q", P[f"{mapping[n]}.q"].value)
                for a, v in zip("xyz", np.pi * axis):
                    Q.set(f"rot_{a}", v)
                A = _surface(t.pose(P), 1)
                if chamfer(A, _surface(t.pose(Q), 1)) > 1.5 * chamfer(A, _surface(t.pose(P), 2)):
                    same = False
                    break
            if same:
                found.add((tuple((2 * axis - 1).astype(int)), tuple(sorted(mapping.items()))))
        assert found == declared, (name, found, declared)
    assert [len(load_template(n).symmetries) for n in ("cardboard", "storage", "door")] == [1, 1, 0]


def test_a_symmetry_naming_a_missing_leaf_or_two_joint_types_is_refused():
    from sqfit.templates.template import Template

    data = json.loads(json.dumps(load_template("cardboard").data))
    data["symmetries"][0]["swap"] = [["front_flap", "lid"]]
    with pytest.raises(ValueError, match="cardboard: symmetries: each swap must name two different leaves"):
        Template(data)
    data["symmetries"][0] = {"half_turn": [0, 0, 0], "swap": []}
    with pytest.raises(ValueError, match="cardboard: symmetries: half_turn"):
        Template(data)
    data = json.loads(json.dumps(load_template("drawer").data))
    data["parts"].append({**data["parts"][1], "name": "flap",
                          "joint": {"type": "revolute", "axis": [1, 0, 0], "pivot": [0, 0, 0],
                                    "limits": [0, 90], "common": 0}})
    data["symmetries"] = [{"half_turn": [0, 1, 0], "swap": [["drawer", "flap"]]}]
    with pytest.raises(ValueError, match="must have the same joint type"):
        Template(data)
