"""Where the object's error comes from: its depth, its size, its up axis.

    python benchmarks/depth_errors.py DATASET RESULTS

For each fitted scene of a ``sqfit batch`` folder on a ``sqfit synth``
dataset: the log of fitted over true depth of the object's root and of the
person's pelvis, the log of the object's size (the cube root of its root
part's volume), the depth error a wrong size does not explain (the
difference of the two logs), and the angles (degrees) between the fitted
and the true up axes of the object's root and of the pelvis (local x of the
pelvis primitive, y of the object's root).  Prints the mean absolute values
over all scenes and by the scene's interaction, and the median up-axis
errors for the standing people whose object stands level (true object and
pelvis up within 3 degrees).
"""

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from sqfit.geometry.rotations import matrix_from_quaternion


def _part(records, name=None):
    return records[0] if name is None else next(r for r in records if r["name"] == name)


def _angle(a, b):
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


def scene_row(fit, gt):
    """The errors of one scene (a dict), from its result and gt.json."""
    fo, go = _part(fit["object"]["primitives"]), _part(gt["object"]["primitives"])
    fh, gh = _part(fit["human"]["primitives"], "pelvis"), _part(gt["human"]["primitives"], "pelvis")
    z_obj = np.log(fo["translation"][2] / go["translation"][2])
    size = np.log(np.prod(fo["size"]) / np.prod(go["size"])) / 3
    up = {k: matrix_from_quaternion(r["rotation"])[:, axis]
          for k, r, axis in (("fo", fo, 1), ("go", go, 1), ("fh", fh, 0), ("gh", gh, 0))}
    return {"object depth": abs(z_obj), "human depth": abs(np.log(fh["translation"][2] / gh["translation"][2])),
            "object size": abs(size), "depth not from size": abs(z_obj - size),
            "object up (deg)": _angle(up["fo"], up["go"]), "human up (deg)": _angle(up["fh"], up["gh"]),
            "level": _angle(up["go"], up["gh"]) < 3.0, "interaction": gt["scene"]["interaction"],
            "posture": gt["scene"]["posture"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    args = ap.parse_args(argv)
    rows = []
    for f in sorted(Path(args.results).glob("*.json")):
        fit = json.loads(f.read_text())
        gt_path = Path(args.dataset) / "samples" / f.stem / "gt.json"
        if not fit.get("success") or not fit.get("object") or not fit.get("human") or not gt_path.exists():
            continue
        rows.append(scene_row(fit, json.loads(gt_path.read_text())))
    keys = ("object depth", "human depth", "object size", "depth not from size", "object up (deg)", "human up (deg)")
    groups = defaultdict(list)
    for r in rows:
        groups["all"].append(r)
        groups[r["interaction"]].append(r)
    print("mean absolute values (depth and size: log of fitted over true)\n")
    print("| scenes | n | " + " | ".join(keys) + " |\n|---|---|" + "---|" * len(keys))
    for name, rs in groups.items():
        print(f"| {name} | {len(rs)} | " + " | ".join(f"{np.mean([r[k] for r in rs]):.3f}" for k in keys) + " |")
    level = [r for r in rows if r["level"] and r["posture"] == "standing"]
    if level:
        print(f"\nstanding people, object level ({len(level)} scenes): median up-axis error, object "
              f"{np.median([r['object up (deg)'] for r in level]):.1f} deg, person "
              f"{np.median([r['human up (deg)'] for r in level]):.1f} deg")


if __name__ == "__main__":
    main()
