"""Peak memory of one process that fits a scene of every category.

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_memory.py DATASET

Fits the first test scene of each category one after the other, as a batch
worker meets them, keeping every built problem (``sqfit.fit.problem.PROBLEMS``
holds 24: the human's three stages and the 18 joint stages), and prints the
process's peak resident memory before and after.
"""

import argparse
import resource

import sqfit
from sqfit.cli.batch import sample_inputs
from sqfit.fit.problem import PROBLEMS


def peak_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    print(f"peak before fitting: {peak_mb():.0f} MB")
    seen = set()
    for i, sid in enumerate(ds.ids):
        category = sid.rsplit("_", 1)[0]
        if category in seen:
            continue
        seen.add(category)
        s = ds[i]
        masks, kp, extra = sample_inputs(s, "full")
        sqfit.fit(s.image, masks, s.category, kp, s.camera, **extra)
    print(f"peak after {len(seen)} categories, {len(PROBLEMS.items())} problems kept: {peak_mb():.0f} MB")


if __name__ == "__main__":
    main()
