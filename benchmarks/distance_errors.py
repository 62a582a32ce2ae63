"""The fitted object's and person's distances from the camera against the
truth, in scenes where a hand touches the object and where none does.

    python benchmarks/distance_errors.py DATASET RESULTS [--by-category]

For each fitted scene of a ``sqfit batch`` folder on a ``sqfit synth``
dataset: ``log(fitted / true)`` of the distance of the object's root and of
the person's root from the camera centre.  Prints the median of its
absolute value (0.07 is about 7% off) for the object, the person and their
difference, over the scenes with and without contact (``gt["contact"]``);
with ``--by-category``, the object's and the person's per category, with
the object's median signed value (its bias: above 0 is too far).
"""

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np


def _root(model):
    prims = model["primitives"]
    first = prims[0] if isinstance(prims, list) else next(iter(prims.values()))
    return np.asarray(first["translation"], float)


def log_ratios(dataset, results):
    """``[(id, category, touched, log object ratio, log person ratio)]``."""
    rows = []
    for f in sorted(Path(results).glob("*.json")):
        fit = json.loads(f.read_text())
        gt_path = Path(dataset) / "samples" / f.stem / "gt.json"
        if not fit.get("success") or not fit.get("object") or not fit.get("human") or not gt_path.exists():
            continue
        gt = json.loads(gt_path.read_text())
        obj = np.linalg.norm(_root(fit["object"])) / np.linalg.norm(gt["object"]["translation"])
        person = np.linalg.norm(_root(fit["human"])) / np.linalg.norm(_root(gt["human"]))
        touched = bool(gt["contact"]["left"] or gt["contact"]["right"])
        rows.append((fit["id"], fit["category"], touched, float(np.log(obj)), float(np.log(person))))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    ap.add_argument("--by-category", action="store_true")
    args = ap.parse_args(argv)
    rows = log_ratios(args.dataset, args.results)
    print("| scenes | n | object: median abs log ratio | person | object less person |\n|---|---|---|---|---|")
    for name, keep in (("all", lambda r: True), ("a hand touches", lambda r: r[2]), ("no hand touches", lambda r: not r[2])):
        x = np.array([r[3:] for r in rows if keep(r)]).reshape(-1, 2)
        if len(x):
            print(f"| {name} | {len(x)} | {np.median(np.abs(x[:, 0])):.3f} | {np.median(np.abs(x[:, 1])):.3f} | "
                  f"{np.median(np.abs(x[:, 0] - x[:, 1])):.3f} |")
    if args.by_category:
        by = defaultdict(list)
        for r in rows:
            by[r[1]].append(r[3:])
        print("\n| category | n | object | object bias | person |\n|---|---|---|---|---|")
        for c, v in sorted(by.items()):
            v = np.array(v)
            print(f"| {c} | {len(v)} | {np.median(np.abs(v[:, 0])):.3f} | {np.median(v[:, 0]):+.3f} | "
                  f"{np.median(np.abs(v[:, 1])):.3f} |")


if __name__ == "__main__":
    main()
