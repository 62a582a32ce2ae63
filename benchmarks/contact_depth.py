"""Could the hand's depth against the object tell contact?  For each scene,
the person is fitted, then the object search runs twice: as the fit runs it
(the person's priors weighted by the 2D contact probabilities) and on the
image alone (``recipes.PERSON_PRIORS`` at 0).  Each hand's soft-minimum
distance from the fitted wrist to the object found each way is written as
one JSON line per scene, with the ground truth's contact.

    python benchmarks/contact_depth.py DATASET OUT.jsonl ID [ID ...]
    python benchmarks/contact_depth.py --summary OUT.jsonl [...]

The summary gives the 2D decision's accuracy per hand, the median
image-alone distance of the hands it calls touching (truly touching or
not), and the accuracy when a 2D contact whose image-alone distance
exceeds T is called none.
"""

import json
import sys

import numpy as np

from sqfit.cli.batch import sample_inputs
from sqfit.datasets.format import read_sample
from sqfit.fit import FitOptions, recipes
from sqfit.fit.api import check_inputs
from sqfit.fit.context import HumanPose, TermContext
from sqfit.fit.human import fit_human
from sqfit.fit.object import fit_object
from sqfit.templates.template import load_template

HANDS = ("left", "right")


def hand_distances(t, obs, options, ph, human):
    """The search's contact probabilities and each wrist's distance (m) to
    the object it finds with ``options``."""
    P, _, search = fit_object(t, obs, options, ph)
    ctx = TermContext(options, t, search.ctx.stats, human, search.pose(search.space.from_params(P)))
    return [float(search.contact[s]) for s in HANDS], [float(d) for d in ctx.wrist_distances]


def measure(dataset, out, ids):
    h, options = load_template("human"), FitOptions()
    alone = options.with_overrides(**{w: 0.0 for w in recipes.PERSON_PRIORS})
    with open(out, "a") as f:
        for sid in ids:
            s = read_sample(f"{dataset}/samples/{sid}", sid)
            masks, keypoints, _ = sample_inputs(s, "full")  # as sqfit batch gives them to the fit
            if "object" not in masks or "human" not in masks:
                continue
            obs = check_inputs(s.image, masks, s.category, keypoints, s.camera)
            ph, _, _ = fit_human(h, obs, options)
            human = HumanPose(h, ph.values())
            t = load_template(s.category)
            p, d_search = hand_distances(t, obs, options, ph, human)
            _, d_image = hand_distances(t, obs, alone, ph, human)
            row = {"id": sid, "truth": {k: s.gt["contact"][k] for k in HANDS}, "p": p,
                   "with_priors_m": d_search, "image_alone_m": d_image}
            print(json.dumps(row), file=f, flush=True)


def summary(paths):
    rows = [json.loads(line) for p in paths for line in open(p)]
    truth = np.array([r["truth"][s] for r in rows for s in HANDS])
    p = np.array([x for r in rows for x in r["p"]])
    d = np.array([x for r in rows for x in r["image_alone_m"]])
    said = p > 0.5
    print(f"{len(rows)} scenes, {len(truth)} hands; 2D decision right for {np.mean(said == truth):.3f}")
    print(f"image-alone distance, median: hands called touching that touch {np.median(d[said & truth]):.2f} m "
          f"(n={np.count_nonzero(said & truth)}), that do not {np.median(d[said & ~truth]):.2f} m "
          f"(n={np.count_nonzero(said & ~truth)})")
    for T in (0.25, 0.5, 1.0, 1.5, 2.0):
        print(f"contact only within {T:.2f} m: right for {np.mean((said & (d < T)) == truth):.3f}")


if __name__ == "__main__":
    if sys.argv[1] == "--summary":
        summary(sys.argv[2:])
    else:
        measure(sys.argv[1], sys.argv[2], sys.argv[3:])
