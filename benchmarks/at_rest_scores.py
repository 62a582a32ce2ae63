"""Object accuracy for hand-held objects at rest against held ones.

    python benchmarks/at_rest_scores.py DATASET RESULTS [RESULTS ...]

For each results folder of ``sqfit batch`` on a dataset of ``sqfit synth``,
the scenes of the hand-held categories (templates without a
``support_height``) split by whether the object lies at rest apart from
its person (``gt["scene"]["interaction"] == "apart"``) or is held: the
number fitted, the object Chamfer's mean and median and the rotation
error's median (``sqfit eval``'s metrics).  With two folders or more, each
later one is paired with the first over the scenes at rest that both
fitted: how many got better and worse by more than 2 cm of object Chamfer,
and the mean change.  ``--categories a,b`` keeps only those categories.
"""

import argparse
import json
from pathlib import Path

import numpy as np

import sqfit
from sqfit.evaluation.report import evaluate


def _at_rest(dataset, sample_id):
    """True, False or None (not a hand-held category) for one scene."""
    gt = json.loads((Path(dataset) / "samples" / sample_id / "gt.json").read_text())
    if sqfit.load_template(gt["category"]).data.get("support_height") is not None:
        return None
    return gt["scene"]["interaction"] == "apart"


def _line(label, rows):
    cd = np.array([r["object_chamfer_cm"] for r in rows], float)
    rot = np.array([r["rotation_error_deg"] for r in rows], float)
    if not len(cd):
        return f"| {label} | 0 | | | |"
    return f"| {label} | {len(cd)} | {cd.mean():.1f} | {np.median(cd):.1f} | {np.median(rot):.0f} |"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results", nargs="+")
    ap.add_argument("--categories", default=None, help="comma-separated categories to keep (default: all)")
    args = ap.parse_args(argv)
    keep = None if args.categories is None else set(args.categories.split(","))
    scored = evaluate(args.results, args.dataset)
    kinds = {}
    print("| results | scenes | object CD mean (cm) | median | rotation median (deg) |")
    print("|---|---|---|---|---|")
    fitted = {}
    for label, rows in scored.items():
        ok = [r for r in rows if r["success"] and r.get("object_chamfer_cm") is not None
              and (keep is None or r["category"] in keep)]
        for r in ok:
            kinds.setdefault(r["id"], _at_rest(args.dataset, r["id"]))
        fitted[label] = {r["id"]: r for r in ok if kinds[r["id"]]}
        print(_line(f"{label}: at rest", list(fitted[label].values())))
        print(_line(f"{label}: held", [r for r in ok if kinds[r["id"]] is False]))
    labels = list(fitted)
    for label in labels[1:]:
        common = sorted(set(fitted[labels[0]]) & set(fitted[label]))
        d = np.array([fitted[label][i]["object_chamfer_cm"] - fitted[labels[0]][i]["object_chamfer_cm"]
                      for i in common])
        if len(d):
            print(f"\n{label} against {labels[0]}, {len(d)} scenes at rest: {int((d < -2).sum())} better, "
                  f"{int((d > 2).sum())} worse by more than 2 cm; mean change {d.mean():+.1f} cm")


if __name__ == "__main__":
    main()
