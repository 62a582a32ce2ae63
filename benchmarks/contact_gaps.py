"""How well the wrist-to-mask gap alone tells contact, per threshold.

    python benchmarks/contact_gaps.py DATASET [--gaps 0.02,0.04,0.06,0.08,0.12]

For every test scene with per-hand contact in its ground truth, the gap of
each detected wrist to the observed object mask over the person's height
(``sqfit.fit.contact.wrist_gaps``), and for each threshold the share of hands
classified right (a gap at or under it is contact; a wrist not detected
counts half, as the fit's probability 0.5 does), the same over the scenes
of people standing apart, and the share of touching hands found.  The
threshold is the fit's ``contact_gap``.
"""

import argparse

import numpy as np

import sqfit
from sqfit.cli.batch import sample_inputs
from sqfit.fit.api import Observations
from sqfit.fit.contact import HANDS, wrist_gaps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--gaps", default="0.02,0.04,0.06,0.08,0.12")

    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    rows = []
    for i in range(len(ds)):
        s = ds[i]
        if not s.gt.get("contact"):
            continue
        masks, kp, _ = sample_inputs(s, "full")
        gaps = wrist_gaps(Observations(s.image, masks, None, kp, s.camera))
        rows += [(s.gt["scene"]["interaction"], gaps[h], s.gt["contact"][h]) for h in HANDS]
    print(f"{len(rows)} hands, {sum(r[2] for r in rows)} touching, {sum(r[1] is None for r in rows)} not detected\n")
    print("| contact_gap | accuracy | accuracy, people apart | touching hands found |\n|---|---|---|---|")
    for g in map(float, args.gaps.split(",")):
        ok = np.array([0.5 if gap is None else float((gap <= g) == truth) for _, gap, truth in rows])
        apart = [k for k, r in zip(ok, rows) if r[0] == "apart"]
        found = [k for k, r in zip(ok, rows) if r[2]]
        print(f"| {g:g} | {ok.mean():.3f} | {np.mean(apart):.3f} | {np.mean(found):.3f} |")


if __name__ == "__main__":
    main()
