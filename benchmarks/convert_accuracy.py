"""Accuracy of mesh-to-superquadric conversion on trimesh primitives.

    python benchmarks/convert_accuracy.py

Each shape is moved by a random rigid motion, sampled, fitted, and compared
with the symmetric surface Chamfer (10,000 points on each surface measured
against a dense sampling of the other).
"""

import time

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from sqfit.templates.convert import fit_mesh

SHAPES = {
    "box 0.4 x 0.2 x 0.1": lambda: trimesh.creation.box((0.4, 0.2, 0.1)),
    "icosphere r=0.3": lambda: trimesh.creation.icosphere(4, 0.3),
    "cylinder r=0.1 h=0.5": lambda: trimesh.creation.cylinder(0.1, 0.5, sections=64),
    "capsule r=0.1 h=0.4": lambda: trimesh.creation.capsule(0.4, 0.1, count=[32, 32]),
}


def surface_chamfer(mesh, prim, n=10000, dense=300000):
    a, _ = trimesh.sample.sample_surface(mesh, n, seed=1)
    A, _ = trimesh.sample.sample_surface(mesh, dense, seed=2)
    b, _ = prim.sample(n, 3)
    B, _ = prim.sample(dense, 4)
    return 0.5 * (cKDTree(B).query(a)[0].mean() + cKDTree(A).query(b)[0].mean())


def main():
    print(f"| {'shape':22s} | Chamfer / extent | eps | seconds |")
    print("|---|---|---|---|")
    for name, make in SHAPES.items():
        mesh = make()
        rng = np.random.default_rng(7)
        T = trimesh.transformations.random_rotation_matrix(rng.random(3))
        T[:3, 3] = rng.uniform(-1, 1, 3)
        mesh.apply_transform(T)
        t = time.perf_counter()
        fit = fit_mesh(mesh, 2000, rng=0)
        dt = time.perf_counter() - t
        c = surface_chamfer(mesh, fit.primitive) / np.ptp(mesh.vertices, axis=0).max()
        e = fit.primitive.eps
        print(f"| {name:22s} | {100 * c:.2f}% | ({e[0]:.2f}, {e[1]:.2f}) | {dt:.1f} |")


if __name__ == "__main__":
    main()
