"""The built stage problems: size, SX instructions and Jacobian time.

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_problems.py DATASET [--category drawer] [--option NAME=VALUE]

Fits one scene of ``--category`` (which builds the human stages and that
category's joint stage), then for each built problem prints its residuals x
variables, the seconds its build took (the symbolic terms, the Jacobian and
the compiled functions), the SX instructions of its Jacobian function, and the time of one
Jacobian evaluation written straight into numpy (``DenseEvaluator``, what a
fit uses) and returned as a CasADi DM converted with ``np.asarray``.
``--option human_coverage=0`` (say) builds the problems without a term.
"""

import argparse
import time

import numpy as np

import sqfit
from sqfit.cli.batch import sample_inputs
from sqfit.fit.problem import PROBLEMS, LeastSquares


def _ms(call, seconds=1.0):
    call()
    t, n = time.perf_counter(), 0
    while time.perf_counter() - t < seconds:
        call()
        n += 1
    return 1000.0 * (time.perf_counter() - t) / n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--category", default="drawer")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE")
    args = ap.parse_args(argv)
    kw = {k: float(v) for k, v in (o.split("=", 1) for o in args.option)}
    ds = sqfit.datasets.load(args.dataset, "test")
    s = ds[next(i for i, sid in enumerate(ds.ids) if sid.rsplit("_", 1)[0] == args.category)]
    masks, kp, extra = sample_inputs(s, "full")
    PROBLEMS.clear()
    solved = {}  # id of a built problem -> (a bound copy, the point of its last solve)
    solve = LeastSquares.solve

    def recording(self, x0, lo, hi, max_nfev=60):
        x, info = solve(self, x0, lo, hi, max_nfev)
        solved[id(self.fJ)] = (self, x)
        return x, info

    LeastSquares.solve = recording
    sqfit.fit(s.image, masks, s.category, kp, s.camera, **extra, **kw)
    LeastSquares.solve = solve
    print(f"problems built for {s.id}" + (f" with {args.option}" if args.option else ""))
    print("| problem | residuals x variables | build (s) | graph Jacobian SX instructions | ms, whole Jacobian "
          "| ms, graph part into numpy | ms, graph part as DM + np.asarray |")
    print("|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    for key, prob in PROBLEMS.items():
        f = prob.fJ.f
        a = [0.1 * rng.random(f.size1_in(i)) for i in range(f.n_in())]
        name = key[0] if key[0].startswith("human") else f"{key[0]} ({s.category})"
        bound, x = solved[id(prob.fJ)]
        whole = _ms(lambda: bound.jacobian(x + 1e-9 * rng.random(len(x))))  # a new point: lookups and z too
        print(f"| {name} | {prob.n_res} x {f.size1_in(0)} | {PROBLEMS.build_seconds[key]:.2f} | {f.n_instructions():,} | "
              f"{whole:.2f} | {_ms(lambda: prob.fJ(*a)):.2f} | {_ms(lambda: np.asarray(f(*a))):.2f} |")

if __name__ == "__main__":
    main()
