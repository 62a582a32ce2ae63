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
takes about 2 s per result; this reads only the result files.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from sqfit.evaluation.metrics import part_state_errors, rotation_error_deg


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
        errors = part_state_errors(r["object"]["part_states"], gt["part_states"], gt["joint_types"])
        move = 100.0 * float(np.linalg.norm(np.subtract(r["object"]["translation"], gt["translation"])))
        out[r["id"]] = (list(errors.values()), rotation_error_deg(r["object"]["rotation"], gt["rotation"]), move)
    failed += len(list(Path(folder).glob("*.error.json")))
    return out, failed


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("results", nargs="+")
    args = ap.parse_args()
    base = None
    print("| results | fitted | failed | part median | rot. median | flips | root offset median / mean (cm) | "
          "part better / worse (paired) | mean paired change |\n|---|---|---|---|---|---|---|---|---|")
    for folder in args.results:
        s, failed = scores(args.dataset, folder)
        parts = [e for p, _, _ in s.values() for e in p]
        rot = np.array([r for _, r, _ in s.values()])
        move = np.array([m for _, _, m in s.values()])
        paired = ""
        if base is None:
            base = s
        else:
            ids = [i for i in s if i in base and s[i][0] and base[i][0]]
            d = np.array([np.mean(s[i][0]) - np.mean(base[i][0]) for i in ids])
            paired = f"{np.mean(d < -2):.2f} / {np.mean(d > 2):.2f} | {d.mean():+.1f}"
        print(f"| {Path(folder).name} | {len(s)} | {failed} | {np.median(parts):.1f} | {np.median(rot):.1f} | "
              f"{np.mean(rot > 90):.2f} | {np.median(move):.0f} / {move.mean():.0f} | {paired or ' | '} |")


if __name__ == "__main__":
    main()
