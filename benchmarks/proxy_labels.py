"""How well part labels agree with the true part masks: the fitted pose's own layout against the IUV proxy's.

    python benchmarks/proxy_labels.py DATASET RESULTS [--erode PX] [--worst K] [--compare FOLDER ...]

For every fitted scene of RESULTS (``sqfit batch`` on a dataset of ``sqfit
synth``) whose object has more than one part: the share of the object's
visible pixels (observed object mask and a true part) whose label is the true
part's, for

- ``rendered``: the part layout the fitted object renders (the hypothesis the
  proxy is seeded from);
- ``proxy (sobel)``: :func:`sqfit.observe.maps.iuv_proxy_labels` seeded by
  that layout on the Sobel edge strength, as variant iuv computes it;
- ``proxy (dark lines)``: the same watershed on
  :func:`sqfit.observe.maps.dark_line_strength` (the gaps between parts).

It also prints how well the one figure the fit can see,
:func:`sqfit.observe.maps.proxy_agreement` (the share of the rendered
layout the Sobel proxy keeps, what the parts' evidence gate thresholds),
follows the rendered layout's agreement with the truth: their correlation
over the scenes.

The figures say whether the proxy's segmentation carries information that
the hypothesis does not; they are label agreements, not fit errors.  With
``--compare``, the scenes are split into bands of the Sobel proxy's
agreement, and each band gets the mean part-state error of a scene (as
``benchmarks/part_scores.py`` scores it) of every compared results folder,
over the scenes that all of them fitted.
"""

import argparse
from pathlib import Path

import numpy as np
from part_scores import scores

from sqfit.datasets.format import read_sample
from sqfit.evaluation.report import read_results
from sqfit.fit.result import FitResult
from sqfit.observe.maps import dark_line_strength, image_edges, iuv_proxy_labels, proxy_agreement
from sqfit.render.fast import render_labels

COLUMNS = ("rendered", "proxy (sobel)", "proxy (dark lines)")
BANDS = ((0.0, 0.8), (0.8, 0.95), (0.95, 1.01))


def agreements(sample, result, erode_px=3):
    """The three label agreements of one scene and its
    :func:`~sqfit.observe.maps.proxy_agreement`, or None when it has one
    part or fewer than 50 scored pixels."""
    names = list(sample.gt["iuv_index"]["object"])
    if len(names) < 2:
        return None
    truth = np.zeros(sample.masks["object"].shape, int)
    for i, (name, mask) in enumerate(sample.part_masks().items()):
        truth[mask] = names.index(name) + 1
    scored = sample.masks["object"] & (truth > 0)
    if scored.sum() < 50:
        return None
    layout = render_labels([(2, [result.object.primitives[n] for n in names])], sample.camera)
    kernel = 2 * round(5 * max(sample.image.shape[:2]) / 256 / 2 - 0.5) + 1
    mask = sample.masks["object"]
    edges = image_edges(sample.image)
    labels = [layout, iuv_proxy_labels(edges, mask, layout, erode_px),
              iuv_proxy_labels(dark_line_strength(sample.image, kernel), mask, layout, erode_px)]
    seen = proxy_agreement(edges, mask, layout, erode_px)
    return [float(np.mean(lab[scored] == truth[scored])) for lab in labels] + [seen]


def compare(dataset, rows, folders):
    """Print the mean part error per scene of each of ``folders`` in each
    band of the Sobel proxy's agreement (``rows``: ``{id: agreements}``)."""
    errors = [{k: float(np.mean(v[0])) for k, v in scores(dataset, f)[0].items() if v[0]} for f in folders]
    ids = [k for k in rows if all(k in e for e in errors)]
    print(f"\nmean part error of a scene by the proxy's agreement ({len(ids)} scenes fitted by all)\n\n| agreement "
          "| scenes | " + " | ".join(Path(f).name for f in folders) + " |\n|---|---|" + "---|" * len(folders))
    for lo, hi in BANDS:
        band = [k for k in ids if lo <= rows[k][1] < hi]
        if band:
            print(f"| [{lo:g}, {min(hi, 1):g}{']' if hi > 1 else ')'} | {len(band)} | "
                  + " | ".join(f"{np.mean([e[k] for k in band]):.1f}" for e in errors) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    ap.add_argument("--erode", type=int, default=3, help="the seeds' erosion, pixels (the fit's proxy_erode_px)")
    ap.add_argument("--compare", nargs="+", default=[], help="results folders whose part errors to show by band")
    ap.add_argument("--worst", type=int, default=5, help="list the K scenes where the proxy loses most")
    args = ap.parse_args()
    rows = {}
    for rec in read_results(args.results):
        d = rec["data"]
        if rec["ok"] and d.get("success") and d.get("object"):
            a = agreements(read_sample(Path(args.dataset) / "samples" / d["id"]), FitResult.from_dict(d),
                           args.erode)
            if a is not None and a[-1] is not None:
                rows[d["id"]] = a
    if not rows:
        raise SystemExit(f"no fitted scene with a multi-part object in {args.results}")
    a = np.array(list(rows.values()))
    print(f"{len(rows)} scenes with more than one part\n\n| labels | mean agreement | median | "
          "better than rendered (> 0.01) | worse |\n|---|---|---|---|---|")
    for j, name in enumerate(COLUMNS):
        better, worse = (a[:, j] > a[:, 0] + 0.01).mean(), (a[:, j] < a[:, 0] - 0.01).mean()
        print(f"| {name} | {a[:, j].mean():.3f} | {np.median(a[:, j]):.3f} | "
              + (f"{better:.2f} | {worse:.2f} |" if j else " |  |"))
    print(f"\nthe proxy's agreement with the rendered layout (what the fit sees): mean {a[:, 3].mean():.3f}; "
          f"its correlation with the rendered layout's agreement with the truth {np.corrcoef(a[:, 3], a[:, 0])[0, 1]:.2f}")
    print("\nwhere the Sobel proxy loses most against the rendered layout:")
    for sid in sorted(rows, key=lambda k: rows[k][1] - rows[k][0])[: args.worst]:
        print(f"  {sid}: " + ", ".join(f"{n} {v:.2f}" for n, v in zip(COLUMNS, rows[sid])))
    if args.compare:
        compare(args.dataset, rows, args.compare)


if __name__ == "__main__":
    main()
