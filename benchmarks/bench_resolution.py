"""Fit time against image size: the same scenes rendered at 128 and at 1024
px (and 256), fitted one after the other in one process once every stage
problem is built.  Target: 1024 px at most 1.5 times the time of 128 px.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_resolution.py
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import sqfit
from sqfit.datasets.synth import make_scene


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--categories", default="laptop,refrigerator,drawer,door")
    ap.add_argument("--sizes", default="128,256,1024")
    ap.add_argument("--seed", type=int, default=808)
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    cats = args.categories.split(",")
    times = {s: [] for s in sizes}
    for cat in cats:
        scenes = {s: make_scene(cat, 0, args.seed, s) for s in sizes}
        sc = scenes[sizes[0]]
        sqfit.fit(sc.image, sc.masks, cat, sc.keypoints, sc.camera)  # builds this category's problems
        for s in sizes:
            sc = scenes[s]
            t0 = time.perf_counter()
            r = sqfit.fit(sc.image, sc.masks, cat, sc.keypoints, sc.camera)
            times[s].append(time.perf_counter() - t0)
            print(f"{cat:14s} {s:5d} px  {times[s][-1]:6.2f} s  success={r.success}")
    base = np.median(times[sizes[0]])
    print("| image size | median s / image | vs 128 px |")
    print("|---|---|---|")
    for s in sizes:
        print(f"| {s} px | {np.median(times[s]):.2f} | {np.median(times[s]) / base:.2f} |")


if __name__ == "__main__":
    main()
