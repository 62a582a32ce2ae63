"""The posterior's flip probability by band, its modes against the point fit, and its R-hat.

    python benchmarks/posterior_flips.py DATASET RESULTS

For the fits of a ``sqfit batch --posterior`` folder on a ``sqfit synth``
dataset, scored by ``sqfit.posterior.calibration.score`` (flipped: the
fit's front more than 90 degrees from the truth's): how many fits have a
flip probability below 0.1, from 0.1 to 0.5 and above 0.5, and how many of
each are flipped; the flipped fits with their probability; in how many the
heaviest mode faces the other way from the point fit, and how many of those
fits are flipped; the median of each posterior's largest R-hat (over its
modes and parameters) and how many have every R-hat below 1.1.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from sqfit.evaluation.report import read_results
from sqfit.posterior.calibration import score


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    args = ap.parse_args(argv)
    rows = []
    for rec in read_results(args.results):
        r = rec["data"]
        post = r.get("posterior") if rec["ok"] else None
        if not post or not r.get("success"):
            continue
        gt = json.loads((Path(args.dataset) / "samples" / r["id"] / "gt.json").read_text())
        heavy = max(post["modes"], key=lambda m: m["weight"])
        rhat = max(v for m in post["modes"] for v in m["rhat"].values())
        rows.append((r["id"], score(post, gt), bool(heavy["flipped"]), rhat))
    p = np.array([s["flip_probability"] for _, s, _, _ in rows])
    y = np.array([s["flipped"] for _, s, _, _ in rows])
    print(f"{len(rows)} posteriors, {y.sum()} fits flipped")
    for name, band in (("below 0.1", p < 0.1), ("0.1 to 0.5", (p >= 0.1) & (p <= 0.5)), ("above 0.5", p > 0.5)):
        print(f"flip probability {name}: {band.sum()} fits, {y[band].sum()} flipped")
    print("flipped fits: " + ", ".join(f"{i} {s['flip_probability']:.2f}" for i, s, _, _ in rows if s["flipped"]))
    away = np.array([h for _, _, h, _ in rows])
    print(f"heaviest mode facing away from the fit: {away.sum()}, of which the fit is flipped: {(away & y).sum()}")
    rh = np.array([r for _, _, _, r in rows])
    print(f"largest R-hat per posterior: median {np.median(rh):.2f}; all below 1.1 in {(rh < 1.1).sum()}")


if __name__ == "__main__":
    main()
