"""Two fits of one dataset compared by how tall the person stands in the image.

    python benchmarks/by_person_height.py DATASET A B [--split-px PX]

For the test scenes of a ``sqfit synth`` dataset that both ``sqfit batch``
folders A and B fitted: the human and object Chamfer means and medians of
each, and the share of people whose root's up axis is 30 degrees or more
off the truth.  Then, by the person's upright height in the image at A's
fitted depth (:func:`sqfit.fit.scene.person_height_px`'s ``f * 1.75 / z``,
pixels at 256 px), the change from A to B of the Chamfers summed over the
scenes; and for the people under ``--split-px`` (100), each fit's median
up-axis error (degrees) and mean ``|log|`` of the fitted over the true
person depth.  It measures what a stage run only for small people (the
upright stages, ``upright_max_person_px``) changes.
"""

import argparse
import json
from pathlib import Path

import numpy as np

import sqfit
from sqfit.evaluation.metrics import chamfer_cm, height_scale
from sqfit.geometry.constants import HUMAN_HEIGHT

from posture_errors import up_error_deg

BINS = (0, 80, 100, 130, 200, np.inf)


def scene_row(g, a, b):
    """``(height px, hCD A, hCD B, oCD A, oCD B, up A, up B, |log depth| A, |log depth| B)``."""
    K, size = a["camera"]["K"], a["camera"].get("width", 256)
    px = 0.5 * (K[0][0] + K[1][1]) * HUMAN_HEIGHT / a["human"]["parameters"]["tz"] / (size / 256)
    sc, z = height_scale(g), g["human"]["parameters"]["tz"]
    cd = [chamfer_cm(r[k]["primitives"], g[k]["primitives"], sc) for k in ("human", "object") for r in (a, b)]
    up = [up_error_deg(r["human"]["parameters"], g["human"]["parameters"]) for r in (a, b)]
    depth = [abs(np.log(r["human"]["parameters"]["tz"] / z)) for r in (a, b)]
    return [px, *cd, *up, *depth]


def load_pairs(ds, a, b):
    rows = []
    for sid in ds.ids:
        fa, fb = Path(a) / f"{sid}.json", Path(b) / f"{sid}.json"
        if not (fa.exists() and fb.exists()):
            continue
        ra, rb = json.loads(fa.read_text()), json.loads(fb.read_text())
        if all(r.get("success") and (r.get("object") or {}).get("primitives") for r in (ra, rb)):
            rows.append(scene_row(ds.sample(sid).gt, ra, rb))
    return np.array(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--split-px", type=float, default=100.0, help="the small people's height limit (px at 256 px)")
    args = ap.parse_args(argv)
    x = load_pairs(sqfit.datasets.load(args.dataset, "test"), args.a, args.b)
    print(f"{len(x)} scenes fitted by both")
    for name, j in (("human CD", 1), ("object CD", 3)):
        print(f"{name} mean / median: A {x[:, j].mean():.2f} / {np.median(x[:, j]):.2f}, "
              f"B {x[:, j + 1].mean():.2f} / {np.median(x[:, j + 1]):.2f}")
    print(f"people 30 degrees or more off: A {(x[:, 5] >= 30).mean():.1%}, B {(x[:, 6] >= 30).mean():.1%}")
    print("\n| person's height (px) | scenes | human CD, sum of B - A | object CD, sum of B - A |\n|---|---|---|---|")
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        m = (x[:, 0] >= lo) & (x[:, 0] < hi)
        print(f"| {lo:g}-{hi:g} | {m.sum()} | {(x[m, 2] - x[m, 1]).sum():+.0f} | {(x[m, 4] - x[m, 3]).sum():+.0f} |")
    m = x[:, 0] < args.split_px
    print(f"\n{m.sum()} people under {args.split_px:g} px: up-axis error median A {np.median(x[m, 5]):.1f}, "
          f"B {np.median(x[m, 6]):.1f} degrees; |log depth| mean A {x[m, 7].mean():.3f}, B {x[m, 8].mean():.3f}")


if __name__ == "__main__":
    main()
