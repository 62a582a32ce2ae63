"""Whether 2D cues beyond the wrist's gap tell a touching hand, seed against seed.

    python benchmarks/contact_features.py DATASET DATASET [DATASET ...]

For every test scene with per-hand contact in its ground truth and each
detected wrist: the cues an image gives of that hand (:data:`FEATURES`: the
wrist's gap to the object mask over the person's height, as the fit's
decision uses it; the wrist's confidence; the elbow's gap; the other
wrist's gap; whether the wrist's pixel is on the human or on the object
mask; the shares of object and human pixels in a window about the wrist of
0.08 times the person's height; the log of that height).  Each dataset in
turn is held out: a logistic model on every cue (ridge penalty 1) is fitted
to the others' hands and scored on its hands, beside the fit's rule (gap at
or under ``contact_gap``) on the same hands.  Wrists not detected are left
out of both.
"""

import argparse

import numpy as np
from scipy.optimize import minimize

import sqfit
from sqfit.cli.batch import sample_inputs
from sqfit.fit.api import Observations
from sqfit.fit.contact import HANDS, person_height_px, wrist_gaps
from sqfit.fit.options import FitOptions
from sqfit.observe.maps import outside_distance
from sqfit.templates.human import COCO17

FEATURES = ("gap", "confidence", "gap x confidence", "elbow gap", "other wrist's gap", "on human mask",
            "on object mask", "object share near", "human share near", "log height / 100 px")
CAP = 0.5  # gaps are capped at this share of the person's height


def _pixel(mask_shape, point):
    return (int(np.clip(round(point[1]), 0, mask_shape[0] - 1)), int(np.clip(round(point[0]), 0, mask_shape[1] - 1)))


def hand_rows(obs):
    """``[(side, features)]`` of each detected wrist of ``obs``."""
    kp, om = obs.keypoints, obs.masks["object"]
    hm = obs.masks.get("human", np.zeros_like(om))
    height = max(person_height_px(obs), 1.0)
    dist, gaps = outside_distance(om), wrist_gaps(obs)
    rows = []
    for side in HANDS:
        w, e = kp[COCO17.index(f"{side}_wrist")], kp[COCO17.index(f"{side}_elbow")]
        if gaps[side] is None:
            continue
        other = gaps["right" if side == "left" else "left"]
        elbow = dist[_pixel(om.shape, e)] / height if e[2] > 0 else CAP
        v, u = _pixel(om.shape, w)
        r = max(2, int(0.08 * height))
        window = (slice(max(0, v - r), v + r + 1), slice(max(0, u - r), u + r + 1))
        g = min(gaps[side], CAP)
        rows.append((side, [g, w[2], g * w[2], min(elbow, CAP), CAP if other is None else min(other, CAP),
                            float(hm[v, u]), float(om[v, u]), om[window].mean(), hm[window].mean(),
                            np.log(height / 100.0)]))
    return rows


def dataset_rows(path):
    """``(X, y)``: the features and the truth of every detected wrist of a dataset's test scenes."""
    ds = sqfit.datasets.load(path, "test")
    X, y = [], []
    for i in range(len(ds)):
        s = ds[i]
        if not s.gt.get("contact"):
            continue
        masks, kp, _ = sample_inputs(s, "full")
        if kp is None or "object" not in masks or not masks["object"].any():
            continue
        for side, x in hand_rows(Observations(s.image, masks, None, kp, s.camera)):
            X.append(x)
            y.append(float(s.gt["contact"][side]))
    return np.array(X, float), np.array(y)


def logistic(X, y, ridge=1.0):
    """Weights (intercept first) of a ridge-penalised logistic model."""
    A = np.column_stack([np.ones(len(X)), X])

    def loss(w):
        z = A @ w
        return np.sum(np.logaddexp(0.0, z) - y * z) + ridge * np.sum(w[1:] ** 2)

    return minimize(loss, np.zeros(A.shape[1]), method="L-BFGS-B").x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="+")
    args = ap.parse_args(argv)
    if len(args.datasets) < 2:
        ap.error("give at least two datasets: each is scored by a model fitted to the others")
    data = {p: dataset_rows(p) for p in args.datasets}
    gap = FitOptions().contact_gap
    print("| held out | hands | touching | gap alone | logistic on every cue |\n|---|---|---|---|---|")
    for held, (X, y) in data.items():
        Xs = np.vstack([d[0] for p, d in data.items() if p != held])
        ys = np.concatenate([d[1] for p, d in data.items() if p != held])
        w = logistic(Xs, ys)
        said = np.column_stack([np.ones(len(X)), X]) @ w > 0
        print(f"| {held} | {len(y)} | {int(y.sum())} | {np.mean((X[:, 0] <= gap) == y):.3f} | "
              f"{np.mean(said == y):.3f} |")
    w = logistic(np.vstack([d[0] for d in data.values()]), np.concatenate([d[1] for d in data.values()]))
    print("\nweights on every dataset: intercept %.2f, " % w[0]
          + ", ".join(f"{n} {v:.2f}" for n, v in zip(FEATURES, w[1:])))


if __name__ == "__main__":
    main()
