"""How much of the object's Chamfer distance the part states carry.

    python benchmarks/oracle_states.py DATASET RESULTS [RESULTS ...]

For each results folder of ``sqfit batch`` on a dataset of ``sqfit synth``,
the object Chamfer distance (cm, mean and median over the fitted scenes):

- of each fit as it is;
- of the fit with its leaves' states replaced by the truth's, the root
  (rotation, translation, scales) kept: what perfect part states would give
  on the fitted root;
- of the truth with its leaves' states replaced by the fit's: what the
  fitted part states cost on a perfect root.

If the last column is small against the first, the object's Chamfer is the
root's error, and better part states alone cannot lower it much.  The
distances use 5,000 points against 20,000 (``sqfit eval``: 10,000 against
100,000), several times faster and within about 0.1 cm of it.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from sqfit.evaluation.metrics import chamfer_cm, height_scale
from sqfit.evaluation.report import read_results
from sqfit.templates.template import load_template

POINTS, DENSE = 5000, 20000


def posed(template, parameters, states):
    """Primitive records of ``template`` at ``parameters`` with its leaves at
    ``states`` (both clipped into the template's limits)."""
    params = template.parameters()
    for name, value in parameters.items():
        params.set(name, value, clip=True)
    for leaf, q in states.items():
        params.set(f"{leaf}.q", q, clip=True)
    return template.pose(params).records()


def chamfers(dataset, folder):
    """``(as fitted, fitted root with true states, true root with fitted
    states)`` object Chamfer (cm) per fitted scene."""
    out = []
    for rec in read_results(folder):
        r = rec["data"]
        if not rec["ok"] or not r.get("success") or r.get("object") is None:
            continue
        gt = json.loads((Path(dataset) / "samples" / rec["id"] / "gt.json").read_text())
        fit, true, template = r["object"], gt["object"], load_template(r["category"])
        scale = height_scale(gt)
        out.append([chamfer_cm(m, true["primitives"], scale, POINTS, dense=DENSE) for m in (
            fit["primitives"], posed(template, fit["parameters"], true["part_states"]),
            posed(template, true["parameters"], fit["part_states"]))])
    return np.array(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("results", nargs="+")
    args = ap.parse_args()
    print("| results | scenes | object CD mean / median (cm) | fitted root, true part states | "
          "true root, fitted part states |\n|---|---|---|---|---|")
    for folder in args.results:
        c = chamfers(args.dataset, folder)
        cells = " | ".join(f"{c[:, k].mean():.1f} / {np.median(c[:, k]):.1f}" for k in range(3))
        print(f"| {Path(folder).name} | {len(c)} | {cells} |")


if __name__ == "__main__":
    main()
