"""Render timings at 256 x 256 on one core.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_render.py

Scenes: a human beside each of a few object categories, framed so that the
pair fills most of the image (the framing the synthetic benchmark uses).
Prints the median and 90th percentile over repeats for the exact renderer
(RGB, depth, instance, part and UV maps) and the fast silhouette renderer.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sqfit import Camera
from sqfit.render.pictures import scene_params
from sqfit.render import render, render_labels, scene_arrays


def scenes(cats, size):
    cam = Camera.default(size, size)
    out = []
    for i, cat in enumerate(cats):
        (o, po), (h, ph) = scene_params(cat, azimuth=25 + 40 * i, elevation=15, zoom=1.8)
        out.append(({"human": h.pose(ph), "object": o.pose(po)}, cam))
    return out


def timeit(fn, repeats):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return np.median(ts), np.percentile(ts, 90)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    cats = ["refrigerator", "laptop", "door", "washing_machine", "storage"]
    sc = scenes(cats, args.size)
    print(f"{'scene':18s} {'fg px':>7s} {'exact med':>10s} {'p90':>8s} {'fast med':>9s} {'p90':>8s}")
    all_exact, all_fast = [], []
    for cat, (models, cam) in zip(cats, sc):
        arrays = scene_arrays(models)
        fg = int((render(models, cam).instance > 0).sum())
        e = timeit(lambda: render(models, cam), args.repeats)
        f = timeit(lambda: render_labels(arrays, cam), 50 * args.repeats)
        all_exact.append(e[0])
        all_fast.append(f[0])
        print(f"{cat:18s} {fg:7d} {e[0]:9.3f}s {e[1]:7.3f}s {1e3 * f[0]:7.2f}ms {1e3 * f[1]:6.2f}ms")
    print(f"median over scenes: exact {np.median(all_exact):.3f} s, fast {1e3 * np.median(all_fast):.2f} ms "
          f"({len(sc)} scenes, {args.repeats} repeats)")


if __name__ == "__main__":
    main()
