"""Fit a dataset's test split with several variants and tabulate the paper's
metrics (docs/results.md is written from this script's output).

    sqfit synth /tmp/sqfit-eval --per-category 10 --seed 4242 --train-fraction 0 --workers 2
    python benchmarks/fit_eval.py /tmp/sqfit-eval --out /tmp/sqfit-eval-results --workers 2 \\
        --variants full,mask_only,rigid --markdown /tmp/results-main.md
    python benchmarks/fit_eval.py /tmp/sqfit-eval --out /tmp/sqfit-eval-results --workers 2 \\
        --variants no_iuv,no_hoi,obj_kp,oracle_parts --per-category 5 --markdown /tmp/results-ablation.md

Each result is written to OUT/<variant>/<id>.json with its metrics (an
existing one is reused, so an interrupted run resumes).  Seed 4242 was not
used while developing sqfit (development used the embedded sample, seed 7,
and the HOI statistics' training scenes, seed 1234).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # one thread per worker process

import argparse
import json
import multiprocessing as mp
import os
import time
from pathlib import Path

import numpy as np

OBJ_KP_SIGMA_PX = 3.0  # simulated object keypoint detector noise at 256 px
OBJ_KP_OUTLIERS = 0.1


def object_keypoints(sample, rng):
    """Noisy 2D projections of the GT object part centres (the obj_kp variant)."""
    cen = np.asarray([r["translation"] for r in sample.gt["object"]["primitives"]])
    uv = sample.camera.project(cen)
    s = max(sample.camera.width, sample.camera.height) / 256.0
    uv = uv + rng.normal(0, OBJ_KP_SIGMA_PX * s, uv.shape)
    out = rng.random(len(uv)) < OBJ_KP_OUTLIERS
    uv[out] += rng.normal(0, 20 * s, (out.sum(), 2))
    return np.c_[uv, np.ones(len(uv))]


def run_one(args):
    dataset, idx, variant, out = args
    import sqfit
    from sqfit import metrics

    path = Path(out) / variant / f"{idx}.json"
    if path.exists():
        try:
            return json.loads(path.read_text())["metrics"]
        except (json.JSONDecodeError, KeyError):
            pass
    ds = sqfit.datasets.load(dataset, "test")
    s = ds[ds.ids.index(idx)]
    masks = {k: m for k, m in s.masks.items() if m.any()}  # an empty detection is no detection
    kw = {}
    if variant == "oracle_parts":
        masks["parts"] = s.part_masks("object")
    if variant == "obj_kp":
        kw["object_keypoints"] = object_keypoints(s, np.random.default_rng(abs(hash(idx)) % 2**32))
    t0 = time.perf_counter()
    kp = s.keypoints if np.any(s.keypoints[:, 2] > 0) else None
    try:
        r = sqfit.fit(s.image, masks, s.category, kp, s.camera, variant=variant, id=s.id, **kw)
    except ValueError as exc:  # nothing usable observed: recorded as a failure
        r = sqfit.FitResult(category=s.category, variant=variant, id=s.id, success=False, message=str(exc))
    wall = time.perf_counter() - t0
    d = r.to_dict()
    ok = r.success and r.object is not None
    row = metrics.evaluate_sample(d, s.gt) if ok else {"id": s.id, "category": s.category}
    if not ok and r.success:
        r.success, r.message = False, "no object fitted"
    row = {k: (float(v) if isinstance(v, (np.floating, float)) else v) for k, v in row.items()}
    row.update(success=r.success, seconds=wall)
    d["metrics"] = row
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(d))
    os.replace(tmp, path)
    return row


def tables(rows_by_variant):
    from sqfit import metrics

    out = {}
    for v, rows in rows_by_variant.items():
        ok = [r for r in rows if r.get("success")]
        summ = metrics.summarise(ok)
        summ["failed"] = len(rows) - len(ok)
        summ["median_seconds"] = float(np.median([r["seconds"] for r in rows]))
        out[v] = summ
    return out


def markdown(summaries, command):
    """Variant comparison (means over categories and medians over samples) and
    per-category tables."""
    from sqfit import metrics

    cols = ("human_chamfer_cm", "object_chamfer_cm", "human_chamfer_aligned_cm", "object_chamfer_aligned_cm",
            "rotation_error_deg", "flip", "part_state_error", "translation_error_cm")
    f = lambda x: "" if x is None else f"{x:.2f}"  # noqa: E731
    lines = [f"Command: `{command}`", ""]
    for stat in ("mean", "median"):
        what = "mean over categories of per-category means" if stat == "mean" else "median over all samples"
        lines += [f"**{stat}** ({what}; flip is a rate)", "",
                  "| variant | n | failed | " + " | ".join(metrics._HEAD[c] for c in cols) + " | s / image (median) |",
                  "|---|---|---|" + "---|" * (len(cols) + 1)]
        for v, s in summaries.items():
            m = s[stat]
            lines.append(f"| {v} | {s['mean']['n']} | {s['failed']} | " + " | ".join(f(m[c]) for c in cols)
                         + f" | {s['median_seconds']:.2f} |")
        lines.append("")
    for v, s in summaries.items():
        lines += [f"### {v}: per category (means)", "", metrics.format_table(s, "md", cols)]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--out", required=True)
    ap.add_argument("--variants", default="full,mask_only,rigid")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--per-category", type=int, default=None, help="only the first K test samples per category")
    ap.add_argument("--markdown", default=None)
    args = ap.parse_args(argv)
    import sqfit

    ds = sqfit.datasets.load(args.dataset, "test")
    ids = list(ds.ids)
    if args.per_category:
        seen = {}
        ids = [i for i in ids if seen.setdefault(i.rsplit("_", 1)[0], []).append(i) or
               len(seen[i.rsplit("_", 1)[0]]) <= args.per_category]
    variants = args.variants.split(",")
    tasks = [(args.dataset, i, v, args.out) for v in variants for i in ids]
    rows = {v: [] for v in variants}
    t0 = time.perf_counter()
    from tqdm import tqdm

    with mp.get_context("fork").Pool(args.workers) as pool:
        for (d, i, v, o), row in zip(tasks, tqdm(pool.imap(run_one, tasks), total=len(tasks))):
            rows[v].append(row)
    summ = tables(rows)
    cmd = "python benchmarks/fit_eval.py " + " ".join(argv or __import__("sys").argv[1:])
    md = markdown(summ, cmd)
    print(md)
    print(f"wall {time.perf_counter() - t0:.0f} s")
    if args.markdown:
        Path(args.markdown).write_text(md)
    Path(args.out, "summary.json").write_text(json.dumps(summ, indent=1))


if __name__ == "__main__":
    main()
