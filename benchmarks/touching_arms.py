"""Where a touching hand's depth goes wrong: the arm mirrored in depth.

    python benchmarks/touching_arms.py DATASET RESULTS [DATASET RESULTS ...]

For every hand that touches the object in the truth, of a person nearer
than ``--max-depth`` metres, in each ``sqfit batch`` folder on its ``sqfit
synth`` dataset: whether the fitted upper arm (shoulder part to forearm
part) and forearm (forearm part to hand) step the same way in depth as
the truth's (a step of more than ``--min-step`` metres in the truth, the
other sign in the fit, is mirrored), and per group the median error of
the hand's depth relative to the pelvis and of the object root's depth
(cm).
"""

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

HANDS = ("left", "right")


def centres(model):
    """``{part: translation (3,)}`` of a result's or truth's model."""
    return {p["name"]: np.asarray(p["translation"], float) for p in model["primitives"]}


def arm_rows(fit, gt, max_depth, min_step):
    """``[(group, hand depth error m, object depth error m)]`` for the
    touching hands of one scene; group "right", "upper arm", "forearm" or
    "both" (mirrored)."""
    if not fit.get("human") or not fit.get("object"):
        return []
    P, G = centres(fit["human"]), centres(gt["human"])
    if G["pelvis"][2] >= max_depth:
        return []
    dz_object = abs(fit["object"]["primitives"][0]["translation"][2] - gt["object"]["primitives"][0]["translation"][2])
    out = []
    for side in HANDS:
        if not gt["contact"][side]:
            continue

        def steps(M):
            return ((M[f"{side}_forearm"] - M[f"{side}_upper_arm"])[2], (M[f"{side}_hand"] - M[f"{side}_forearm"])[2])

        mirrored = [np.sign(f) != np.sign(t) and abs(t) > min_step for f, t in zip(steps(P), steps(G))]
        group = {(False, False): "right", (True, False): "upper arm", (False, True): "forearm"}.get(
            tuple(mirrored), "both")
        rel = (P[f"{side}_hand"] - P["pelvis"])[2] - (G[f"{side}_hand"] - G["pelvis"])[2]
        out.append((group, abs(rel), dz_object))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", help="DATASET RESULTS pairs")
    ap.add_argument("--max-depth", type=float, default=5.0, help="people nearer than this (m)")
    ap.add_argument("--min-step", type=float, default=0.04, help="a depth step the truth must have (m)")
    args = ap.parse_args(argv)
    if len(args.pairs) % 2:
        ap.error("give DATASET RESULTS pairs")
    groups = defaultdict(list)
    for dataset, results in zip(args.pairs[::2], args.pairs[1::2]):
        for f in sorted(Path(results).glob("*.json")):
            fit = json.loads(f.read_text())
            gt_path = Path(dataset) / "samples" / f.stem / "gt.json"
            if "id" not in fit or not gt_path.exists():
                continue
            for group, hand, obj in arm_rows(fit, json.loads(gt_path.read_text()), args.max_depth, args.min_step):
                groups[group].append((hand, obj))
    n = sum(len(v) for v in groups.values())
    print(f"{n} touching arms of people nearer than {args.max_depth:g} m\n")
    print("| arm against the truth | arms | hand depth error, relative to the pelvis (cm, median) "
          "| object depth error (cm, median) |\n|---|---|---|---|")
    for group in ("right", "upper arm", "forearm", "both"):
        v = np.array(groups.get(group, []), float).reshape(-1, 2)
        if len(v):
            print(f"| {group} | {len(v)} | {100 * np.median(v[:, 0]):.1f} | {100 * np.median(v[:, 1]):.1f} |")


if __name__ == "__main__":
    main()
