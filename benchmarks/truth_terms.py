"""Which of the object search's terms prefer the fit's answer to the truth.

    python benchmarks/truth_terms.py DATASET RESULTS [PATTERN ...] [--worse-cm 30] [--option NAME=VALUE ...]

For every test scene of a ``sqfit synth`` dataset that RESULTS (a ``sqfit
batch`` folder) fitted with the object's root ``--worse-cm`` (30) or more
from the truth's, and whose id matches a PATTERN (shell style; all when
none is given): the object search of the fit
is built again with the fitted person and the person's priors, weighted as
the fit weighs them (:func:`sqfit.fit.object.person_weighted`), and, where
the variant uses the IUV proxy, with the proxy's labels seeded by the
fitted object.  Its loss is evaluated at the fitted object (the result's
root, size and part states) and at the truth refined from where it is with
the search's budget.  :mod:`search_stages` asks the same without the
person.

Printed: per scene, the search's own best loss as the result records it
(``stages["object"]["loss"]``, on the labels the search had), the loss at
the fitted object (after the joint stage), at the truth refined, and the
term that the truth loses most on against the fitted object (its
weighted value at the truth refined less at the fit); then how many
scenes the truth refined ends lower than the search's best (a better
search would find it) and, over the others (the loss itself prefers
another pose), how often each term is the one the truth loses most on.
The truth's leaves take its root's size, as the search's do, so the truth
is not exactly representable: a per-part size differs by up to a fifth in
``sqfit synth``.
"""

import argparse
import fnmatch
import json
from collections import Counter
from pathlib import Path

import numpy as np

import sqfit
from sqfit.cli.main import parse_pairs
from sqfit.datasets import load
from sqfit.fit import FitOptions
from sqfit.fit.api import check_inputs
from sqfit.fit.object import make_search, person_weighted, proxy_labels, regression_of, search_view, uses_proxy
from sqfit.fit.scene import human_template
from sqfit.observe.maps import image_edges


def weighted_terms(search, z):
    """``{term: weight * value}`` of the search's loss at ``z``."""
    return {k: float(search.weights[k] * v) for k, v in search.loss_terms(z).items()}


def scene_terms(s, fit, opts):
    """``(fit's terms, truth refined's terms)`` of one scene."""
    t = sqfit.load_template(s.category)
    obs = check_inputs(s.image, {k: m for k, m in s.masks.items() if m.any()}, s.category, s.keypoints, s.camera)
    ph = human_template().parameters_at(fit["human"]["parameters"])
    options, _ = person_weighted(opts, obs, ph)
    view = search_view(obs, options.search_max_px)
    search = make_search(t, view, options, ph, regression_of(t, obs, options))
    sp = search.space
    z_fit = sp.from_params(t.parameters_at(fit["object"]["parameters"]))
    if uses_proxy(search, options):
        search.part_labels = proxy_labels(search, z_fit, image_edges(view.image), view, options)
    z_true = sp.from_params(t.parameters_at(s.gt["object"]["parameters"]))
    free = np.arange(len(z_true))
    z_ref, _ = search.optimise(z_true, free, options.search_evals, sp.steps(options.search_steps))
    return weighted_terms(search, z_fit), weighted_terms(search, z_ref)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    ap.add_argument("patterns", nargs="*")
    ap.add_argument("--worse-cm", type=float, default=30.0, help="the fitted root this far from the truth's or more")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE", help="a fit option, repeatable")
    args = ap.parse_args(argv)
    ds = load(args.dataset, "test")
    lower, losers, rows = 0, Counter(), []
    for i in range(len(ds)):
        s = ds[i]
        path = Path(args.results) / f"{s.id}.json"
        if args.patterns and not any(fnmatch.fnmatch(s.id, p) for p in args.patterns) or not path.exists():
            continue
        fit = json.loads(path.read_text())
        if not fit.get("success") or not fit.get("object"):
            continue
        off = np.linalg.norm(np.subtract(fit["object"]["translation"], s.gt["object"]["translation"])) * 100
        if off < args.worse_cm:
            continue
        opts = FitOptions().with_overrides(**{"variant": fit.get("variant", "full"),
                                              **parse_pairs(args.option, ap, "--option")})
        at_fit, at_truth = scene_terms(s, fit, opts)
        lf, lt, ls = sum(at_fit.values()), sum(at_truth.values()), fit["stages"]["object"]["loss"]
        worst = max(at_truth, key=lambda k: at_truth[k] - at_fit.get(k, 0.0))
        rows.append((s.id, off, ls, lf, lt, worst, at_truth[worst] - at_fit.get(worst, 0.0)))
        if lt < ls:
            lower += 1
        else:
            losers[worst] += 1
    print(f"{len(rows)} scenes of {args.results} with the object {args.worse_cm:g} cm or more off\n")
    print("| scene | root off (cm) | search's best | loss at the fit | at the truth refined | the truth loses most on | by |")
    print("|---|---|---|---|---|---|---|")
    for sid, off, ls, lf, lt, worst, by in rows:
        print(f"| {sid} | {off:.0f} | {ls:.3f} | {lf:.3f} | {lt:.3f} | {worst} | {by:+.3f} |")
    counts = ", ".join(f"{k} {v}" for k, v in losers.most_common())
    print(f"\nthe truth refined lower than the search's best: {lower} of {len(rows)}; "
          f"where it is not, the term it loses most on: {counts}")


if __name__ == "__main__":
    main()
