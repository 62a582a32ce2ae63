"""Per scene: where the fitted person and object are against the truth, and pictures of both.

    python benchmarks/scene_errors.py DATASET RESULTS PATTERN [PATTERN ...] [--views DIR]

For each test scene of a ``sqfit synth`` dataset whose id matches a
PATTERN (shell style: ``car_*``, ``drawer_0001``) and that RESULTS (a
``sqfit batch`` folder) fitted: the scene's interaction, the true and the
kept posture, the angle between the fitted and the true root's up axis
(degrees), the person's and the object's true depth and fitted-minus-true
depth (m), and the object's offset from its true position (m).  Then the
median and range of the true person depths over those scenes.  ``--views
DIR`` also writes ``DIR/<id>.png`` per scene: the fit (top) and the truth
(bottom), each over the image, from the side and from above
(``sqfit.render.pictures.fit_views``), the side view about the fitted
person's up axis in both.
"""

import argparse
import fnmatch
import json
from pathlib import Path

import numpy as np

import sqfit
from sqfit.fit.result import FitResult
from sqfit.render.pictures import against_truth

from posture_errors import up_error_deg


def scene_row(s, r):
    """The printed figures of one fitted scene (``r``: its result dict)."""
    g, h = s.gt, r["human"]["parameters"]
    z_h, z_o = g["human"]["parameters"]["tz"], g["object"]["translation"][2]
    row = [s.id, g["scene"]["interaction"], g["scene"].get("posture", "standing"),
           r["stages"]["human"].get("posture", "standing"),
           f"{up_error_deg(h, g['human']['parameters']):.1f}", f"{z_h:.2f}", f"{h['tz'] - z_h:+.2f}"]
    if r.get("object"):
        t = np.subtract(r["object"]["translation"], g["object"]["translation"])
        row += [f"{z_o:.2f}", f"{t[2]:+.2f}", f"{np.linalg.norm(t):.2f}"]
    return row + [""] * (10 - len(row)), z_h


def views(s, r):
    """Fit above truth, three panels each (uint8 RGB)."""
    fit = FitResult.from_dict(r)
    truth = {"human": s.gt["human"]["primitives"], "object": s.gt["object"]["primitives"]}
    return against_truth(fit.overlay(image=s.image), s.image, s.camera, truth, up=fit.up, name=s.id)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    ap.add_argument("patterns", nargs="+")
    ap.add_argument("--views", default=None, help="folder for the fit-against-truth pictures")
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    ids = [i for i in ds.ids if any(fnmatch.fnmatch(i, p) for p in args.patterns)]
    print("| scene | interaction | posture (truth) | posture kept | up axis error (deg) | person depth (m) "
          "| fitted - true | object depth (m) | fitted - true | object offset (m) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    depths = []
    for sid in ids:
        f = Path(args.results) / f"{sid}.json"
        r = json.loads(f.read_text()) if f.exists() else None
        if not r or not r.get("success") or not r.get("human"):
            continue
        s = ds.sample(sid)
        row, z = scene_row(s, r)
        depths.append(z)
        print("| " + " | ".join(row) + " |")
        if args.views:
            import cv2

            Path(args.views).mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(Path(args.views) / f"{sid}.png"), views(s, r)[:, :, ::-1])
    if depths:
        print(f"\n{len(depths)} scenes: true person depth median {np.median(depths):.1f} m, "
              f"range {min(depths):.1f} to {max(depths):.1f} m")


if __name__ == "__main__":
    main()
