"""Meshes to superquadrics, done classically (no network).

:func:`fit_superquadric` fits one primitive to a point set by robust
nonlinear least squares on the EMS radial distance, from a PCA
initialisation, trying the axis permutations and the shape-exponent duality
switch as EMS does and keeping the best.  :func:`segment_by_skin_weights`,
:func:`segment_by_groups` and :func:`segment_by_files` cut a mesh into parts;
:func:`urdf_to_template` turns a URDF with one mesh per link (the
PartNet-Mobility/SAPIEN layout) into a sqfit object template.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from ..geometry import constants
from ..geometry import superquadric as sq
from ..geometry.rotations import (
    matrix_from_axis_angle,
    matrix_from_euler_xyz,
    quaternion_from_matrix,
)
from ..geometry.primitive import Superquadric, check_points

E_LO, E_HI = constants.EPS_MIN, constants.EPS_MAX


@dataclass
class ConvertFit:
    """A fitted primitive with its residual statistics (metres)."""

    primitive: Superquadric
    rms: float
    starts: int


def _pca_frame(points):
    c = points.mean(axis=0)
    X = points - c
    w, V = np.linalg.eigh(X.T @ X / len(X))
    V = V[:, ::-1]  # largest variance first
    if np.linalg.det(V) < 0:
        V[:, 2] *= -1
    return c, V


def _unpack(x, R_init):
    size = x[0:3]
    eps = x[3:5]
    t = x[5:8]
    R = R_init @ matrix_from_axis_angle(x[8:11])
    return size, eps, t, R


def _residuals(x, points, R_init, weights):
    size, eps, t, R = _unpack(x, R_init)
    r = sq.radial_distance(points, size, eps, t, R)
    return r * weights


def fit_superquadric(points, rng=None, max_points=3000, loss="soft_l1", f_scale=None,
                     eps_starts=(0.3, 1.0)) -> ConvertFit:
    """Fit one superquadric to surface points.

    Parameters
    ----------
    points : (n, 3) float, metres
        Points on the surface of one part (n >= 12).
    rng : int or Generator, optional
        Used only to subsample more than ``max_points`` points.
    loss : str
        Robust loss of :func:`scipy.optimize.least_squares`.
    f_scale : float, optional
        Inlier scale (metres) of the robust loss; 1% of the point cloud's
        extent if None.
    eps_starts : sequence of float
        Initial shape exponents tried for (e1, e2) together.

    Returns
    -------
    ConvertFit
        The best primitive over the starts (3 axis assignments x the eps
        starts, then the duality switch of the best), with its RMS radial
        residual.
    """
    P = check_points(points)
    if len(P) < 12:
        raise ValueError(f"points must hold at least 12 points, got {len(P)}")
    rng = np.random.default_rng(rng)
    if len(P) > max_points:
        P = P[rng.choice(len(P), max_points, replace=False)]
    c, V = _pca_frame(P)
    extent = float(np.ptp(P, axis=0).max())
    f_scale = 0.01 * extent if f_scale is None else f_scale

    def run(x0, R0):
        return _solve_primitive(P, x0, R0, c, extent, loss, f_scale), R0

    tried = [run(np.r_[half, e, e, c, 0.0, 0.0, 0.0], R0) for R0, half in _axis_frames(P, c, V) for e in eps_starts]
    best = min(tried, key=lambda t: t[0].cost)
    # duality switch (EMS): the same shape is nearly reachable with the roles
    # of the exponents exchanged after a 45 degree turn; try the switched
    # exponents from the best solution too
    switched = [run(x1, best[1]) for x1 in _switched_exponents(best[0].x)]
    res, R0 = min([best, *switched], key=lambda t: t[0].cost)
    size, eps, t, R = _unpack(res.x, R0)
    rms = float(np.sqrt(np.mean(sq.radial_distance(P, size, eps, t, R) ** 2)))
    prim = Superquadric(size, np.clip(eps, E_LO, E_HI), t, quaternion_from_matrix(R))
    return ConvertFit(prim, rms, len(tried) + len(switched))


def _solve_primitive(P, x0, R0, c, extent, loss, f_scale):
    """One bounded robust least-squares fit of a primitive to ``P`` from
    ``x0`` (half sizes, exponents, centre, rotation vector about ``R0``)."""
    lo = np.r_[np.full(3, 1e-4), E_LO, E_LO, c - extent, np.full(3, -np.pi)]
    hi = np.r_[np.full(3, extent), E_HI, E_HI, c + extent, np.full(3, np.pi)]
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    return least_squares(_residuals, x0, bounds=(lo, hi), args=(P, R0, np.ones(len(P))), loss=loss,
                         f_scale=f_scale, max_nfev=200, x_scale="jac")


def _axis_frames(P, c, V):
    """The three choices of which PCA axis (columns of ``V``) is the
    primitive's z (e1) axis: ``(R0, half sizes)`` each, R0 right-handed."""
    for perm in ((1, 2, 0), (2, 0, 1), (0, 1, 2)):
        R0 = V[:, perm]
        if np.linalg.det(R0) < 0:
            R0[:, 0] *= -1
        local = (P - c) @ R0
        yield R0, np.maximum(np.percentile(np.abs(local), 98, axis=0), 1e-3)


