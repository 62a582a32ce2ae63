"""How well the posterior's walkers mix on one scene of the embedded sample.

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/posterior_mixing.py drawer_0003 nsteps=400 [NAME=VALUE ...]

Fits the scene, samples its posterior (seed 0) with the given sampler
settings (``nsteps``, ``nwalkers`` and any SamplerSettings field, values as
JSON), and prints the seconds, the modes, and the heaviest mode's smallest
effective sample size and largest R-hat (sqfit.posterior.posterior.chain_diagnostics), and emcee's
longest autocorrelation time.
"""

import json
import sys
import time

import sqfit
from sqfit.datasets.sample import sample_path


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    sid, pairs = argv[0], argv[1:]
    kw = {k: json.loads(v) for k, v in (p.split("=", 1) for p in pairs)}
    test = sqfit.datasets.load(sample_path(), "test")
    s = test[test.ids.index(sid)]
    r = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera)
    t = time.perf_counter()
    post = sqfit.sample(r, rng=0, **kw)
    m = post.mode_chains[0]
    print(f"{sid} {' '.join(pairs)}: {time.perf_counter() - t:.1f} s, {len(post.weights)} mode(s), "
          f"heaviest mode's smallest ESS {m.ess.min():.0f}, largest R-hat {m.rhat.max():.2f}, "
          f"emcee's longest autocorrelation time {m.autocorr.max():.1f} steps")


if __name__ == "__main__":
    main()
