"""The fit's contact decisions against the ground truth, hand by hand.

    python benchmarks/contact_errors.py DATASET RESULTS

For each fitted scene of a ``sqfit batch`` folder on a ``sqfit synth``
dataset, each hand's contact probability (``stages["object"]["contact"]``,
above 0.5 is contact) against ``gt["contact"]``: the counts of hands rightly
and wrongly judged, per category, and for the hands judged to touch that do
not, the scene's interaction and the true distance of the hand from the
object (metres); the same for the touching hands judged not to (FN), with
the gap that decided them.  Each wrong hand is marked with what the
generator did to its wrist's detection (``gt["keypoint_noise"]``):
``swapped`` (the slot reports the other side's wrist), ``occluded``,
``dropped``; the counts of each kind among the wrong hands close the
report.
"""

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path

from sqfit.templates.human import COCO17

HANDS = ("left", "right")
WRIST_SLOT = {side: COCO17.index(f"{side}_wrist") for side in HANDS}
NOISE_KINDS = ("swapped", "occluded", "dropped")


def decisions(fit, gt):
    """``[(hand, kind, true distance m)]`` of one scene, ``kind`` one of TP,
    TN, FP (judged to touch, does not), FN."""
    p = fit["stages"]["object"]["contact"]
    out = []
    for hand in HANDS:
        truth, said = bool(gt["contact"][hand]), p[hand] > 0.5
        kind = ("TP" if said else "FN") if truth else ("FP" if said else "TN")
        out.append((hand, kind, gt["contact"][f"{hand}_m"]))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    args = ap.parse_args(argv)
    total, by_category, false = Counter(), defaultdict(Counter), []
    for f in sorted(Path(args.results).glob("*.json")):
        fit = json.loads(f.read_text())
        gt_path = Path(args.dataset) / "samples" / f.stem / "gt.json"
        if not fit.get("stages", {}).get("object", {}).get("contact") or not gt_path.exists():
            continue
        gt = json.loads(gt_path.read_text())
        gaps = fit["stages"]["object"]["contact"].get("gaps", {})
        for hand, kind, dist in decisions(fit, gt):
            total[kind] += 1
            by_category[fit["category"]][kind] += 1
            if kind in ("FP", "FN"):
                false.append((kind, fit["category"], fit["id"], hand, gt["scene"]["interaction"], dist,
                              gaps.get(hand), wrist_noise(gt, hand)))
    n = sum(total.values())
    print(f"{n} hands: accuracy {(total['TP'] + total['TN']) / max(n, 1):.3f}; "
          + ", ".join(f"{k} {total[k]}" for k in ("TP", "TN", "FP", "FN")) + "\n")
    print("| category | TP | TN | FP | FN |\n|---|---|---|---|---|")
    for c, k in sorted(by_category.items()):
        print(f"| {c} | {k['TP']} | {k['TN']} | {k['FP']} | {k['FN']} |")
    for which, title in (("FP", "judged to touch, do not (FP)"), ("FN", "touch, judged not to (FN)")):
        print(f"\n{title}: category, scene, hand, interaction, true hand distance (m), gap, the wrist's detection")
        for _, c, sid, hand, inter, dist, gap, noise in sorted(x for x in false if x[0] == which):
            g = "none" if gap is None else f"{gap:.3f}"
            print(f"  {c:16s} {sid:20s} {hand:5s} {inter:6s} {dist:.2f} {g:>6s} {' '.join(noise)}")
    kinds = Counter(k for x in false for k in x[-1])
    print(f"\n{len(false)} wrong hands; their wrists' detections: "
          + ", ".join(f"{k} {kinds[k]}" for k in NOISE_KINDS))


def wrist_noise(gt, hand):
    """What the generator did to the detection in ``hand``'s wrist slot:
    the names of :data:`NOISE_KINDS` that apply (none for a clean one)."""
    noise = gt.get("keypoint_noise") or {}
    return [k for k in NOISE_KINDS if k in noise and noise[k][WRIST_SLOT[hand]]]


if __name__ == "__main__":
    main()