def _switched_exponents(x):
    """Copies of the solution ``x`` with its exponents swapped or mirrored
    about 1 (the duality switch's starts)."""
    for e_sw in ((x[4], x[3]), (2.0 - x[3], x[4]), (x[3], 2.0 - x[4])):
        x1 = x.copy()
        x1[3:5] = np.clip(e_sw, E_LO, E_HI)
        yield x1


def surface_points(mesh, n=4000, rng=None):
    """``n`` points sampled uniformly by area on a trimesh mesh."""
    import trimesh

    rng = np.random.default_rng(rng)
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
    return np.asarray(pts)


def fit_mesh(mesh, n=4000, rng=None) -> ConvertFit:
    """Fit one superquadric to a mesh's surface."""
    return fit_superquadric(surface_points(mesh, n, rng), rng=rng)


# --------------------------------------------------------------------------
# segmentation
def segment_by_skin_weights(mesh, weights, bone_to_part):
    """Cut a mesh into parts by each vertex's dominant bone.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    weights : dict
        ``{bone: [(vertex index, weight), ...]}``.
    bone_to_part : dict
        ``{bone: part name}``; bones not listed are ignored.

    Returns ``{part: trimesh.Trimesh}``, each the faces whose vertices all
    belong to that part.
    """
    nv = len(mesh.vertices)
    best_w = np.zeros(nv)
    part_names = sorted(set(bone_to_part.values()))
    index = {p: i for i, p in enumerate(part_names)}
    # sum the weights of all bones of a part first, then take the dominant part
    acc = np.zeros((nv, len(part_names)))
    for bone, pairs in weights.items():
        p = bone_to_part.get(bone)
        if p is None or not pairs:
            continue
        arr = np.asarray(pairs, float)
        idx = arr[:, 0].astype(int)
        ok = idx < nv
        np.add.at(acc[:, index[p]], idx[ok], arr[ok, 1])
    best_w = acc.max(axis=1)
    label = np.where(best_w > 0, acc.argmax(axis=1), -1)
    return _split_by_vertex_label(mesh, label, part_names)


def _split_by_vertex_label(mesh, label, part_names):
    faces = np.asarray(mesh.faces)
    fl = label[faces]
    out = {}
    for i, name in enumerate(part_names):
        keep = np.all(fl == i, axis=1)
        if keep.sum() < 4:
            continue
        out[name] = mesh.submesh([np.flatnonzero(keep)], append=True)
    return out


def read_obj_groups(path):
    """Vertices in file order (n, 3) and triangulated faces per object/group
    name (``o`` or ``g`` lines) of a Wavefront OBJ file."""
    V, groups, name = [], {}, "default"
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                V.append([float(x) for x in line.split()[1:4]])
            elif line.startswith(("o ", "g ")):
                name = line.split(maxsplit=1)[1].strip() if len(line.split()) > 1 else "default"
            elif line.startswith("f "):
                idx = [int(t.split("/")[0]) for t in line.split()[1:]]
                idx = [i - 1 if i > 0 else len(V) + i for i in idx]
                faces = groups.setdefault(name, [])
                for k in range(1, len(idx) - 1):
                    faces.append([idx[0], idx[k], idx[k + 1]])
    if not V:
        raise ValueError(f"{path}: no vertices found")
    return np.asarray(V, float), {k: np.asarray(f, int) for k, f in groups.items() if f}


