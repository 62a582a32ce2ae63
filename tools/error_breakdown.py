"""Where a batch's object and human errors lie: depth against across.

    python tools/error_breakdown.py RESULTS [--dataset DATASET]

For every fitted sample of a ``sqfit batch`` results folder, against its
gt.json: the root translation errors of the object and the human in depth
(camera z) and across (x, y), the object's depth error relative to the
person's, and the angles between the fitted and true up axes (the root's
y axis) of the human and the object, and between the two fitted up axes.
Prints the medians (cm and degrees; distances scaled to a 1.75 m person as
the metrics are).
"""

import argparse
import json
from pathlib import Path

import numpy as np

from sqfit.geometry.rotations import matrix_from_axis_angle
from sqfit.evaluation.metrics import height_scale


def _up(params):
    return matrix_from_axis_angle([params[f"rot_{a}"] for a in "xyz"]) @ np.array([0.0, 1.0, 0.0])


def _angle(u, v):
    return float(np.degrees(np.arccos(np.clip(u @ v, -1.0, 1.0))))


def breakdown(results, dataset):
    rows = []
    for f in sorted(Path(results).glob("*.json")):
        if f.name == "batch.json" or f.name.endswith(".error.json"):
            continue
        r = json.loads(f.read_text())
        if not r.get("success") or not r.get("object") or not r.get("human"):
            continue
        g = json.loads((Path(dataset) / "samples" / f.stem / "gt.json").read_text())
        s = 100.0 * height_scale(g)
        to, tgo = np.array(r["object"]["translation"]), np.array(g["object"]["translation"])
        th = np.array([r["human"]["parameters"][f"t{a}"] for a in "xyz"])
        tgh = np.array([g["human"]["parameters"][f"t{a}"] for a in "xyz"])
        uh, uo = _up(r["human"]["parameters"]), _up(r["object"]["parameters"])
        ug = _up(g["object"]["parameters"])
        rows.append({
            "object depth": s * abs(to[2] - tgo[2]), "object across": s * np.linalg.norm((to - tgo)[:2]),
            "human depth": s * abs(th[2] - tgh[2]), "human across": s * np.linalg.norm((th - tgh)[:2]),
            "object depth relative to the human's": s * abs((to - th)[2] - (tgo - tgh)[2]),
            "human up axis (deg)": _angle(uh, ug), "object up axis (deg)": _angle(uo, ug),
            "human vs object up axes (deg)": _angle(uh, uo)})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--dataset", help="default: the dataset the batch fitted (batch.json)")
    args = ap.parse_args(argv)
    dataset = args.dataset or json.loads((Path(args.results) / "batch.json").read_text())["dataset"]
    rows = breakdown(args.results, dataset)
    print(f"{len(rows)} fitted samples of {args.results}: medians")
    for k in rows[0]:
        print(f"  {k:40s} {np.median([r[k] for r in rows]):7.1f}")


if __name__ == "__main__":
    main()
