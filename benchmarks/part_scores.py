"""Part-state and rotation errors of batch results, fast (no Chamfer), paired against the first.

    python benchmarks/part_scores.py DATASET BASELINE [RESULTS ...]

For each results folder of ``sqfit batch`` on a dataset of ``sqfit synth``:
the fitted and failed scenes, the median part-state error over every moving
part (degrees, or cm for prismatic parts), the median rotation error
(degrees), the flip rate (rotation error above 90 degrees) and the root's
offset from its true position (cm).  Each folder
after the first is also compared scene by scene with the first: the share
of scenes whose mean part error is more than 2 lower (better) or higher
(worse), and the mean change.  ``sqfit eval`` gives these and much more, but
takes about a second per result; this reads only the result files.

With ``--by-rotation``, each folder's part errors per leaf are also split by
that fit's rotation error (``ROTATION_BINS``, degrees), beside the error of
each leaf's common state (what variant rigid holds) on the same leaves:
whether the part states are wrong where the pose is.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from sqfit.evaluation.metrics import category_template, part_state_errors, pose_errors
from sqfit.templates.template import load_template

ROTATION_BINS = (0.0, 15.0, 30.0, 90.0, 180.0)


def scores(dataset, folder):
    """``{id: (part errors, rotation error)}`` of the fitted scenes, and the
    number of failed ones."""
    out, failed = {}, 0
    for f in sorted(Path(folder).glob("*.json")):
        if f.name == "batch.json" or f.name.endswith(".error.json"):
            continue
        r = json.loads(f.read_text())
        if not r.get("success"):
            failed += 1
            continue
        if r.get("object") is None:  # no object mask: nothing to score
            continue
        gt = json.loads((Path(dataset) / "samples" / r["id"] / "gt.json").read_text())["object"]
        rotation, errors = pose_errors(r["object"], gt, category_template(r["category"]))
        move = 100.0 * float(np.linalg.norm(np.subtract(r["object"]["translation"], gt["translation"])))
        out[r["id"]] = (list(errors.values()), rotation, move,
                        list(common_state_errors(r["category"], gt, errors).values()))
    failed += len(list(Path(folder).glob("*.error.json")))
    return out, failed


def common_state_errors(category, gt, errors):
    """The error of each leaf of ``errors`` held at its template's common
    state, in the units of :func:`part_state_errors`."""
    common = {p.name: p.joint.common for p in load_template(category).leaves}
    return part_state_errors({n: common[n] for n in errors}, gt["part_states"], gt["joint_types"])


def by_rotation(folder, s):
    """Print the part median per leaf of the fits in each rotation-error bin."""
    rows = [(r, e, c) for p, r, _, cs in s.values() for e, c in zip(p, cs)]
    print(f"\n{Path(folder).name}, by the fit's rotation error:\n\n"
          "| rotation error (deg) | leaves | part median / mean | common state's median / mean |\n|---|---|---|---|")
    for lo, hi in zip(ROTATION_BINS[:-1], ROTATION_BINS[1:]):
        sel = [(e, c) for r, e, c in rows if lo <= r < hi or (hi == ROTATION_BINS[-1] and r == hi)]
        if sel:
            e, c = np.array(sel).T
            print(f"| {lo:.0f} to {hi:.0f} | {len(sel)} | {np.median(e):.1f} / {e.mean():.1f} | "
                  f"{np.median(c):.1f} / {c.mean():.1f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("results", nargs="+")
    ap.add_argument("--by-rotation", action="store_true", help="also the part errors by the fit's rotation error")
    args = ap.parse_args()
    splits = []
    base = None
    print("| results | fitted | failed | part median | rot. median | flips | root offset median / mean (cm) | "
          "part better / worse (paired) | mean paired change |\n|---|---|---|---|---|---|---|---|---|")
    for folder in args.results:
        s, failed = scores(args.dataset, folder)
        splits.append((folder, s))
        parts = [e for p, *_ in s.values() for e in p]
        rot = np.array([v[1] for v in s.values()])
        move = np.array([v[2] for v in s.values()])
        paired = ""
        if base is None:
            base = s
        else:
            ids = [i for i in s if i in base and s[i][0] and base[i][0]]
            d = np.array([np.mean(s[i][0]) - np.mean(base[i][0]) for i in ids])
            paired = f"{np.mean(d < -2):.2f} / {np.mean(d > 2):.2f} | {d.mean():+.1f}"
        print(f"| {Path(folder).name} | {len(s)} | {failed} | {np.median(parts):.1f} | {np.median(rot):.1f} | "
              f"{np.mean(rot > 90):.2f} | {np.median(move):.0f} / {move.mean():.0f} | {paired or ' | '} |")
    for folder, s in splits if args.by_rotation else ():
        by_rotation(folder, s)


if __name__ == "__main__":
    main()
