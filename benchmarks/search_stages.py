"""Where the object search loses the true rotation, step by step.

    python benchmarks/search_stages.py DATASET [--within DEG] [--option NAME=VALUE ...]

For every scene of a ``sqfit synth`` dataset, the object search runs as the
fit runs it (:func:`sqfit.fit.object.search_starts`, :func:`~sqfit.fit.object.coarse_fits`
and :func:`~sqfit.fit.object.full_fits`), but without the person (so without the
person's priors), with the regressor when the options use it.  At each step
it notes whether a candidate lies within ``--within`` degrees (default 25)
of the true rotation: among all the starts, among those that get a coarse
fit, among those refined, after refining, and the best.  It also refines
the truth itself with the search's budget and counts the scenes where that
ends lower on the search's own loss than the search's best: where it does,
a better global search would find it; where it does not, the loss itself
prefers another pose.  The flipped scenes (best more than 90 degrees off)
are listed with both losses and both image losses.
"""

import argparse

import numpy as np

import sqfit
from sqfit.datasets import load
from sqfit.fit import FitOptions
from sqfit.fit.api import check_inputs
from sqfit.cli.main import parse_pairs
from sqfit.fit.object import coarse_fits, full_fits, make_search, regression_of, search_starts, search_view
from sqfit.geometry.rotations import matrix_from_axis_angle, rotation_angle_between

STEPS = ("all starts", "coarse set", "refined set", "after refining", "best")


def _angle(z, z_true):
    return float(np.degrees(rotation_angle_between(matrix_from_axis_angle(z[:3]), matrix_from_axis_angle(z_true[:3]))))


def scene_steps(s, opts, within):
    """``(near (5,) bool, truth refined lower, flip record or None)`` of one scene."""
    t = sqfit.load_template(s.category)
    obs = check_inputs(s.image, {k: m for k, m in s.masks.items() if m.any()}, s.category, s.keypoints, s.camera)
    regression = regression_of(t, obs, opts)
    search = make_search(t, search_view(obs, opts.search_max_px), opts, None, regression)
    sp = search.space
    z_true = sp.from_params(t.parameters_at(s.gt["object"]["parameters"]))
    hyps = search_starts(search, opts, regression)
    starts = hyps[: max(opts.coarse_hypotheses, opts.keep_hypotheses)]
    kept = coarse_fits(search, hyps, opts)[: opts.keep_hypotheses]
    refined, full, steps = full_fits(search, kept, opts)
    z_ref, loss_ref = search.optimise(z_true, full, opts.search_evals, steps)
    near = lambda cands: any(_angle(z, z_true) < within for _, z in cands)  # noqa: E731
    steps = np.array([near(hyps), near(starts), near(kept), near(refined), _angle(refined[0][1], z_true) < within])
    best_loss, best = refined[0]
    flip = None
    if _angle(best, z_true) > 90:
        flip = (s.id, best_loss, loss_ref, search.image_loss(best), search.image_loss(z_ref), bool(steps[3]))
    return steps, loss_ref < best_loss, flip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--within", type=float, default=25.0, help="degrees from the true rotation (default 25)")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE", help="a fit option, repeatable")
    args = ap.parse_args(argv)
    opts = FitOptions().with_overrides(**parse_pairs(args.option, ap, "--option"))
    ds = load(args.dataset, "test")
    counts, lower, flips, n = np.zeros(len(STEPS), int), 0, [], 0
    for i in range(len(ds)):
        s = ds[i]
        if not s.masks["object"].any():
            continue
        steps, truth_lower, flip = scene_steps(s, opts, args.within)
        counts += steps
        lower += truth_lower
        n += 1
        if flip:
            flips.append(flip)
    print(f"{n} scenes of {args.dataset}; a candidate within {args.within:g} degrees of the true rotation:\n")
    print("| " + " | ".join(STEPS) + " | truth refined lower |\n|" + "---|" * (len(STEPS) + 1))
    print("| " + " | ".join(str(c) for c in counts) + f" | {lower} |")
    print(f"\n{len(flips)} flipped (best more than 90 degrees off):\n")
    print("| scene | search loss: best | truth refined | image loss: best | truth refined | near one refined |")
    print("|---|---|---|---|---|---|")
    for sid, lb, lr, ib, ir, near in flips:
        print(f"| {sid} | {lb:.3f} | {lr:.3f} | {ib:.3f} | {ir:.3f} | {'yes' if near else 'no'} |")


if __name__ == "__main__":
    main()
