"""Flips and hands by whether the person touches the object, and the
accepted fits whose object covers its mask poorly.

    python benchmarks/no_contact_scores.py DATASET RESULTS

From ``sqfit eval``'s rows (cached in RESULTS): the flip rate of the scenes
where the person touches the object (``gt["contact"]``, either hand) and of
the others; how many of the others whose true hands are more than 10 cm
from the object keep both fitted hands that far from it (``hands_clear``);
and the fits accepted with a plain object
mask IoU below 0.5 on a mask of at least ``object_iou_min_pixels`` pixels
(the fit's own guard forgives a boundary ``object_iou_tolerance_px`` off).
"""

import argparse
import json
from pathlib import Path

import cv2

from sqfit.evaluation.report import evaluate
from sqfit.fit.options import FitOptions


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    args = ap.parse_args(argv)
    (rows,) = evaluate([args.results], args.dataset).values()
    flips = {True: [0, 0], False: [0, 0]}
    clear, poor = [0, 0], []
    for row in rows:
        if not row["success"]:
            continue
        d = Path(args.dataset) / "samples" / row["id"]
        touch = any(json.loads((d / "gt.json").read_text())["contact"][h] for h in ("left", "right"))
        if row.get("flip") is not None:
            flips[touch][0] += bool(row["flip"])
            flips[touch][1] += 1
        if row.get("hands_clear") is not None:
            clear[0] += bool(row["hands_clear"])
            clear[1] += 1
        iou, mask = row.get("object_mask_iou"), cv2.imread(str(d / "object_mask.png"), cv2.IMREAD_GRAYSCALE)
        if iou is not None and iou < 0.5 and (mask > 0).sum() >= FitOptions().object_iou_min_pixels:
            poor.append((iou, row["id"]))
    for touch, (k, n) in flips.items():
        print(f"flips {'with' if touch else 'without'} contact: {k} of {n} ({k / max(n, 1):.0%})")
    print(f"no contact, true hands clear, fitted hands clear: {clear[0]} of {clear[1]} scenes "
          f"({clear[0] / max(clear[1], 1):.0%})")
    print(f"accepted with plain object mask IoU < 0.5: {len(poor)}")
    for iou, sid in sorted(poor):
        print(f"  {sid:24s} {iou:.3f}")


if __name__ == "__main__":
    main()
