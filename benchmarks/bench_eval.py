"""Seconds of scoring one result as ``sqfit eval`` does, and where they go.

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_eval.py DATASET RESULTS [--limit 36]

For the first ``--limit`` fitted results of a ``sqfit batch`` folder on a
``sqfit synth`` dataset (first one per category, then the second, ...),
:func:`sqfit.evaluation.metrics.evaluate_sample` on each in one process
(no cache), timed; then, on the same results, the two parts of the camera
frame Chamfer distances timed alone: sampling the fitted and the true
surfaces (``metrics.surface_points``, 100,000 points per model) and the
nearest-neighbour queries (``metrics.nearest_distances``).  Prints the
median and mean seconds per result of each.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

import sqfit
from sqfit.evaluation import metrics


def _results(dataset, folder, limit):
    """``(sample, result dict)`` of up to ``limit`` fitted results, taken
    round-robin over the categories."""
    ds = sqfit.datasets.load(dataset, "test")
    by_cat = {}
    for i in ds.ids:
        f = Path(folder) / f"{i}.json"
        if f.exists():
            r = json.loads(f.read_text())
            if r.get("success") and r.get("human") and r.get("object"):
                by_cat.setdefault(r["category"], []).append((i, r))
    order = [x for k in range(max(map(len, by_cat.values()), default=0))
             for rows in by_cat.values() if k < len(rows) for x in [rows[k]]]
    return [(ds.sample(i), r) for i, r in order[:limit]]


def _timed(fn, items):
    out = []
    for it in items:
        metrics._surface_points.cache_clear()
        t = time.perf_counter()
        fn(*it)
        out.append(time.perf_counter() - t)
    return np.array(out)


def _sampling(s, r):
    for key in ("human", "object"):
        metrics.surface_points(r[key]["primitives"]), metrics.surface_points(s.gt[key]["primitives"])


def _queries(s, r):
    for key in ("human", "object"):
        qa, da = metrics.surface_points(r[key]["primitives"])
        qb, db = metrics.surface_points(s.gt[key]["primitives"])
        t = time.perf_counter()
        metrics.nearest_distances(db, qa), metrics.nearest_distances(da, qb)
        _queries.seconds += time.perf_counter() - t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    ap.add_argument("--limit", type=int, default=36)
    args = ap.parse_args(argv)
    items = _results(args.dataset, args.results, args.limit)
    whole = _timed(lambda s, r: metrics.evaluate_sample(r, s.gt), items)
    sampling = _timed(_sampling, items)
    queries = []
    for it in items:
        _queries.seconds = 0.0
        _queries(*it)
        queries.append(_queries.seconds)
    print(f"{len(items)} results of {args.results}\n")
    print("| part | median s / result | mean |\n|---|---|---|")
    for name, t in (("evaluate_sample (all metrics)", whole), ("surface sampling, 4 models", sampling),
                    ("nearest-neighbour queries, 4 directions", np.array(queries))):
        print(f"| {name} | {np.median(t):.3f} | {t.mean():.3f} |")


if __name__ == "__main__":
    main()
