"""Bytes and seconds of reading back a built problem's serialised CasADi
functions, against the seconds its build took.

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_serialise.py DATASET [--category laptop]

Fits one scene of ``--category`` (which builds the human stages and that
category's joint stage), then for each built problem serialises every
compiled function it holds (the graph's residuals and Jacobian, the
projections and their Jacobian, the pointwise blocks' mapped functions),
reads each back with ``casadi.Function.deserialize``, and prints the bytes,
the read seconds and the build seconds.  A disk cache of built problems
would pay only where reading beats building.
"""

import argparse
import time

import casadi as ca

import sqfit
from sqfit.cli.batch import sample_inputs
from sqfit.fit.problem import PROBLEMS


def functions(prob):
    """The compiled CasADi functions of a built problem."""
    fs = [prob.fr.f, prob.fJ.f] + ([prob.fz.f] if hasattr(prob, "fz") else [])
    for _, c in prob._pointwise:
        fs += [c.value.f, c.grad.f, c.rows.f] + ([c.uv.f] if c.uv is not None else [])
    return fs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--category", default="laptop")
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    s = ds[next(i for i, sid in enumerate(ds.ids) if sid.rsplit("_", 1)[0] == args.category)]
    masks, kp, extra = sample_inputs(s, "full")
    PROBLEMS.clear()
    sqfit.fit(s.image, masks, s.category, kp, s.camera, **extra)
    print(f"problems built for {s.id}\n\n| problem | serialised MB | read (s) | build (s) |\n|---|---|---|---|")
    for key, prob in PROBLEMS.items():
        size, read = 0, 0.0
        for f in functions(prob):
            b = f.serialize()
            size += len(b)
            t = time.perf_counter()
            ca.Function.deserialize(b)
            read += time.perf_counter() - t
        print(f"| {key[0]} | {size / 1e6:.1f} | {read:.3f} | {PROBLEMS.build_seconds[key]:.3f} |")


if __name__ == "__main__":
    main()
