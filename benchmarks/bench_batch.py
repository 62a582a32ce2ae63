"""Batch throughput: 1 and 2 local worker processes, and a Dask LocalCluster
with 2 worker processes, on the same samples; peak memory per worker.

    sqfit synth /tmp/sqfit-bench256 --per-category 2 --seed 555 --size 256 --train-fraction 0 --workers 2
    python benchmarks/bench_batch.py /tmp/sqfit-bench256

Each configuration fits every test sample into a fresh results folder
(``sqfit.cli.batch.run_batch``, the code behind ``sqfit batch``); the figures go
to docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--variant", default="full")
    ap.add_argument("--no-single", action="store_true",
                    help="skip the 1-worker run (to compare the 2-worker pool with Dask on a longer batch)")
    ap.add_argument("--no-malloc-trim", action="store_true",
                    help="start the Dask workers without the nannies' MALLOC_TRIM_THRESHOLD_=65536")
    ap.add_argument("--no-worker-profile", action="store_true",
                    help="start the Dask workers without their statistical profiler (a stack sample every 10 ms)")
    args = ap.parse_args(argv)
    import dask

    if args.no_malloc_trim:
        dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": 2**40})
    if args.no_worker_profile:
        # the workers are new processes: they read the configuration from the environment
        os.environ["DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED"] = "False"
        dask.config.set({"distributed.worker.profile.enabled": False})
    from distributed import LocalCluster

    from sqfit.cli.batch import run_batch

    tmp = Path(tempfile.mkdtemp(prefix="sqfit-bench-batch-"))
    rows = []
    try:
        configs = [("process pool, 1 worker", {"workers": 1}), ("process pool, 2 workers", {"workers": 2})]
        for name, kw in configs[1:] if args.no_single else configs:
            s = run_batch(args.dataset, tmp / name.replace(" ", "_").replace(",", ""), variant=args.variant,
                          limit=args.limit, progress=False, **kw)
            rows.append((name, s))
            print(name, s, f"peak {s.peak_rss_mb:.0f} MB", flush=True)
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster:
            s = run_batch(args.dataset, tmp / "dask", variant=args.variant, limit=args.limit, progress=False,
                          dask=cluster.scheduler_address)
        rows.append(("Dask LocalCluster, 2 workers", s))
        print(rows[-1][0], s, f"peak {s.peak_rss_mb:.0f} MB", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    one = rows[0][1]
    print()
    print("| configuration | samples | failed | wall (s) | samples / s | speed-up vs the first row | peak RSS per worker (MB) |")
    print("|---|---|---|---|---|---|---|")
    for name, s in rows:
        n = s.done + s.failed
        print(f"| {name} | {n} | {s.failed} | {s.seconds:.1f} | {n / s.seconds:.3f} | "
              f"{one.seconds / s.seconds:.2f} | {s.peak_rss_mb:.0f} |")
    pool2, dask2 = rows[-2][1], rows[-1][1]
    print(f"\nDask overhead vs the 2-worker pool: {100 * (dask2.seconds / pool2.seconds - 1):+.1f}%")


if __name__ == "__main__":
    main()
