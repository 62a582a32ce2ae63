"""Seconds per sqfit.fit on one core.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_fit.py DATASET [--n 18]

Fits the first test scene of each category (up to --n scenes) one after the
other in one process and prints the seconds per stage and in all.
"""

import argparse
import time

import numpy as np

import sqfit


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--n", type=int, default=18)
    ap.add_argument("--variant", default="full")
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    firsts, seen = [], set()
    for i, sid in enumerate(ds.ids):
        cat = sid.rsplit("_", 1)[0]
        if cat not in seen:
            seen.add(cat)
            firsts.append(i)
    walls, stages = [], {}
    for i in firsts[: args.n]:
        s = ds[i]
        t = time.perf_counter()
        r = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera, variant=args.variant)
        walls.append(time.perf_counter() - t)
        for k, v in r.stages.items():
            stages.setdefault(k, []).append(v["seconds"])
        print(f"{s.id:22s} {walls[-1]:6.2f} s  " + "  ".join(f"{k} {v['seconds']:.2f}" for k, v in r.stages.items()))
    print(f"median {np.median(walls):.2f} s per image over {len(walls)} images ({s.image.shape[1]} px); "
          + ", ".join(f"{k} {np.median(v):.2f} s" for k, v in stages.items()))


if __name__ == "__main__":
    main()
