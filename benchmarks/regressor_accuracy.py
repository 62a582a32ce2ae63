"""The regressor alone on a dataset's test split: rotation error and flips.

    python benchmarks/regressor_accuracy.py DATASET [--model MODEL]

Calls ``sqfit.regress`` on every test scene with an object mask (the shipped
model unless ``--model``) and scores its rotation (the refined yaw at the
predicted elevation, along the mask's ray) against gt.json: the median and
mean rotation error, the flip rate (more than 90 degrees off), the median
elevation and log-size errors, then the median error and flip rate per
category and per interaction (the generator's ``scene.interaction``: a
person apart from the object, reaching for it, holding it, ...).
"""

import argparse
import collections
import math

import numpy as np

import sqfit
from sqfit.geometry.rotations import matrix_from_axis_angle, rotation_angle_between
from sqfit.regressor import load_model, regress
from sqfit.regressor.targets import sample_targets


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--model", default=None)
    args = ap.parse_args(argv)
    model = load_model(args.model)
    ds = sqfit.datasets.load(args.dataset, "test")
    errs, elev, size = [], [], []
    per_cat, per_kind = collections.defaultdict(list), collections.defaultdict(list)
    for k in range(len(ds)):
        s = ds[k]
        masks = {name: m for name, m in s.masks.items() if m.any()}
        if "object" not in masks:
            continue
        r = regress(s.image, masks, s.category, s.keypoints, s.camera, model=model)
        p = s.gt["object"]["parameters"]
        R = matrix_from_axis_angle(np.array([p["rot_x"], p["rot_y"], p["rot_z"]]))
        e = math.degrees(rotation_angle_between(r.rotation, R))
        errs.append(e)
        per_cat[s.category].append(e)
        per_kind[(s.gt.get("scene") or {}).get("interaction", "unknown")].append(e)
        _, cont, _ = sample_targets(s)
        elev.append(abs(math.degrees(r.elevation - cont[0])))
        size.append(float(np.abs(r.log_scale - cont[1:4]).mean()))
    errs = np.array(errs)
    print(f"{len(errs)} scenes: rotation error median {np.median(errs):.1f} deg, mean {errs.mean():.1f}; "
          f"flips {np.mean(errs > 90):.1%}; elevation error median {np.median(elev):.1f} deg; "
          f"log-size error median {np.median(size):.3f}")
    for name, groups in (("category", per_cat), ("interaction", per_kind)):
        print(f"\n| {name} | scenes | median rotation error (deg) | flips |\n|---|---|---|---|")
        for c, v in sorted(groups.items()):
            v = np.array(v)
            print(f"| {c} | {len(v)} | {np.median(v):.1f} | {np.mean(v > 90):.0%} |")


if __name__ == "__main__":
    main()
