"""How much of the person's depth error the keypoint detections' noise makes.

    python benchmarks/keypoint_noise_depth.py DATASET [DATASET ...] [--min-depth M] [--noise-px S ...]
        [--only NAME ...] [--option NAME=VALUE ...]

For every scene of ``sqfit synth`` datasets whose person stands at least
``--min-depth`` metres from the camera (default 5), the person is fitted
as the fit does it (:func:`sqfit.fit.human.fit_human`) from:

- ``detected``: the dataset's keypoints (the generator's detector: pixel
  noise, gross errors, drops and left/right swaps, ``NoiseModel``);
- ``exact``: the truth's projections of the same keypoints (the detected
  ones, with their confidences);
- ``gauss S``: the exact ones plus Gaussian pixel noise of ``S`` px per
  coordinate at 256 px (each ``--noise-px``; default 2, the detector's own
  ``kp_sigma_px``, and 1), with no gross errors or swaps.

``--only`` keeps some of them (``detected``, ``exact``, ``gauss``);
``--option`` sets a fit option (a JSON value), as ``bench_fit.py`` does.  Prints,
for each, the median and mean of ``|log(fitted / true depth)|``
and the median signed log ratio (below 0: too near).  When ``exact`` is
far better than ``detected`` and ``gauss 2`` about as bad, the far
people's depth is limited by the detections' pixel noise, not by the
fit's search or priors.  The noise is drawn from a generator seeded by
each scene's id, so a rerun gives the same figures.
"""

import argparse
import json
import zlib

import numpy as np

import sqfit
from sqfit.datasets import load
from sqfit.fit import FitOptions
from sqfit.fit.api import check_inputs
from sqfit.fit.human import fit_human


def variants(s, noise_px, only=None):
    """``[(name, keypoints)]`` of scene ``s``: detected, exact and each noisy
    copy; with ``only``, those whose name starts with one of it."""
    kp = np.array(s.keypoints, float)
    seen = kp[:, 2] > 0
    exact = kp.copy()
    exact[seen, :2] = np.asarray(s.gt["human"]["keypoints_2d"], float)[seen, :2]
    out = [("detected", kp), ("exact", exact)]
    scale = max(s.image.shape[:2]) / 256.0
    rng = np.random.default_rng(zlib.crc32(s.id.encode()))
    for sigma in noise_px:
        noisy = exact.copy()
        noisy[seen, :2] += rng.normal(0.0, sigma * scale, (int(seen.sum()), 2))
        out.append((f"gauss {sigma:g}", noisy))
    return [v for v in out if not only or v[0].split()[0] in only]


def log_ratios(datasets, min_depth, noise_px, only=None, options=None):
    """``{variant: [log(fitted / true depth)]}`` over the people at ``min_depth`` or more."""
    opts, h = options or FitOptions(), sqfit.load_template("human")
    ratios = {}
    for path in datasets:
        ds = load(path, "test")
        for i in range(len(ds)):
            s = ds[i]
            z = s.gt["human"]["parameters"]["tz"]
            if z < min_depth or s.keypoints is None:
                continue
            masks = {k: m for k, m in s.masks.items() if m.any()}
            for name, kp in variants(s, noise_px, only):
                obs = check_inputs(s.image, masks, s.category, kp, s.camera)
                fitted, _, _ = fit_human(h, obs, opts)
                ratios.setdefault(name, []).append(float(np.log(fitted["tz"].value / z)))
    return ratios


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="+")
    ap.add_argument("--min-depth", type=float, default=5.0, help="only people at least this far (m)")
    ap.add_argument("--noise-px", type=float, nargs="*", default=[2.0, 1.0],
                    help="Gaussian pixel noise added to the exact keypoints (px at 256 px)")
    ap.add_argument("--only", nargs="*", choices=("detected", "exact", "gauss"), help="only these keypoints")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE", help="a fit option (JSON value)")
    args = ap.parse_args(argv)
    options = FitOptions().with_overrides(**{k: json.loads(v) for k, v in (o.split("=", 1) for o in args.option)})
    ratios = log_ratios(args.datasets, args.min_depth, args.noise_px, args.only, options)
    print(f"people at {args.min_depth:g} m or more; |log(fitted / true depth)|, and its signed median\n")
    print("| keypoints | people | median | mean | signed median |")
    print("|---|---|---|---|---|")
    for name, r in ratios.items():
        r = np.asarray(r)
        print(f"| {name} | {len(r)} | {np.median(np.abs(r)):.3f} | {np.mean(np.abs(r)):.3f} | {np.median(r):+.3f} |")


if __name__ == "__main__":
    main()
