"""How often the joint stage is refused, and whether its image terms are why.

    python benchmarks/joint_refusals.py DATASET RESULTS [--rerun N]

From a ``sqfit batch`` folder: the joint stages accepted and refused by
the image rule (``joint_accept_ratio``, ``joint_accept_slack``), per
category, and the refused ones' image-loss ratio against the search's.
With ``--rerun N``, every N-th refused scene is fitted again up to the
search and its joint stage run with the person-object couplings off, and
with every prior off too (only the object's silhouette and coverage terms
and the person's keypoints): the search's image loss of each solution
over the search's own, as the rule sees it.
"""

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

COUPLINGS = ("hoi", "interpenetration", "contact", "handle", "reach", "floor", "above_floor", "shared_up")
PRIORS = ("scale_prior", "part_prior", "level_camera")


def joint_stages(results):
    """``[(id, category, joint stage info)]`` of the results that ran it."""
    out = []
    for f in sorted(Path(results).glob("*.json")):
        d = json.loads(f.read_text())
        j = (d.get("stages") or {}).get("joint")
        if j is not None and "accepted" in j:
            out.append((d["id"], d["category"], j))
    return out


def rerun(dataset, sample_id):
    """The image-loss ratios of the joint stage with all its terms, without
    the couplings, and without couplings and priors, for one scene."""
    from sqfit.datasets.format import read_sample
    from sqfit.fit.api import check_inputs
    from sqfit.fit.human import fit_human
    from sqfit.fit.joint import accept_joint, fit_joint
    from sqfit.fit.object import fit_object
    from sqfit.fit.options import FitOptions
    from sqfit.templates.template import load_template

    s = read_sample(Path(dataset) / "samples" / sample_id)
    obs = check_inputs(s.image, s.masks, s.category, s.keypoints, s.camera)
    options = FitOptions()
    h, t = load_template("human"), load_template(s.category)
    ph, _, _ = fit_human(h, obs, options)
    po, _, search = fit_object(t, obs, options, ph)
    off = {k: 0.0 for k in COUPLINGS}
    ratios = []
    for weights in ({}, off, {**off, **{k: 0.0 for k in PRIORS}}):
        _, po2, _, _ = fit_joint(h, ph, t, po, obs, options.with_overrides(**weights), search)
        _, before, after = accept_joint(search, po, po2, options)
        ratios.append(after / max(before, 1e-12))
    return ratios


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    ap.add_argument("--rerun", type=int, default=0, help="rerun every N-th refused scene (0: none)")
    args = ap.parse_args(argv)
    rows = joint_stages(args.results)
    refused = [r for r in rows if not r[2]["accepted"]]
    ratios = np.array([j["image_loss_after"] / max(j["image_loss_before"], 1e-12) for _, _, j in refused])
    print(f"{len(rows)} joint stages, {len(refused)} refused")
    if len(ratios):
        q = np.percentile(ratios, [10, 25, 50, 75, 90])
        print("refused image-loss ratio, percentiles 10/25/50/75/90: " + " / ".join(f"{x:.2f}" for x in q))
    total, by = Counter(c for _, c, _ in rows), Counter(c for _, c, _ in refused)
    print("\n| category | refused | of |\n|---|---|---|")
    for c in sorted(total):
        print(f"| {c} | {by[c]} | {total[c]} |")
    if args.rerun > 0:
        print("\n| scene | all terms | without couplings | without couplings and priors |\n|---|---|---|---|")
        for sid, _, _ in refused[::args.rerun]:
            print(f"| {sid} | " + " | ".join(f"{x:.2f}" for x in rerun(args.dataset, sid)) + " |", flush=True)


if __name__ == "__main__":
    main()
