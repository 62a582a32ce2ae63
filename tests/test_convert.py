import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from sqfit.templates.convert import fit_mesh, fit_superquadric, segment_by_groups, segment_by_skin_weights, urdf_to_template
from sqfit.templates.template import Template


def surface_chamfer(mesh, prim, n=10000, dense=300000):
    """Symmetric Chamfer between surfaces: n points on each, distances to a
    dense sampling of the other (so sampling noise stays far below 1%)."""
    a, _ = trimesh.sample.sample_surface(mesh, n, seed=1)
    A, _ = trimesh.sample.sample_surface(mesh, dense, seed=2)
    b, _ = prim.sample(n, 3)
    B, _ = prim.sample(dense, 4)
    return 0.5 * (cKDTree(B).query(a)[0].mean() + cKDTree(A).query(b)[0].mean())


SHAPES = {
    "box": lambda: trimesh.creation.box((0.4, 0.2, 0.1)),
    "sphere": lambda: trimesh.creation.icosphere(4, 0.3),
    "cylinder": lambda: trimesh.creation.cylinder(0.1, 0.5, sections=64),
    "capsule": lambda: trimesh.creation.capsule(0.4, 0.1, count=[32, 32]),
}


@pytest.mark.parametrize("name", list(SHAPES))
def test_primitive_meshes_convert_within_one_percent(name):
    mesh = SHAPES[name]()
    # a random rigid motion, so the PCA start and axis search are exercised
    rng = np.random.default_rng(7)
    T = trimesh.transformations.random_rotation_matrix(rng.random(3))
    T[:3, 3] = rng.uniform(-1, 1, 3)
    mesh.apply_transform(T)
    fit = fit_mesh(mesh, 2000, rng=0)
    size = np.ptp(mesh.vertices, axis=0).max()
    assert surface_chamfer(mesh, fit.primitive) < 0.01 * size


def test_fit_rejects_too_few_points():
    with pytest.raises(ValueError, match="points"):
        fit_superquadric(np.zeros((5, 3)))


def test_segment_by_skin_weights_and_groups(tmp_path):
    a = trimesh.creation.box((0.2, 0.2, 0.2))
    b = trimesh.creation.box((0.2, 0.2, 0.2))
    b.apply_translation([0.5, 0, 0])
    both = trimesh.util.concatenate([a, b])
    n = len(a.vertices)
    weights = {"bone_a": [(i, 1.0) for i in range(n)],
               "bone_b": [(i, 0.9) for i in range(n, 2 * n)] + [(i, 0.1) for i in range(n)]}
    parts = segment_by_skin_weights(both, weights, {"bone_a": "left", "bone_b": "right"})
    assert set(parts) == {"left", "right"}
    assert np.isclose(parts["right"].vertices[:, 0].mean(), 0.5)
    path = tmp_path / "two.obj"
    path.write_text(trimesh.exchange.obj.export_obj(trimesh.Scene({"first": a, "second": b}),
                                                    include_normals=False))
    groups = segment_by_groups(path)
    assert len(groups) == 2


URDF = """<?xml version="1.0"?>
<robot name="toy_cabinet">
  <link name="base"/>
  <link name="body"><visual><origin xyz="0 0 0"/><geometry><mesh filename="body.stl"/></geometry></visual></link>
  <link name="door"><visual><origin xyz="0.2 0 0"/><geometry><mesh filename="door.stl"/></geometry></visual></link>
  <joint name="fix" type="fixed"><parent link="base"/><child link="body"/><origin xyz="0 0.5 0"/></joint>
  <joint name="hinge" type="revolute"><parent link="body"/><child link="door"/>
    <origin xyz="-0.2 0 0.16" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5708"/></joint>
</robot>
"""


def make_urdf(tmp_path):
    trimesh.creation.box((0.4, 1.0, 0.3)).export(tmp_path / "body.stl")
    trimesh.creation.box((0.4, 1.0, 0.02)).export(tmp_path / "door.stl")
    p = tmp_path / "toy.urdf"
    p.write_text(URDF)
    return p


def test_urdf_converts_to_a_template(tmp_path):
    data = urdf_to_template(make_urdf(tmp_path))
    t = Template(data)
    assert t.root.name == "body" and [p.name for p in t.leaves] == ["door"]
    j = t.part("door").joint
    assert j.type == "revolute"
    assert np.allclose(j.axis, [0, 1, 0]) and np.allclose(np.degrees(j.limits), [0, 90])
    # the pivot is at the hinge, relative to the root part's centre
    assert np.allclose(j.pivot, [-0.2, 0, 0.16], atol=0.01)
    assert np.allclose(np.sort(2 * t.root.size), [0.3, 0.4, 1.0], atol=0.01)
    door = t.part("door").primitive()
    assert np.allclose(door.translation, [0.0, 0.0, 0.16], atol=0.01)


def test_sqfit_convert_command(tmp_path):
    urdf = make_urdf(tmp_path)
    out = tmp_path / "toy.json"
    r = subprocess.run([sys.executable, "-m", "sqfit", "convert", str(urdf), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    assert data["name"] == "toy_cabinet" and len(data["parts"]) == 2
    bad = subprocess.run([sys.executable, "-m", "sqfit", "convert", str(tmp_path / "nope.urdf"),
                          "--out", str(out)], capture_output=True, text=True)
    assert bad.returncode == 2 and "does not exist" in bad.stderr


def test_urdf_errors_name_the_problem(tmp_path):
    p = tmp_path / "broken.urdf"
    p.write_text("<robot><link name='a'>")
    with pytest.raises(ValueError, match="not valid URDF"):
        urdf_to_template(p)
    p.write_text(URDF.replace("body.stl", "missing.stl"))
    with pytest.raises(FileNotFoundError, match="missing.stl"):
        urdf_to_template(p)
