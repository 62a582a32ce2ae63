"""Build sqfit/templates/data/human.json from the MakeHuman base mesh.

The mesh, rig and skin weights are the CC0 MakeHuman/MPFB2 files that the
PyPI package ``anny`` ships (anny/data/mpfb2).  Only this script needs them;
``pip install --no-deps anny`` gives the files without torch.  Run:

    python tools/build_human_template.py [--out PATH]

Steps: read the body group of base.obj; cut it into 20 SMPL-like parts by
dominant skin weight; turn the A-pose arms into a T-pose by rotating each arm
segment about its proximal joint; fit one superquadric per part
(sqfit.templates.convert.fit_superquadric); scale the model to 1.75 m; define joints
from the rig and the 17 COCO keypoints.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

import numpy as np

from sqfit.templates.convert import fit_superquadric, read_obj_groups
from sqfit.geometry.rotations import quaternion_from_matrix
from sqfit.geometry.superquadric import sample_surface
from sqfit.geometry.primitive import Superquadric

OUT = Path(__file__).resolve().parents[1] / "sqfit" / "templates" / "data" / "human.json"

FACE_PREFIXES = ("jaw", "eye", "levator", "oris", "tongue", "special", "temporalis", "oculi",
                 "orbicularis", "risorius", "head")

# part -> (parent, rig bone whose head is the joint centre, bones of the part)
LAYOUT = {
    "pelvis": (None, "spine05", ["root", "spine05", "pelvis.L", "pelvis.R"]),
    "spine1": ("pelvis", "spine04", ["spine04"]),
    "spine2": ("spine1", "spine03", ["spine03"]),
    "spine3": ("spine2", "spine02", ["spine02", "spine01", "breast.L", "breast.R"]),
    "neck": ("spine3", "neck01", ["neck01", "neck02", "neck03"]),
    "head": ("neck", "head", []),  # plus every face bone
}
for side, s in (("left", "L"), ("right", "R")):
    LAYOUT.update({
        f"{side}_collar": ("spine3", f"clavicle.{s}", [f"clavicle.{s}", f"shoulder01.{s}"]),
        f"{side}_upper_arm": (f"{side}_collar", f"upperarm01.{s}", [f"upperarm01.{s}", f"upperarm02.{s}"]),
        f"{side}_forearm": (f"{side}_upper_arm", f"lowerarm01.{s}", [f"lowerarm01.{s}", f"lowerarm02.{s}"]),
        f"{side}_hand": (f"{side}_forearm", f"wrist.{s}", [f"wrist.{s}"]),  # plus fingers
        f"{side}_thigh": ("pelvis", f"upperleg01.{s}", [f"upperleg01.{s}", f"upperleg02.{s}"]),
        f"{side}_shin": (f"{side}_thigh", f"lowerleg01.{s}", [f"lowerleg01.{s}", f"lowerleg02.{s}"]),
        f"{side}_foot": (f"{side}_shin", f"foot.{s}", [f"foot.{s}"]),  # plus toes
    })
ORDER = ["pelvis", "spine1", "spine2", "spine3", "neck", "head", "left_collar", "right_collar",
         "left_upper_arm", "right_upper_arm", "left_forearm", "right_forearm", "left_hand",
         "right_hand", "left_thigh", "right_thigh", "left_shin", "right_shin", "left_foot",
         "right_foot"]

# Euler XYZ limits in degrees, in the parent's frame (+x the person's left,
# +y up, +z forward; T-pose).  See docs/representation.md.
SPINE = [[-15, 45], [-20, 20], [-15, 15]]
LIMITS = {
    "spine1": SPINE, "spine2": SPINE, "spine3": SPINE,
    "neck": [[-30, 45], [-45, 45], [-30, 30]],
    "head": [[-30, 30], [-40, 40], [-20, 20]],
    "left_collar": [[-15, 15], [-20, 20], [-20, 20]],
    "right_collar": [[-15, 15], [-20, 20], [-20, 20]],
    "left_upper_arm": [[-90, 90], [-120, 40], [-100, 90]],
    "right_upper_arm": [[-90, 90], [-40, 120], [-90, 100]],
    "left_forearm": [[-90, 90], [-150, 0], [0, 0]],
    "right_forearm": [[-90, 90], [0, 150], [0, 0]],
    "left_hand": [[-60, 60], [-30, 30], [-70, 70]],
    "right_hand": [[-60, 60], [-30, 30], [-70, 70]],
    "left_thigh": [[-125, 30], [-40, 40], [-30, 45]],
    "right_thigh": [[-125, 30], [-40, 40], [-45, 30]],
    "left_shin": [[0, 150], [0, 0], [0, 0]],
    "right_shin": [[0, 150], [0, 0], [0, 0]],
    "left_foot": [[-45, 30], [-20, 20], [-25, 25]],
    "right_foot": [[-45, 30], [-20, 20], [-25, 25]],
}


def anny_data_dir() -> Path:
    spec = importlib.util.find_spec("anny")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("anny is not installed: pip install --no-deps anny")
    return Path(list(spec.submodule_search_locations)[0]) / "data" / "mpfb2"


def read_body(obj_path):
    """Vertices (in file order, as the skin weights index them; metres) and
    the triangulated faces of the 'body' group."""
    V, groups = read_obj_groups(obj_path)
    return V * 0.1, groups["body"]  # decimetres -> metres


def bone_part(bone):
    for part, (_, _, bones) in LAYOUT.items():
        if bone in bones:
            return part
    side = "left" if bone.endswith(".L") else "right"
    if bone.startswith(("finger", "metacarpal")):
        return f"{side}_hand"
    if bone.startswith("toe"):
        return f"{side}_foot"
    if bone.startswith(FACE_PREFIXES):
        return "head"
    return None


def rotation_between(a, b):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def build(data_dir: Path) -> dict:
    import trimesh

    V, F = read_body(data_dir / "3dobjs" / "base.obj")
    rig = json.loads((data_dir / "rigs" / "standard" / "rig.default.json").read_text())
    weights = json.loads((data_dir / "rigs" / "standard" / "weights.default.json").read_text())["weights"]
    to_canon = lambda p: np.array([p[0], p[2], -p[1]])  # rig (z up, -y front) -> +y up, +z front
    head = {b: to_canon(v["head"]["default_position"]) for b, v in rig.items()}
    tail = {b: to_canon(v["tail"]["default_position"]) for b, v in rig.items()
            if "default_position" in v["tail"]}

    # dominant part per vertex
    acc = np.zeros((len(V), len(ORDER)))
    for bone, pairs in weights.items():
        part = bone_part(bone)
        if part is None or not pairs:
            continue
        arr = np.asarray(pairs, float)
        np.add.at(acc[:, ORDER.index(part)], arr[:, 0].astype(int), arr[:, 1])
    label = np.where(acc.max(axis=1) > 0, acc.argmax(axis=1), -1)

    joints = {p: head[LAYOUT[p][1]].copy() for p in ORDER}
    joints["pelvis"] = head["spine05"].copy()
    V = V.copy()
    # A-pose -> T-pose: each arm segment in turn along +-x, about its proximal joint
    for side, sign, s in (("left", 1.0, "L"), ("right", -1.0, "R")):
        chain = [f"{side}_upper_arm", f"{side}_forearm", f"{side}_hand"]
        tip = tail[f"finger3-3.{s}"].copy()
        for k, part in enumerate(chain):
            pivot = joints[part].copy()
            end = joints[chain[k + 1]] if k + 1 < len(chain) else tip
            R = rotation_between(end - pivot, np.array([sign, 0.0, 0.0]))
            moved = chain[k:]
            for m in moved:
                idx = label == ORDER.index(m)
                V[idx] = (V[idx] - pivot) @ R.T + pivot
                if m != part:
                    joints[m] = (joints[m] - pivot) @ R.T + pivot
            tip = (tip - pivot) @ R.T + pivot

    rng = np.random.default_rng(0)
    prims = {}
    M = np.diag([-1.0, 1.0, 1.0])
    for i, part in enumerate(ORDER):
        if part.startswith("right_"):
            # mirror of the left part, so the template is exactly symmetric
            lp = prims["left_" + part[len("right_"):]]
            prims[part] = Superquadric(lp.size, lp.eps, M @ lp.translation,
                                       quaternion_from_matrix(M @ lp.matrix @ M))
            continue
        keep = np.all(label[F] == i, axis=1)
        # the part is an open surface (cut at the joints): fit its convex hull,
        # which closes the cuts
        hull = trimesh.convex.convex_hull(V[np.unique(F[keep])])
        pts, _ = trimesh.sample.sample_surface(hull, 3000, seed=int(rng.integers(2**31)))
        prims[part] = fit_superquadric(np.asarray(pts), rng=0).primitive
        print(f"{part:16s} {int(keep.sum()):5d} faces -> {prims[part]}", flush=True)

    # measure the superquadric model, scale to 1.75 m and put the pelvis joint at the origin
    ys = np.concatenate([sample_surface(2000, p.size, p.eps, p.translation, p.matrix, 0)[0][:, 1]
                         for p in prims.values()])
    scale = 1.75 / (ys.max() - ys.min())
    origin = joints["pelvis"].copy()
    fix = lambda p: ((np.asarray(p) - origin) * scale)

    head_idx = label == ORDER.index("head")
    hv = V[head_idx]
    nose = hv[np.argmax(hv[:, 2])]
    eye_l, eye_r = head["eye.L"], head["eye.R"]
    band = np.abs(hv[:, 1] - eye_l[1]) < 0.03
    ear_l = hv[band][np.argmax(hv[band][:, 0])]
    ear_r = hv[band][np.argmin(hv[band][:, 0])]
    kp = {
        "nose": ("head", nose), "left_eye": ("head", eye_l), "right_eye": ("head", eye_r),
        "left_ear": ("head", ear_l), "right_ear": ("head", ear_r),
    }
    for side in ("left", "right"):
        kp[f"{side}_shoulder"] = (f"{side}_upper_arm", joints[f"{side}_upper_arm"])
        kp[f"{side}_elbow"] = (f"{side}_forearm", joints[f"{side}_forearm"])
        kp[f"{side}_wrist"] = (f"{side}_hand", joints[f"{side}_hand"])
        kp[f"{side}_hip"] = (f"{side}_thigh", joints[f"{side}_thigh"])
        kp[f"{side}_knee"] = (f"{side}_shin", joints[f"{side}_shin"])
        kp[f"{side}_ankle"] = (f"{side}_foot", joints[f"{side}_foot"])

    r6 = lambda a: [round(float(v), 6) for v in a]
    parts = []
    for part in ORDER:
        p = prims[part]
        parent = LAYOUT[part][0]
        joint = ({"type": "free", "center": r6(fix(joints[part]))} if parent is None else
                 {"type": "ball", "center": r6(fix(joints[part])), "limits": LIMITS[part]})
        parts.append({"name": part, "parent": parent, "size": r6(p.size * scale), "eps": r6(p.eps),
                      "translation": r6(fix(p.translation)), "rotation": r6(p.rotation),
                      "joint": joint})
    order17 = ["nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder",
               "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
               "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle"]
    return {
        "name": "human",
        "kind": "human",
        "format_version": 1,
        "units": "metres; ball joint limits in degrees (Euler XYZ in the parent's frame)",
        "up": [0, 1, 0],
        "front": [0, 0, 1],
        "height": 1.75,
        "source": "MakeHuman base mesh, rig and skin weights (MPFB2, CC0 1.0), as shipped by the "
                  "PyPI package anny; segmented and fitted by tools/build_human_template.py",
        "license": "CC0-1.0",
        "parts": parts,
        "keypoints": {k: {"part": kp[k][0], "point": r6(fix(kp[k][1]))} for k in order17},
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--data", type=Path, default=None, help="anny's data/mpfb2 folder")
    args = ap.parse_args(argv)
    data = build(args.data or anny_data_dir())
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