def segment_by_groups(path):
    """Parts of an OBJ file by its object/group names: ``{name: mesh}``."""
    import trimesh

    V, groups = read_obj_groups(path)
    out = {}
    for name, F in groups.items():
        used, inv = np.unique(F, return_inverse=True)
        out[name] = trimesh.Trimesh(V[used], inv.reshape(F.shape), process=False)
    return out


def segment_by_files(paths):
    """One part per mesh file: ``{file stem: mesh}``."""
    import trimesh

    return {Path(p).stem: trimesh.load(p, force="mesh", process=False) for p in paths}


# --------------------------------------------------------------------------
# URDF
def _origin(el):
    T = np.eye(4)
    o = el.find("origin") if el is not None else None
    if o is not None:
        xyz = np.array([float(v) for v in o.get("xyz", "0 0 0").split()])
        rpy = np.array([float(v) for v in o.get("rpy", "0 0 0").split()])
        # URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z
        Rz = matrix_from_euler_xyz([0, 0, rpy[2]])
        Ry = matrix_from_euler_xyz([0, rpy[1], 0])
        Rx = matrix_from_euler_xyz([rpy[0], 0, 0])
        T[:3, :3] = Rz @ Ry @ Rx
        T[:3, 3] = xyz
    return T


def _link_meshes(link, base_dir):
    import trimesh

    meshes = []
    for vis in link.findall("visual"):
        g = vis.find("geometry/mesh")
        if g is None:
            continue
        fn = g.get("filename", "")
        fn = fn.replace("package://", "")
        p = (base_dir / fn).resolve()
        if not p.exists():
            raise FileNotFoundError(f"URDF link {link.get('name')!r}: mesh file {fn!r} not found at {p}")
        m = trimesh.load(p, force="mesh", process=False)
        sc = g.get("scale")
        if sc:
            m.apply_scale(np.array([float(v) for v in sc.split()]))
        m.apply_transform(_origin(vis))
        meshes.append(m)
    return meshes


def _read_urdf(path):
    """``(robot element, links by name, child joints by link, root link)``."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"URDF file not found: {path}")
    try:
        root_el = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"{path} is not valid URDF XML: {exc}") from None
    links = {l.get("name"): l for l in root_el.findall("link")}
    parent_of, children = {}, {n: [] for n in links}
    for j in root_el.findall("joint"):
        p, c = j.find("parent").get("link"), j.find("child").get("link")
        if p not in links or c not in links:
            raise ValueError(f"{path}: joint {j.get('name')!r} names an unknown link")
        parent_of[c] = j
        children[p].append(j)
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        raise ValueError(f"{path}: expected one root link, found {roots}")
    return root_el, links, children, roots[0]


def _canonical_frame(up, front):
    """Rows: the template's x, y (up) and z (front) axes in the URDF frame."""
    up, front = np.asarray(up, float), np.asarray(front, float)
    up, front = up / np.linalg.norm(up), front / np.linalg.norm(front)
    if abs(up @ front) > 1e-6:
        raise ValueError("up and front must be perpendicular")
    return np.stack([np.cross(up, front), up, front])


def _joint_info(j, Tj):
    """A moving joint's type, axis and pivot (URDF world frame) and limits."""
    jt = j.get("type")
    ax = np.array([float(v) for v in (j.find("axis").get("xyz") if j.find("axis") is not None else "1 0 0").split()])
    lim = j.find("limit")
    if jt == "continuous" or lim is None:
        lo, hi = (-math.pi, math.pi) if jt != "prismatic" else (0.0, 0.0)
    else:
        lo, hi = float(lim.get("lower", 0)), float(lim.get("upper", 0))
    return {"type": "prismatic" if jt == "prismatic" else "revolute",
            "axis": Tj[:3, :3] @ (ax / np.linalg.norm(ax)), "pivot": Tj[:3, 3], "limits": (lo, hi)}


