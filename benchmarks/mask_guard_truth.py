"""How often the ground truth itself fails the fit's mask guard.

    python benchmarks/mask_guard_truth.py DATASET [--margins 0,2,3,5]

For every test scene with a person and an object mask of at least
``FitOptions.object_iou_min_pixels``, renders the ground-truth object and
scores it as the mask guard scores a fit (``sqfit.fit.pipeline.object_mask_iou``:
the object alone, its silhouette forgiven on the observed human mask grown by
the margin, in pixels at 256 px), and prints per margin the median and how
many fall below ``object_iou_min``.
"""

import argparse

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
    ap.add_argument("dataset")
    ap.add_argument("--margins", default="0,2,3,5")
    args = ap.parse_args(argv)
    opts = FitOptions()
    margins = [float(m) for m in args.margins.split(",")]
    ds = sqfit.datasets.load(args.dataset, "test")
    scores = {m: [] for m in margins}
    for k in range(len(ds)):
        s = ds[k]
        masks = {name: m for name, m in s.masks.items() if m.any()}
        if "human" not in masks or masks.get("object", np.zeros(1)).sum() < opts.object_iou_min_pixels:
            continue
        obs = check_inputs(s.image, masks, s.category, s.keypoints, s.camera)
        model = TruthModel(s)
        for m in margins:
            scores[m].append(object_mask_iou(model, obs, m * obs.scale))
    print("| margin (px at 256) | scenes | median IoU | below object_iou_min |\n|---|---|---|---|")
    for m, v in scores.items():
        v = np.array(v)
        print(f"| {m:g} | {len(v)} | {np.median(v):.3f} | {int(np.sum(v < opts.object_iou_min))} |")


if __name__ == "__main__":
    main()
