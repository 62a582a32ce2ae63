"""Seconds per sqfit.sample on one core, and the effective sample sizes.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_posterior.py DATASET [--per-category 1]

Fits the first ``--per-category`` test scenes of each category, then samples
each fit's posterior with the default settings, and prints per scene the
sampler's seconds (the fit not counted), its modes, the smallest effective
sample size over the parameters (summed over the modes) and the smallest of
the heaviest mode's own, the largest R-hat, the ESS that emcee's
autocorrelation time would give, and the flip probability.
"""

import argparse
import time

import numpy as np

import sqfit
from sqfit.cli.batch import sample_inputs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--per-category", type=int, default=1)
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    count, secs, ess, ess_best, rhat = {}, [], [], [], []
    for i, sid in enumerate(ds.ids):
        cat = sid.rsplit("_", 1)[0]
        if count.get(cat, 0) >= args.per_category:
            continue
        count[cat] = count.get(cat, 0) + 1
        s = ds[i]
        masks, kp, kw = sample_inputs(s, "full")
        r = sqfit.fit(s.image, masks, s.category, kp, s.camera, **kw)
        if not r.success or r.object is None:
            print(f"{sid:22s} fit failed: {r.message}")
            continue
        t = time.perf_counter()
        post = sqfit.sample(r, rng=0)
        secs.append(time.perf_counter() - t)
        ess.append(min(post.ess.values()))
        ess_best.append(float(post.mode_chains[0].ess.min()))
        tau_ess = float(min(np.sum([m.chain.shape[0] * m.chain.shape[1] / np.maximum(m.autocorr, 1) for m in
                                    post.mode_chains], axis=0)))
        rhat.append(max(post.rhat.values()))
        print(f"{sid:22s} {secs[-1]:6.2f} s  {len(post.weights)} mode(s) (dropped {post.info['dropped_modes']})  "
              f"ESS min {ess[-1]:7.1f}  heaviest mode's {ess_best[-1]:7.1f}  R-hat max {rhat[-1]:.2f}  "
              f"(emcee's tau: ESS {tau_ess:7.1f})  flip p {post.flip_probability:.3f}")
    print(f"{len(secs)} posteriors at {s.image.shape[1]} px: median {np.median(secs):.2f} s, max {np.max(secs):.2f} s; "
          f"smallest ESS median {np.median(ess):.0f}, min {np.min(ess):.0f}; ESS >= 200 in "
          f"{np.mean(np.array(ess) >= 200):.0%} of them; R-hat max median {np.median(rhat):.2f}")


if __name__ == "__main__":
    main()
