"""Human accuracy by the ground truth's posture, and the postures the fit chose.

    python benchmarks/posture_errors.py DATASET RESULTS [RESULTS ...]

For each results folder of ``sqfit batch`` on a dataset of ``sqfit synth``:
per ground-truth posture (``gt["scene"]["posture"]``: standing, squatting,
seated, kneeling), the number of fitted scenes, the median human Chamfer
in the camera frame and after alignment (cm, ``sqfit eval``'s metrics), its
ratio to the standing people's, the angle between the fitted and the true
root's up axis (the pelvis's, which the generator keeps upright: the
fitted person's floor tilts by it), its median and the share of fits 30
degrees or more off, and how often each pose-prior posture was kept
(``stages["human"]["posture"]``).  With two folders or more, also the
scenes whose kept posture differs between the first two.
"""

import argparse
import collections
import json
from pathlib import Path

import numpy as np

import sqfit
from sqfit.evaluation.metrics import aligned_chamfer_cm, chamfer_cm, height_scale
from sqfit.geometry.rotations import matrix_from_axis_angle


def up_error_deg(fitted, truth):
    """Degrees between the root's up axes of two human parameter dicts."""
    up = [matrix_from_axis_angle([p[f"rot_{a}"] for a in "xyz"])[:, 1] for p in (fitted, truth)]
    return float(np.degrees(np.arccos(np.clip(up[0] @ up[1], -1.0, 1.0))))


def _rows(ds, folder):
    rows = []
    for i in range(len(ds)):
        s = ds[i]
        f = Path(folder) / f"{s.id}.json"
        if not f.exists():
            continue
        r = json.loads(f.read_text())
        if not r.get("success") or not (r.get("human") or {}).get("primitives"):
            continue
        gh, ph = s.gt["human"]["primitives"], r["human"]["primitives"]
        scale = height_scale(s.gt)
        al = aligned_chamfer_cm({"human": ph}, {"human": gh}, scale)["human"]
        rows.append((s.gt["scene"].get("posture", "standing"), chamfer_cm(ph, gh, scale), al,
                     r["stages"]["human"].get("posture", "standing"),
                     up_error_deg(r["human"]["parameters"], s.gt["human"]["parameters"])))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results", nargs="+")
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    for folder in args.results:
        rows = _rows(ds, folder)
        by = collections.defaultdict(list)
        for r in rows:
            by[r[0]].append(r)
        base = np.median([r[1] for r in by.get("standing", [])]) if by.get("standing") else float("nan")
        print(f"\n{folder}: {len(rows)} fitted scenes\n")
        print("| posture (truth) | n | human CD median | aligned median | x standing | up axis error median (deg) "
              "| 30 deg or more | postures kept |")
        print("|---|---|---|---|---|---|---|---|")
        for name in ("standing", "squatting", "seated", "kneeling"):
            rs = by.get(name, [])
            if not rs:
                continue
            cd, al = np.median([r[1] for r in rs]), np.median([r[2] for r in rs])
            up = np.array([r[4] for r in rs])
            kept = ", ".join(f"{k} {v}" for k, v in collections.Counter(r[3] for r in rs).most_common())
            print(f"| {name} | {len(rs)} | {cd:.1f} | {al:.1f} | {cd / base:.2f} | {np.median(up):.1f} "
                  f"| {np.mean(up >= 30):.2f} | {kept} |")
    if len(args.results) >= 2:
        _changes(ds, *args.results[:2])


def _kept(folder):
    """``{id: posture kept}`` of the fitted scenes of a results folder."""
    out = {}
    for f in Path(folder).glob("*.json"):
        r = json.loads(f.read_text()) if not f.name.endswith(".error.json") and f.name != "batch.json" else {}
        if r.get("success"):
            out[r["id"]] = r["stages"]["human"].get("posture", "standing")
    return out


def _changes(ds, first, second):
    """The scenes whose kept posture differs between two results folders."""
    a, b = _kept(first), _kept(second)
    print(f"\nscenes whose posture differs ({first} | {second}):\n")
    print("| scene | posture (truth) | first | second |\n|---|---|---|---|")
    for sid in sorted(i for i in a if i in b and a[i] != b[i]):
        truth = ds.sample(sid).gt["scene"].get("posture", "standing")
        print(f"| {sid} | {truth} | {a[sid]} | {b[sid]} |")


if __name__ == "__main__":
    main()
