"""The generator's scenes checked against their own ground truth.

    python benchmarks/scene_checks.py DATASET [DATASET ...]

For each scene of a ``sqfit synth`` dataset: whether a part of the person
other than the arms has its centre inside one of the object's primitives
(inside-outside value below 1), and how far the recorded
``gt["scene"]["visible_fraction_human"]`` is from the share of the person
that the ground-truth records show in a depth-tested render of the scene.
Prints the scenes that fail either check, and the counts.  Then the floor:
for the objects at rest apart from their person (no support height), the
range of their lowest point's height above the floor under the person's
feet, and for seated people the range of the furniture's lowest point
against the feet and of the seat's height (the lowest point of the pelvis
and thighs; metres).
"""

import argparse
import json
from pathlib import Path

import numpy as np

from sqfit.datasets.format import read_sample
from sqfit.datasets.synth import ARM_PARTS, visible_fractions
from sqfit.evaluation.metrics import primitives
from sqfit.render import render


def inside(gt):
    """The least inside-outside value of the object at the centre of a
    part of the person that is not an arm (below 1: inside)."""
    obj = primitives(gt["object"]["primitives"])
    centres = np.array([r["translation"] for r in gt["human"]["primitives"]
                        if r["name"] not in ARM_PARTS], float)
    return min(float(o.implicit(centres).min()) for o in obj)


def seen_share(gt, camera):
    """The share of the person that the ground truth's render of the scene
    shows (the generator's own measure, on the records it wrote)."""
    human, obj = primitives(gt["human"]["primitives"]), primitives(gt["object"]["primitives"])
    models = [(1, human), (2, obj)] + ([(3, primitives(gt["furniture"]))] if gt.get("furniture") else [])
    return visible_fractions(render(models, camera).instance, human, obj, camera)[0]


def floor_heights(gt, records):
    """Heights (metres) of ``records``' surface points above the floor
    under the ground-truth person's feet, along the person's up axis."""
    import sqfit
    from sqfit.evaluation.metrics import sample_model
    from sqfit.fit.scene import floor_from_human

    h = sqfit.load_template("human")
    P = h.parameters()
    for k, v in gt["human"]["parameters"].items():
        P.set(k, v)
    p0, up = floor_from_human(P)
    return (sample_model(records, 4000, 0)[0] - p0) @ up


def floor_ranges(gts):
    """``(resting, chair, seat)``: ``(height, id)`` of the lowest points of
    the objects at rest and of the seated people's furniture, and of the
    seats."""
    import sqfit

    resting, chair, seat = [], [], []
    for gt in gts:
        if gt["scene"]["interaction"] == "apart" and sqfit.load_template(gt["category"]).data.get("support_height") is None:
            resting.append((floor_heights(gt, gt["object"]["primitives"]).min(), gt["id"]))
        if gt["scene"].get("posture") == "seated" and gt.get("furniture"):
            chair.append((floor_heights(gt, gt["furniture"]).min(), gt["id"]))
            sits = [r for r in gt["human"]["primitives"] if r["name"] in ("pelvis", "left_thigh", "right_thigh")]
            seat.append((floor_heights(gt, sits).min(), gt["id"]))
    return resting, chair, seat


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="+")
    ap.add_argument("--tolerance", type=float, default=0.1, help="visible share off by more than this is reported")
    args = ap.parse_args(argv)
    for root in args.datasets:
        n, n_inside, n_vis, gts = 0, 0, 0, []
        for d in sorted((Path(root) / "samples").iterdir()):
            gt = json.loads((d / "gt.json").read_text())
            gts.append(gt)
            smp = read_sample(d, gt["id"])
            n += 1
            low, share = inside(gt), seen_share(gt, smp.camera)
            recorded = gt["scene"]["visible_fraction_human"]
            bad_in, bad_vis = low < 1.0, abs(share - recorded) > args.tolerance
            n_inside += bad_in
            n_vis += bad_vis
            if bad_in or bad_vis:
                print(f"  {gt['id']:24s} {gt['scene']['interaction']:6s} inside-outside {low:5.2f}  "
                      f"visible recorded {recorded:.2f}, rendered {share:.2f}")
        print(f"{root}: {n} scenes, {n_inside} with the person inside the object, "
              f"{n_vis} with the visible share off by more than {args.tolerance:g}")
        for name, z in zip(("objects at rest, lowest point", "seated people's furniture, lowest point",
                            "seated people's seat (pelvis and thighs, lowest point)"), floor_ranges(gts)):
            if z:
                (lo, lo_id), (hi, hi_id) = min(z), max(z)
                print(f"  {name}: {len(z)} scenes, {lo:+.3f} ({lo_id}) to {hi:+.3f} ({hi_id}) m above the feet's floor")


if __name__ == "__main__":
    main()
