"""Seconds per sqfit.fit on one core, with and without building problems.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_fit.py DATASET [--per-category 2] \
        [--option NAME=VALUE ...]

Fits the first ``--per-category`` test scenes of each category one after the
other in one process and prints the seconds per stage and in all.  A fit that
had to build a stage problem (the first of the process for the human stages,
the first of each category for the joint stage: see docs/fitting.md) is
counted apart from the fits that reused built problems, the steady state of
a batch.
"""

import argparse
import json
import time

import numpy as np

import sqfit
from sqfit.cli.batch import sample_inputs
from sqfit.fit.problem import PROBLEMS


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--per-category", type=int, default=2)
    ap.add_argument("--variant", default="full")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="a fit option (JSON value), e.g. 'postures=[\"standing\"]'")
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    options = {k: json.loads(v) for k, v in (o.split("=", 1) for o in args.option)}
    count, chosen = {}, []
    for i, sid in enumerate(ds.ids):
        cat = sid.rsplit("_", 1)[0]
        if count.get(cat, 0) < args.per_category:
            count[cat] = count.get(cat, 0) + 1
            chosen.append(i)
    walls = {"built": [], "reused": []}
    stages = {}
    for i in chosen:
        s = ds[i]
        masks, kp, kw = sample_inputs(s, args.variant)
        misses = PROBLEMS.misses
        t = time.perf_counter()
        r = sqfit.fit(s.image, masks, s.category, kp, s.camera, variant=args.variant, **kw, **options)
        wall = time.perf_counter() - t
        kind = "built" if PROBLEMS.misses > misses else "reused"
        walls[kind].append(wall)
        ran = {k: v["seconds"] for k, v in r.stages.items() if "seconds" in v}  # upright: recorded, not always run
        if kind == "reused":
            for k, v in ran.items():
                stages.setdefault(k, []).append(v)
        print(f"{s.id:22s} {wall:6.2f} s  {kind:6s}  " + "  ".join(f"{k} {v:.2f}" for k, v in ran.items()))
    every = walls["built"] + walls["reused"]
    print(f"{len(every)} fits at {s.image.shape[1]} px: median {np.median(every):.2f} s per image")
    for kind, w in walls.items():
        if w:
            print(f"  {kind:6s} problems: {len(w):3d} fits, median {np.median(w):.2f} s")
    print("  stages of the fits that reused problems (median s): "
          + ", ".join(f"{k} {np.median(v):.2f}" for k, v in stages.items()))


if __name__ == "__main__":
    main()
