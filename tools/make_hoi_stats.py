"""Expected HOI directions per category from synthetic training scenes.

    python tools/make_hoi_stats.py [--per-category 12] [--seed 1234]

For every category, scenes are generated at the training seed (never the
evaluation seed); for each COCO keypoint i and object part j the vector from
the keypoint to the part's centre is expressed in the object's frame; its mean
direction (normalised) and mean length are stored in
sqfit/fit/data/hoi_stats.json.  The proximity gate: a category whose median
distance from the nearer wrist to the object's surface is over CONTACT_M is a non-contact one (a person
watching a laptop) and gets no HOI term; in the others, the pairs whose mean
length is below GATE_M are used.  ``front_in_human`` is the mean of the
object's front direction seen in the human's frame (its length says how
consistent it is); the object search uses it against the front/back flip.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from sqfit import Superquadric, categories
from sqfit.datasets.synth import make_scene
from sqfit.geometry.rotations import matrix_from_axis_angle, matrix_from_quaternion

OUT = Path(__file__).resolve().parents[1] / "sqfit" / "fit" / "data" / "hoi_stats.json"
GATE_M = 1.2  # pairs closer than this on average are used
CONTACT_M = 0.25  # a category is in contact when a wrist is this close to some part's surface


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-category", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1234)
    ap.add_argument("--size", type=int, default=96)
    args = ap.parse_args(argv)
    out = {"_source": f"tools/make_hoi_stats.py --per-category {args.per_category} --seed {args.seed}"}
    for cat in categories():
        dirs, dists, touch, fronts = [], [], [], []
        for i in range(args.per_category):
            gt = make_scene(cat, i, args.seed, args.size).gt
            R = matrix_from_quaternion(gt["object"]["rotation"])
            kp = np.asarray(gt["human"]["keypoints_3d"])
            cen = np.asarray([r["translation"] for r in gt["object"]["primitives"]])
            v = cen[None, :, :] - kp[:, None, :]  # (17, parts, 3), camera frame
            v = v @ R  # object frame: R^T v for each vector
            d = np.linalg.norm(v, axis=-1)
            Rh = matrix_from_axis_angle([gt["human"]["parameters"][f"rot_{a}"] for a in "xyz"])
            fronts.append(Rh.T @ R @ np.array([0.0, 0.0, 1.0]))  # object front in the human's frame
            surf = np.vstack([Superquadric.from_record(r).sample(400, 0)[0] for r in gt["object"]["primitives"]])
            touch.append(min(np.linalg.norm(surf - kp[k], axis=1).min() for k in (9, 10)))
            dirs.append(v / d[..., None])
            dists.append(d)
        m = np.mean(dirs, axis=0)
        m /= np.linalg.norm(m, axis=-1, keepdims=True)
        md = np.mean(dists, axis=0)
        wrists = float(np.median(touch))
        contact = bool(wrists < CONTACT_M)
        out[cat] = {"direction": np.round(m, 4).tolist(), "distance": np.round(md, 3).tolist(),
                    "gate_m": GATE_M if contact else 0.0, "contact": contact,
                    "wrist_to_surface_m": round(wrists, 3),
                    "front_in_human": np.round(np.mean(fronts, axis=0), 4).tolist()}
        print(cat, "contact" if contact else "no contact", f"{wrists:.2f} m,", "gated pairs:",
              int((md < out[cat]["gate_m"]).sum()))
    OUT.write_text(json.dumps(out) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
