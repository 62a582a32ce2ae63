"""The person's depth from the fit, against the person's stages started at the truth.

    python benchmarks/human_from_truth.py DATASET [--min-depth M]

For every scene of a ``sqfit synth`` dataset whose person stands at least
``--min-depth`` metres from the camera (default 0: all), the person is
fitted as the fit does it (:func:`sqfit.fit.human.fit_human`) and again
with the same stages started at the true pose, the pose prior at the
truth's posture (:func:`sqfit.fit.human.refine_human`).  Both depths are
compared with the truth's: when the stages started at the truth end about
as far from it as the fit, the person's error is the evidence's (keypoint
noise, a grown or shrunk mask), not the search's.  Prints one line per
scene and the median and mean absolute log depth error of each.
"""

import argparse

import numpy as np

import sqfit
from sqfit.datasets import load
from sqfit.fit import FitOptions
from sqfit.fit.api import check_inputs
from sqfit.fit.human import fit_human, refine_human

#: The pose prior's posture for each of the generator's postures.
POSTURES = {"standing": "standing", "seated": "sitting_chair", "kneeling": "kneeling", "squatting": "squatting"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--min-depth", type=float, default=0.0, help="only people at least this far (m)")
    args = ap.parse_args(argv)
    ds, opts, h = load(args.dataset, "test"), FitOptions(), sqfit.load_template("human")
    rows = []
    for i in range(len(ds)):
        s = ds[i]
        z = s.gt["human"]["parameters"]["tz"]
        if z < args.min_depth or s.keypoints is None:
            continue
        obs = check_inputs(s.image, {k: m for k, m in s.masks.items() if m.any()}, s.category, s.keypoints, s.camera)
        fitted, _, _ = fit_human(h, obs, opts)
        posture = POSTURES.get(s.gt["scene"]["posture"], "standing")
        refined, _ = refine_human(h, obs, opts, h.parameters_at(s.gt["human"]["parameters"]), posture)
        rows.append((fitted["tz"].value / z, refined["tz"].value / z))
        print(f"{s.id:24s} depth {z:5.2f} m  fit {rows[-1][0]:.3f}  from the truth {rows[-1][1]:.3f}", flush=True)
    err = np.abs(np.log(np.array(rows)))
    print(f"\n{len(rows)} people at {args.min_depth:g} m or more: |log depth ratio| median {np.median(err[:, 0]):.3f} "
          f"(fit) and {np.median(err[:, 1]):.3f} (from the truth), mean {err[:, 0].mean():.3f} and {err[:, 1].mean():.3f}")


if __name__ == "__main__":
    main()
