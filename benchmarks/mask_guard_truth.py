"""How often the ground truth itself fails the fit's mask guard.

    python benchmarks/mask_guard_truth.py DATASET [DATASET ...] [--margins 0,2,3,5] [--tolerances 0,1,2,3]

For every test scene with a person and an object mask of at least
``FitOptions.object_iou_min_pixels``, renders the ground-truth object and
scores it as the mask guard scores a fit (``sqfit.fit.pipeline.object_mask_iou``:
the object alone, its silhouette forgiven on the observed human mask grown by
the margin, in pixels at 256 px, its boundary forgiven within the tolerance),
and prints per margin and tolerance the median and how many fall below
``object_iou_min``, with the categories of those.
"""

import argparse
from collections import Counter

import numpy as np

import sqfit
from sqfit.fit.options import FitOptions
from sqfit.fit.pipeline import object_mask_iou
from sqfit.fit.api import check_inputs


class TruthModel:
    """The ground-truth object's primitives (the scene's own jittered
    template), with the ``records()`` the guard renders."""

    def __init__(self, sample):
        self._records = sample.gt["object"]["primitives"]

    def records(self):
        return self._records


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="+")
    ap.add_argument("--margins", default="0,2,3,5")
    ap.add_argument("--tolerances", default="0")
    args = ap.parse_args(argv)
    opts = FitOptions()
    settings = [(float(m), float(t)) for m in args.margins.split(",") for t in args.tolerances.split(",")]
    scores = {st: [] for st in settings}
    below = {st: Counter() for st in settings}
    for path in args.datasets:
        ds = sqfit.datasets.load(path, "test")
        for k in range(len(ds)):
            s = ds[k]
            masks = {name: m for name, m in s.masks.items() if m.any()}
            if "human" not in masks or masks.get("object", np.zeros(1)).sum() < opts.object_iou_min_pixels:
                continue
            obs = check_inputs(s.image, masks, s.category, s.keypoints, s.camera)
            model = TruthModel(s)
            for m, t in settings:
                iou = object_mask_iou(model, obs, m * obs.scale, t * obs.scale)
                scores[m, t].append(iou)
                below[m, t][s.category] += iou < opts.object_iou_min
    print("| margin (px at 256) | tolerance (px at 256) | scenes | median IoU | below object_iou_min | of them |\n"
          "|---|---|---|---|---|---|")
    for (m, t), v in scores.items():
        v = np.array(v)
        cats = ", ".join(f"{c} {n}" for c, n in below[m, t].most_common() if n)
        print(f"| {m:g} | {t:g} | {len(v)} | {np.median(v):.3f} | {int(np.sum(v < opts.object_iou_min))} | {cats} |")


if __name__ == "__main__":
    main()
