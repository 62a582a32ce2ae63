"""Part-state evidence measured alone, at the true pose, and the search's gap.

    python benchmarks/part_evidence.py terms DATASET [--option NAME=VALUE ...]
    python benchmarks/part_evidence.py from-truth DATASET RESULTS

``terms``: for every moving part of every scene of a ``sqfit synth``
dataset, the object is put at its true pose and the part's state is swept
over its range (41 states, the other parts held at theirs).  For each
candidate evidence the state where it is lowest is taken, and its error
against the truth reported (degrees, or cm for prismatic parts): the
search's mask terms (silhouette and coverage), the edge term alone
(``search_edges``), the mask terms with the edge term at a few weights, and
the part's common state (what variant rigid holds).  A candidate that does
not beat the mask terms here cannot help the fit.

``from-truth``: for every fitted scene of a results folder, the object
search (its image terms, without the person) refined from the true pose
with the search's budget, against the fit's own result: how often the
refined truth explains the masks better, and the part-state error of
each.  When the refined truth is usually better, the fit's error is the
search's (the basin it ends in), not the evidence's.  The same split is
printed for the fits more than ``OFF_POSE_DEG`` off in rotation alone:
there a refined truth that explains the masks worse than the fit means
the image terms themselves prefer the wrong pose.
"""

import argparse
import json
from pathlib import Path

import numpy as np

import sqfit
from sqfit.datasets import load
from sqfit.evaluation.metrics import rotation_error_deg
from sqfit.fit import FitOptions
from sqfit.fit.api import check_inputs
from sqfit.cli.main import parse_pairs
from sqfit.fit.object import make_search, search_view

EDGE_WEIGHTS = (0.03, 0.1, 1.0)
OFF_POSE_DEG = 30.0  # from-truth: a fit this far off in rotation counts as a wrong pose


def _search(s, opts):
    """The object search of sample ``s`` (no person) and its template."""
    t = sqfit.load_template(s.category)
    masks = {k: m for k, m in s.masks.items() if m.any()}
    obs = search_view(check_inputs(s.image, masks, s.category, s.keypoints, s.camera), opts.search_max_px)
    return make_search(t, obs, opts, None), t


def _vector(search, t, values):
    return search.space.from_params(t.parameters_at(values))


def _error(joint, q, truth):
    d = abs(float(np.clip(q, *joint.limits)) - truth)
    return float(np.degrees(d)) if joint.type == "revolute" else 100.0 * d


def _sweep(search, t, z, k, leaf):
    """The errors of each candidate's lowest state for leaf ``leaf`` (index
    ``k`` among the search's leaves)."""
    j = t.part(leaf).joint
    qs = np.linspace(*j.limits, 41)
    mask, edges = [], []
    for q in qs:
        c = z.copy()
        c[9 + k] = q
        v = search.loss_terms(c)
        mask.append(v["search_silhouette"] + v["search_coverage"])
        edges.append(v["search_edges"])
    mask, edges = np.array(mask), np.array(edges)
    truth = z[9 + k]
    out = {"mask terms": _error(j, qs[np.argmin(mask)], truth), "edges alone": _error(j, qs[np.argmin(edges)], truth)}
    for w in EDGE_WEIGHTS:
        out[f"mask + {w:g} edges"] = _error(j, qs[np.argmin(mask + w * edges)], truth)
    out["common state"] = _error(j, j.common, truth)
    return out


def terms(dataset, overrides=None):
    # the edge term is switched on so that the search computes it; the sweep weighs it itself
    opts = FitOptions().with_overrides(**{**(overrides or {}), "search_edges": 1.0})
    ds = load(dataset, "test")
    rows = []
    for i in range(len(ds)):
        s = ds[i]
        if not s.masks["object"].any() or not sqfit.load_template(s.category).leaves:
            continue
        search, t = _search(s, opts)
        z = _vector(search, t, s.gt["object"]["parameters"])
        rows += [_sweep(search, t, z, k, leaf) for k, leaf in enumerate(search.space.leaves)]
    print(f"{len(rows)} moving parts of {dataset}, each swept at its true pose\n")
    print("| evidence | median error | mean error |\n|---|---|---|")
    for name in rows[0]:
        e = [r[name] for r in rows]
        print(f"| {name} | {np.median(e):.1f} | {np.mean(e):.1f} |")


def from_truth(dataset, results):
    opts = FitOptions()
    ds = load(dataset, "test")
    rows = []
    for i in range(len(ds)):
        s = ds[i]
        f = Path(results) / f"{s.id}.json"
        r = json.loads(f.read_text()) if f.exists() else {}
        if not r.get("success") or not r.get("object") or not s.masks["object"].any() \
                or not sqfit.load_template(s.category).leaves:
            continue  # no object to refine: a failed fit, or an object the image does not show
        search, t = _search(s, opts)
        sp = search.space
        zt, zf = (_vector(search, t, p) for p in (s.gt["object"]["parameters"], r["object"]["parameters"]))
        full = sp.indices("rotation", "translation", "depth", "log_scale", "joints")
        zr, _ = search.optimise(zt, full, opts.search_evals, sp.steps(opts.search_steps))
        states = s.gt["object"]["part_states"]
        err = [np.mean([_error(t.part(n).joint, z[9 + k], states[n]) for k, n in enumerate(sp.leaves)]) for z in (zr, zf)]
        rot = rotation_error_deg(r["object"]["rotation"], s.gt["object"]["rotation"])
        rows.append((search.image_loss(zr), search.image_loss(zf), *err, rot))
    R = np.array(rows)
    print(f"{len(R)} fitted scenes with moving parts of {results}\n")
    print("| | refined from the truth | the fit |\n|---|---|---|")
    print(f"| explains the masks better (image loss) | {np.mean(R[:, 0] < R[:, 1]):.0%} | {np.mean(R[:, 1] <= R[:, 0]):.0%} |")
    print(f"| part-state error, median of the scenes' means | {np.median(R[:, 2]):.1f} | {np.median(R[:, 3]):.1f} |")
    off = R[:, 4] > OFF_POSE_DEG
    if off.any():
        print(f"\nOf the {off.sum()} fits more than {OFF_POSE_DEG:.0f} degrees off in rotation, the truth refined "
              f"explains the masks better in {np.mean(R[off, 0] < R[off, 1]):.0%} (the search missed it) "
              f"and worse in {np.mean(R[off, 0] >= R[off, 1]):.0%} (the image terms prefer the wrong pose).")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("terms")
    a.add_argument("dataset")
    a.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                   help="a fit option, repeatable (edge_detector=dark_lines: the edge term on dark lines)")
    b = sub.add_parser("from-truth")
    b.add_argument("dataset")
    b.add_argument("results")
    args = ap.parse_args()
    if args.what == "terms":
        terms(args.dataset, parse_pairs(args.option, ap, "--option"))
    else:
        from_truth(args.dataset, args.results)


if __name__ == "__main__":
    main()
