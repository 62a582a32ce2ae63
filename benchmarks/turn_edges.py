"""Do the seams inside the object mask tell an object from its twin turned
half about its up axis?  For each scene, the object's true pose and its
turned twin (about the centre of its parts, then refined over every
parameter on the search's image loss) are scored by the search's image
loss and by the edge term (``search_edges``: rendered part seams against
the image's lines inside the mask: dark lines, or Canny edges with
``--option edge_detector=canny``).  One JSON line per scene (every test
scene without IDs); ``--summary`` gives how often each prefers the truth.
``--option NAME=VALUE`` sets fit options (``search_edges=0``: the twin
refined on the silhouette alone, as the fit did before the lines).

    python benchmarks/turn_edges.py DATASET OUT.jsonl [ID ...] [--option NAME=VALUE ...]
    python benchmarks/turn_edges.py --summary OUT.jsonl
"""

import argparse
import json
import os

import numpy as np

from sqfit.cli.batch import sample_inputs
from sqfit.datasets.format import read_sample
from sqfit.fit import FitOptions
from sqfit.fit.api import check_inputs
from sqfit.fit.context import TermContext
from sqfit.fit.object import edge_inputs, make_search, search_view
from sqfit.fit.search import turned
from sqfit.fit.terms import TERMS, sum_of_squares
from sqfit.templates.template import load_template


def scores(search, z, options):
    ctx = TermContext(options, search.t, None, None, search.pose(z))
    return sum_of_squares(TERMS["search_edges"](ctx, search.inputs)), search.image_loss(z)


def measure(dataset, out, ids, options):
    with open(out, "a") as f:
        for sid in ids:
            s = read_sample(f"{dataset}/samples/{sid}", sid)
            masks, keypoints, _ = sample_inputs(s, "full")  # as sqfit batch gives them to the fit
            if "object" not in masks:
                continue
            t = load_template(s.category)
            obs = search_view(check_inputs(s.image, masks, s.category, keypoints, s.camera), options.search_max_px)
            search = make_search(t, obs, options, None)
            search.inputs.values.update(edge_inputs(obs, options))
            P = t.parameters_at(s.gt["object"]["parameters"])
            sp = search.space
            z = sp.from_params(P)
            free = sp.indices("rotation", "translation", "depth", "log_scale", "joints")
            twin, _ = search.optimise(turned(search, z), free, options.search_evals, sp.steps(options.search_steps))
            (e, sil), (et, silt) = scores(search, z, options), scores(search, twin, options)
            print(json.dumps({"id": sid, "apart": s.gt["scene"].get("apart"), "edges": [e, et],
                              "image_loss": [sil, silt]}), file=f, flush=True)


def summary(path):
    rows = [json.loads(line) for line in open(path)]
    e, s = np.array([r["edges"] for r in rows]), np.array([r["image_loss"] for r in rows])
    tie = np.abs(s[:, 0] - s[:, 1]) < 0.05
    differ = np.abs(e[:, 0] - e[:, 1]) > 1e-9
    print(f"{len(rows)} scenes: the edges prefer the truth in {np.mean(e[:, 0] < e[:, 1]):.2f} "
          f"({np.mean(e[differ, 0] < e[differ, 1]):.2f} of the {differ.sum()} where they differ), the image loss in "
          f"{np.mean(s[:, 0] < s[:, 1]):.2f}; where the image loss is within 0.05 ({tie.sum()} scenes), the edges "
          f"in {np.mean(e[tie, 0] < e[tie, 1]):.2f}; where it prefers the twin ({(s[:, 0] > s[:, 1]).sum()}), "
          f"in {np.mean(e[s[:, 0] > s[:, 1], 0] < e[s[:, 0] > s[:, 1], 1]):.2f}")


def main(argv=None):
    from sqfit.cli.main import parse_pairs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--summary", metavar="OUT.jsonl", help="summarise a finished run")
    ap.add_argument("dataset", nargs="?")
    ap.add_argument("out", nargs="?")
    ap.add_argument("ids", nargs="*")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE", help="a fit option, repeatable")
    args = ap.parse_args(argv)
    if args.summary:
        return summary(args.summary)
    if not args.out:
        ap.error("give DATASET and OUT.jsonl, or --summary OUT.jsonl")
    options = FitOptions().with_overrides(**parse_pairs(args.option, ap, "--option"))
    measure(args.dataset, args.out, args.ids or sorted(os.listdir(f"{args.dataset}/samples")), options)


if __name__ == "__main__":
    main()
