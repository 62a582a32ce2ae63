"""Silhouette agreement of the fast renderer with the exact one.

    python benchmarks/fast_vs_exact.py [--scenes 12]

The scenes of tests/test_render.py (a human beside a random object in a
random state, random view, perturbed pose, 256 x 256); prints the IoU of the
whole silhouette and of each instance.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_render import iou, random_scene  # noqa: E402

from sqfit.render import render, render_masks  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=12)
    args = ap.parse_args(argv)
    union, inst = [], []
    for seed in range(args.scenes):
        models, cam = random_scene(np.random.default_rng(seed), 256)
        ex, fa = render(models, cam), render_masks(models, cam)
        union.append(iou(ex.instance > 0, fa["human"] | fa["object"]))
        inst += [iou(ex.mask(k), fa[k]) for k in ("human", "object") if ex.mask(k).sum() > 500]
    print(f"silhouette IoU over {args.scenes} scenes: median {np.median(union):.3f}, min {np.min(union):.3f}; "
          f"per instance: median {np.median(inst):.3f}, min {np.min(inst):.3f}")


if __name__ == "__main__":
    main()
