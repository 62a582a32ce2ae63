"""Wall seconds of ``sqfit fit`` on one image in a fresh process.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_cold.py DATASET [--repeat 3]

Runs ``sqfit fit`` (the command a user types, start-up, reading, the fit,
the JSON, the GLB and the overlay PNG included) on the first test scene of
each of a few categories, ``--repeat`` times each, every run in a new
process, and prints the wall time of each and their median.  Each run
builds the stage problems it needs: a process starts with none.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--categories", default="laptop,drawer,refrigerator")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--variant", default="full")
    args = ap.parse_args(argv)
    root = Path(args.dataset) / "samples"
    walls = []
    print("| scene | runs (s) |\n|---|---|")
    for cat in args.categories.split(","):
        d = sorted(root.glob(f"{cat}_*"))[0]
        runs = []
        for _ in range(args.repeat):
            with tempfile.TemporaryDirectory() as out:
                cmd = [sys.executable, "-m", "sqfit", "-q", "fit", str(d / "image.png"), "--category", cat,
                       "--human-mask", str(d / "human_mask.png"), "--object-mask", str(d / "object_mask.png"),
                       "--keypoints", str(d / "keypoints.json"), "--camera", str(d / "camera.json"),
                       "--variant", args.variant, "--out", out]
                t = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True)
                runs.append(time.perf_counter() - t)
        walls += runs
        print(f"| {d.name} | {', '.join(f'{r:.2f}' for r in runs)} |")
    print(f"\nmedian {statistics.median(walls):.2f} s over {len(walls)} runs")


if __name__ == "__main__":
    main()
