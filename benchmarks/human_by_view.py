"""The person's error by how far the person stands and how steeply the camera looks.

    python benchmarks/human_by_view.py DATASET RESULTS [--far-m M]

For the test scenes of a ``sqfit synth`` dataset that a ``sqfit batch``
folder fitted: the human Chamfer mean and median (cm, as ``sqfit eval``'s
column), as fitted and scaled about the camera's centre to the true
distance (which leaves its image as it is: what is left is the pose's),
of the people nearer than ``--far-m`` (5) metres to the camera and
of those as far or farther, overall and by the view's elevation: 90
degrees less the angle between the line of sight to the true pelvis and the
true person's up axis (0: seen level, 90: from straight above or below).
Also the categories of the far people.
"""

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

import sqfit
from sqfit.evaluation.metrics import chamfer_cm, height_scale, transform_records
from sqfit.fit.context import root_matrix

from object_distance import centre

ELEVATION_BINS = (0, 15, 30, 45, 60, 90.01)


def scene_row(gt, fit):
    """``(human CD cm, true depth m, view elevation deg, human CD cm at the
    true distance)`` of one scene."""
    p = gt["human"]["parameters"]
    ray = np.array([p["tx"], p["ty"], p["tz"]])
    up = np.asarray(root_matrix(p))[:, 1]
    elevation = 90.0 - np.degrees(np.arccos(abs(up @ ray) / np.linalg.norm(ray)))
    fh, gh = fit["human"]["primitives"], gt["human"]["primitives"]
    k = np.linalg.norm(centre(gh)) / np.linalg.norm(centre(fh))
    moved = transform_records(fh, k, np.eye(3), np.zeros(3))  # about the camera's centre
    cd = [chamfer_cm(rec, gh, height_scale(gt)) for rec in (fh, moved)]
    return cd[0], p["tz"], elevation, cd[1]


def _line(name, x):
    if not len(x):
        return f"| {name} | 0 | | | | |"
    cd, moved = x[:, 0], x[:, 3]
    return (f"| {name} | {len(x)} | {cd.mean():.1f} | {np.median(cd):.1f} | {moved.mean():.1f} | "
            f"{np.median(moved):.1f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    ap.add_argument("--far-m", type=float, default=5.0, help="the far people's least depth (m)")
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    rows, far_categories = [], Counter()
    for sid in ds.ids:
        f = Path(args.results) / f"{sid}.json"
        fit = json.loads(f.read_text()) if f.exists() else {}
        if not fit.get("success") or not (fit.get("human") or {}).get("primitives"):
            continue
        s = ds.sample(sid)
        rows.append(scene_row(s.gt, fit))
        far_categories[s.category] += rows[-1][1] >= args.far_m
    x = np.array(rows)
    far = x[:, 1] >= args.far_m
    print(f"{len(x)} fitted scenes; far people ({args.far_m:g} m or more) by category: "
          + ", ".join(f"{c} {n}" for c, n in far_categories.most_common() if n))
    print("\n| people | n | human CD mean | median | at the true distance: mean | median |\n|---|---|---|---|---|---|")
    print(_line("all", x))
    for label, m in ((f"nearer than {args.far_m:g} m", ~far), (f"{args.far_m:g} m or more", far)):
        print(_line(label, x[m]))
        for lo, hi in zip(ELEVATION_BINS[:-1], ELEVATION_BINS[1:]):
            b = m & (x[:, 2] >= lo) & (x[:, 2] < hi)
            print(_line(f"... seen {lo:g} to {min(hi, 90):.0f} degrees from above or below", x[b]))


if __name__ == "__main__":
    main()