def _collect_parts(links, children, root_name, folder):
    """Meshes per part: ``({part: (meshes in the URDF world frame, joint info
    or None)}, {part: the first link that gave it a mesh})``."""
    groups, first_mesh_link = {}, {}

    def collect(link_name, T, part, frozen):
        for m in _link_meshes(links[link_name], folder):
            m = m.copy()
            m.apply_transform(T)
            groups.setdefault(part, ([], None))[0].append(m)
            first_mesh_link.setdefault(part, link_name)
        for j in children[link_name]:
            Tj = T @ _origin(j)
            child = j.find("child").get("link")
            if j.get("type") in ("revolute", "continuous", "prismatic") and not frozen:
                info = _joint_info(j, Tj)
                groups[child] = (groups.get(child, ([], None))[0], info)
                collect(child, Tj, child, True)
            else:
                collect(child, Tj, part, frozen)

    collect(root_name, np.eye(4), root_name, False)
    return groups, first_mesh_link


def _part_record(part, prim, info, root_name, first_mesh_link, origin, C, rms):
    label = lambda k: first_mesh_link.get(k, k) if k == root_name else k  # noqa: E731
    rec = {"name": label(part), "parent": None if part == root_name else label(root_name),
           "size": prim.size.tolist(), "eps": prim.eps.tolist(),
           "translation": (prim.translation - origin).tolist(), "rotation": prim.rotation.tolist()}
    if info is not None:
        lo, hi = info["limits"]
        unit = (lambda v: v) if info["type"] == "prismatic" else math.degrees
        rec["joint"] = {"type": info["type"], "axis": (C @ info["axis"]).tolist(),
                        "pivot": (C @ info["pivot"] - origin).tolist(),
                        "limits": [unit(lo), unit(hi)], "common": unit(0.5 * (lo + hi))}
    rec["fit_rms"] = rms
    return rec


def urdf_to_template(path, name=None, up=(0, 1, 0), front=(0, 0, 1), n_points=4000, rng=0) -> dict:
    """Convert a URDF (one mesh per link) into a sqfit object template dict.

    The root link (no parent joint) and links attached to it by fixed joints
    form the root part; each revolute, continuous or prismatic joint from the
    root gives a leaf part made of its child link and everything rigidly
    attached below it (deeper moving joints are frozen at zero, since sqfit
    objects are two-level trees).  Each part's meshes are merged and fitted
    with one superquadric.  ``up`` and ``front`` are the URDF's up and front
    directions; the template is rotated so they become +y and +z.  The most
    common state is taken as the middle of the joint's limits.
    """
    import trimesh

    path = Path(path)
    root_el, links, children, root_name = _read_urdf(path)
    C = _canonical_frame(up, front)
    groups, first_mesh_link = _collect_parts(links, children, root_name, path.parent)
    if not groups.get(root_name, ([], None))[0]:
        raise ValueError(f"{path}: the root link {root_name!r} and its fixed children have no mesh")
    fitted = {}  # in the canonical frame
    for part, (meshes, info) in groups.items():
        if not meshes:
            raise ValueError(f"{path}: moving link {part!r} has no mesh")
        mesh = trimesh.util.concatenate(meshes)
        mesh.vertices = mesh.vertices @ C.T
        fitted[part] = fit_mesh(mesh, n_points, rng)
    origin = fitted[root_name].primitive.translation.copy()
    order = [root_name] + [k for k in groups if k != root_name]
    parts = [_part_record(k, fitted[k].primitive, groups[k][1], root_name, first_mesh_link, origin, C, fitted[k].rms)
             for k in order]
    return {"name": name or root_el.get("name") or path.stem, "kind": "object", "format_version": 1,
            "units": "metres; revolute limits and common states in degrees, prismatic in metres",
            "up": [0, 1, 0], "front": [0, 0, 1], "scale_range": [0.8, 1.25],
            "interaction": None, "support_height": None, "parts": parts,
            "source": str(path.name)}
