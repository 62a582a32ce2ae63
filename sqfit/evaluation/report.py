"""Evaluation reports of batch results (``sqfit eval``).

A results folder written by :func:`sqfit.batch.run_batch` holds one
``<id>.json`` per fitted sample and one ``<id>.error.json`` per failure.
:func:`evaluate` scores each result against the dataset's gt.json with
:func:`sqfit.metrics.evaluate_sample`; :func:`format_report` turns the rows
into tables (markdown, CSV or JSON), one per variant and a comparison of the
variants; :func:`make_plots` draws per-category errors, error against object
visibility and grids of the best and worst fits.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from . import metrics
from ..datasets.format import BATCH_FILE, ERROR, RESULT, Dataset, read_json

log = logging.getLogger(__name__)

COMPARE = ("human_chamfer_cm", "object_chamfer_cm", "human_chamfer_aligned_cm", "object_chamfer_aligned_cm",
           "rotation_error_deg", "flip", "part_state_error", "translation_error_cm", "human_mask_iou",
           "object_mask_iou", "contact_accuracy", "hands_clear")


def read_results(folder) -> list:
    """The records of a results folder: ``{"id", "variant", "ok", "data"}``
    with ``data`` the result (ok) or the error record."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"RESULTS folder {folder} does not exist")
    meta = {}
    if (folder / BATCH_FILE).exists():
        meta = json.loads((folder / BATCH_FILE).read_text())
    recs = {}
    for p in sorted(folder.glob(f"*{RESULT}")):
        if p.name == BATCH_FILE:
            continue
        try:
            d = json.loads(p.read_text())
        except (ValueError, UnicodeDecodeError):
            log.warning("%s is not valid JSON; skipped", p)
            continue
        if p.name.endswith(ERROR):
            sid = p.name[: -len(ERROR)]
            if sid in recs:  # a success written after an old error counts
                continue
            recs[sid] = {"id": sid, "variant": meta.get("variant") or d.get("result", {}).get("variant", "?"),
                         "ok": False, "data": d}
        else:
            sid = p.name[: -len(RESULT)]
            recs[sid] = {"id": sid, "variant": d.get("variant") or meta.get("variant", "?"), "ok": True, "data": d}
    return list(recs.values())


CACHE = ".eval-cache"  # per-sample metrics, keyed by the result's and the GT's bytes and SCORES
SCORES = "6"  # the version of what a row holds: change it when the scoring changes


def _score(task):
    """Metrics of one result against its GT (a worker function), with the
    mask IoU of each fitted model against the sample's own masks; a result
    with a posterior also gets its calibration row (``posterior``)."""
    from ..datasets.format import read_sample
    from ..geometry.camera import Camera
    from ..posterior import calibration

    result_path, gt_path, n_points = task
    pred, gt = json.loads(Path(result_path).read_text()), json.loads(Path(gt_path).read_text())
    row = metrics.evaluate_sample(pred, gt, n=n_points)
    smp = read_sample(Path(gt_path).parent, gt.get("id"))
    camera = Camera.from_dict(pred["camera"]) if pred.get("camera") else smp.camera
    row.update(metrics.fit_mask_iou(pred, smp.masks, camera))
    if pred.get("posterior"):
        row["posterior"] = calibration.score(pred["posterior"], gt)
    return row


def _scores(tasks, workers, progress=False):
    """``evaluate_sample`` rows for ``tasks`` (result path, GT path, points),
    from the cache in the result's folder when the files are unchanged,
    else computed (in a process pool when ``workers`` > 1) and cached."""
    import hashlib

    from ..datasets.format import write_json

    keys, rows, todo = [], [None] * len(tasks), []
    for k, (rp, gp, n) in enumerate(tasks):
        key = hashlib.sha1(Path(rp).read_bytes() + Path(gp).read_bytes() + f"{n}/{SCORES}".encode()).hexdigest()
        cache = Path(rp).parent / CACHE / (Path(rp).stem + ".json")
        keys.append((key, cache))
        try:
            c = json.loads(cache.read_text())
            if c.get("key") == key:
                rows[k] = c["row"]
                continue
        except (OSError, ValueError):
            pass
        todo.append(k)
    from tqdm import tqdm

    bar = tqdm(total=len(todo), disable=not progress or not todo, unit="result", desc="sqfit eval")

    def store(k, row):  # cached as soon as computed: an interrupted eval keeps its work
        rows[k] = row
        bar.update()
        key, cache = keys[k]
        try:
            cache.parent.mkdir(exist_ok=True)
            write_json(cache, {"key": key, "row": row})
        except OSError:  # a read-only results folder: no cache, same numbers
            pass

    # one sample's results side by side, so that a worker samples its
    # ground truth's surfaces once for every folder (metrics.surface_points)
    todo.sort(key=lambda k: str(tasks[k][1]))
    if workers > 1 and len(todo) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        per_sample = max(1, round(len(todo) / len({str(tasks[k][1]) for k in todo})))
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            for k, row in zip(todo, pool.map(_score, [tasks[k] for k in todo], chunksize=per_sample)):
                store(k, row)
    else:
        for k in todo:
            store(k, _score(tasks[k]))
    bar.close()
    return rows


def evaluate(folders, dataset, split="test", n_points=metrics.CHAMFER_POINTS, common=False, workers=None,
             progress=False, fitted_by_all=False) -> dict:
    """Score the results in ``folders`` against ``dataset``.  Returns
    ``{label: rows}``; a label is the variant, with the folder name added when
    two folders hold the same variant.  A row has the metrics of
    :func:`sqfit.metrics.evaluate_sample` (None for a failed sample) and
    ``success``, ``seconds``, ``visible_fraction_object``, ``message``.
    ``common``: keep only the samples that every label has (a result or a
    failure), so that variants run on different subsets compare like with
    like.  ``fitted_by_all``: keep only the samples that every label fitted,
    so that a failure of one variant does not leave out of its means a
    sample the others fit badly."""
    import os

    ds = Dataset(dataset, split)
    known = set(ds.ids)
    records, seen_variants = [], {}
    for folder in folders:
        for r in read_results(folder):
            seen_variants.setdefault(r["variant"], set()).add(str(folder))
            if r["id"] not in known:
                log.warning("%s: %s is not in the %s split of %s; skipped", folder, r["id"], split, dataset)
                continue
            records.append((folder, r))
    scored = [(folder, r) for folder, r in records if r["ok"]]
    rows_ok = _scores([(Path(folder) / f"{r['id']}{RESULT}", ds.root / "samples" / r["id"] / "gt.json", n_points)
                       for folder, r in scored], workers or os.cpu_count() or 1, progress)
    by_id = {(str(folder), r["id"]): row for (folder, r), row in zip(scored, rows_ok)}
    by_label = {}
    for folder, r in records:
        label = r["variant"] if len(seen_variants[r["variant"]]) == 1 else f"{r['variant']} ({Path(folder).name})"
        gt = read_json(r["id"], ds.root / "samples" / r["id"] / "gt.json")
        d = r["data"]
        if r["ok"]:
            row = dict(by_id[(str(folder), r["id"])])
            row["message"] = d.get("message", "")
        else:
            row = {m: None for m in metrics.METRICS}
            row.update(id=r["id"], category=gt["category"], message=d.get("message", ""))
        row["success"] = r["ok"]
        row["seconds"] = float((d.get("run") or {}).get("seconds", d.get("seconds", 0.0)) or 0.0)
        row["visible_fraction_object"] = gt.get("scene", {}).get("visible_fraction_object")
        row["folder"] = str(folder)
        by_label.setdefault(label, []).append(row)
    if (common or fitted_by_all) and by_label:
        shared = set.intersection(*({r["id"] for r in rows if r["success"] or not fitted_by_all}
                                    for rows in by_label.values()))
        by_label = {k: [r for r in rows if r["id"] in shared] for k, rows in by_label.items()}
    for label, rows in by_label.items():
        rows.sort(key=lambda r: r["id"])
        missing = len(known) - len(rows)
        if missing:
            log.warning("%s: %d of the %d samples of the split have no result", label, missing, len(known))
    return by_label


def summaries(rows_by_label) -> dict:
    """Per label: :func:`sqfit.metrics.summarise` of the successful rows plus
    ``failed``, ``samples`` and ``median_seconds``."""
    out = {}
    for label, rows in rows_by_label.items():
        ok = [r for r in rows if r["success"]]
        s = metrics.summarise(ok) if ok else {"categories": {}, "mean": {"n": 0}, "median": {"n": 0}}
        s["samples"] = len(rows)
        s["failed"] = len(rows) - len(ok)
        secs = [r["seconds"] for r in rows if r["seconds"] > 0]
        s["median_seconds"] = float(np.median(secs)) if secs else None
        out[label] = s
    return out


def _f(v):
    return "" if v is None else f"{v:.2f}"


def format_report(rows_by_label, fmt="md") -> str:
    """The report as markdown (a comparison of the variants, means over
    categories and medians over samples, then one per-category table per
    variant), CSV (one row per variant and category, then the means) or JSON
    (the summaries and the per-sample rows)."""
    summ = summaries(rows_by_label)
    if fmt == "json":
        return json.dumps({"summaries": summ, "samples": rows_by_label}, indent=1, default=float)
    if fmt == "csv":
        cols = metrics.METRICS
        lines = [",".join(["variant", "category", "n", *cols])]
        for label, s in summ.items():
            for cat, v in [*s["categories"].items(), ("mean", s["mean"]), ("median", s["median"])]:
                lines.append(",".join([label, cat, str(v["n"]), *(_f(v.get(c)) for c in cols)]))
        return "\n".join(lines) + "\n"
    if fmt != "md":
        raise ValueError(f"format must be md, csv or json, got {fmt!r}")
    lines = []
    for stat in ("mean", "median"):
        what = "mean over categories of the per-category means" if stat == "mean" else "median over all samples"
        lines += [f"**{stat}** ({what}; flip is a rate; Chamfer and translation in cm, rotation and revolute "
                  "part error in degrees, prismatic part error in cm)", "",
                  "| variant | fitted | failed | " + " | ".join(metrics._HEAD[c] for c in COMPARE)
                  + " | s / image (median) |",
                  "|---|---|---|" + "---|" * (len(COMPARE) + 1)]
        for label, s in summ.items():
            m = s[stat]
            lines.append(f"| {label} | {m['n']} | {s['failed']} | " + " | ".join(_f(m.get(c)) for c in COMPARE)
                         + f" | {_f(s['median_seconds'])} |")
        lines.append("")
    lines += _joint_type_section(rows_by_label)
    lines += _calibration_sections(rows_by_label)
    for label, s in summ.items():
        if s["categories"]:
            lines += [f"### {label}: per category (means)", "", metrics.format_table(s, "md", COMPARE)]
        fails = [r for r in rows_by_label[label] if not r["success"]]
        if fails:
            lines += [f"Failed samples of {label}:", ""]
            lines += [f"- {r['id']}: {r['message']}" for r in fails]
            lines.append("")
    return "\n".join(lines) + "\n"


def joint_type_errors(rows):
    """``{joint type: [per-leaf part-state errors]}`` of the successful rows
    (degrees for revolute joints, cm for prismatic ones; the leaves' joint
    types from their category's template)."""
    from ..templates.template import load_template

    out = {}
    for r in rows:
        if not r["success"]:
            continue
        for leaf, err in (r.get("part_state_errors") or {}).items():
            kind = load_template(r["category"]).part(leaf).joint.type
            out.setdefault(kind, []).append(float(err))
    return out


def _joint_type_section(rows_by_label):
    per = {label: joint_type_errors(rows) for label, rows in rows_by_label.items()}
    kinds = sorted({k for v in per.values() for k in v})
    if not kinds:
        return []
    unit = {"revolute": "deg", "prismatic": "cm"}
    lines = ["**part-state error by joint type** (every leaf of every fitted sample)", "",
             "| variant | " + " | ".join(f"{k}: leaves | median ({unit.get(k, '')}) | mean" for k in kinds) + " |",
             "|---|" + "---|---|---|" * len(kinds)]
    for label, errs in per.items():
        cells = [f"{len(errs[k])} | {np.median(errs[k]):.2f} | {np.mean(errs[k]):.2f}" if errs.get(k) else " | | "
                 for k in kinds]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines + [""]


def calibration_rows(rows):
    """The posterior calibration rows of successful fits that have one."""
    return [r["posterior"] for r in rows if r["success"] and r.get("posterior")]


def _calibration_sections(rows_by_label):
    from ..posterior import calibration

    lines = []
    for label, rows in rows_by_label.items():
        cal = calibration_rows(rows)
        if cal:
            lines += [f"### {label}: posterior calibration ({len(cal)} sampled fits)", "",
                      "How often the truth lies inside the posterior's central 50% and 90% intervals "
                      "(every parameter of the group in every fit):", "",
                      calibration.format_summary(calibration.summarise(cal))]
    return lines


# --------------------------------------------------------------------------
# plots
def make_plots(rows_by_label, dataset, out_dir, split="test", n_best=4) -> list:
    """Write per_category.png, visibility.png and one overlays_<variant>.png
    (the ``n_best`` best and worst fits by object Chamfer) into ``out_dir``;
    returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [_per_category_plot(summaries(rows_by_label), out_dir, plt),
             _visibility_plot(rows_by_label, out_dir, plt)]
    p = _reliability_plot(rows_by_label, out_dir, plt)
    if p is not None:
        paths.append(p)
    ds = Dataset(dataset, split)
    for label in rows_by_label:
        rows = sorted((r for r in rows_by_label[label] if r["success"] and r["object_chamfer_cm"] is not None),
                      key=lambda r: r["object_chamfer_cm"])
        if not rows:
            continue
        k = min(n_best, max(1, len(rows) // 2))
        best, worst = rows[:k], (rows[-k:][::-1] if len(rows) > k else [])
        p = out_dir / f"overlays_{_safe(label)}.png"
        _overlay_grid(best, worst, ds, p, plt, label)
        paths.append(p)
    return paths


def _per_category_plot(summ, out_dir, plt):
    """per_category.png: four metrics per category, a bar per label."""
    labels = list(summ)
    cats = sorted({c for s in summ.values() for c in s["categories"]})
    panels = (("object_chamfer_cm", "object Chamfer (cm)"), ("human_chamfer_cm", "human Chamfer (cm)"),
              ("rotation_error_deg", "object rotation error (deg)"), ("part_state_error", "part-state error"))
    fig, axes = plt.subplots(len(panels), 1, figsize=(max(8, 0.6 * len(cats) + 2), 3 * len(panels)), sharex=True)
    width = 0.8 / max(1, len(labels))
    x = np.arange(len(cats))
    for ax, (m, title) in zip(np.atleast_1d(axes), panels):
        for k, label in enumerate(labels):
            vals = [summ[label]["categories"].get(c, {}).get(m) for c in cats]
            ax.bar(x + k * width, [np.nan if v is None else v for v in vals], width, label=label)
        ax.set_ylabel(title)
        ax.grid(axis="y", alpha=0.3)
    ax.set_xticks(x + 0.4 - width / 2, cats, rotation=60, ha="right")
    np.atleast_1d(axes)[0].legend(fontsize="small")
    fig.tight_layout()
    p = out_dir / "per_category.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p


def _visibility_plot(rows_by_label, out_dir, plt):
    """visibility.png: object Chamfer and rotation error against the
    object's visible fraction, a colour per label."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for label in rows_by_label:
        rows = [r for r in rows_by_label[label] if r["success"] and r["visible_fraction_object"] is not None]
        vis = [r["visible_fraction_object"] for r in rows]
        for ax, m in zip(axes, ("object_chamfer_cm", "rotation_error_deg")):
            ax.scatter(vis, [r[m] if r[m] is not None else np.nan for r in rows], s=12, alpha=0.7, label=label)
    for ax, t in zip(axes, ("object Chamfer (cm)", "object rotation error (deg)")):
        ax.set_xlabel("visible fraction of the object's surface samples")
        ax.set_ylabel(t)
        ax.set_yscale("symlog", linthresh=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="small")
    fig.tight_layout()
    p = out_dir / "visibility.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p


def _reliability_plot(rows_by_label, out_dir, plt):
    """reliability.png: the flip probability's reliability diagram per
    label with a sampled posterior (None when no label has one)."""
    from ..posterior import calibration

    cals = {k: calibration_rows(v) for k, v in rows_by_label.items()}
    cals = {k: v for k, v in cals.items() if v}
    if not cals:
        return None
    fig, ax = plt.subplots(figsize=(4.8, 4.5))
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="calibrated")
    for label, cal in cals.items():
        s = calibration.summarise(cal)["flip"]
        b = np.array(s["reliability"])
        ax.scatter(b[:, 0], b[:, 1], s=12 + 4 * b[:, 2], alpha=0.8, label=f"{label} (ECE {s['ece']:.2f})")
        ax.plot(b[:, 0], b[:, 1], alpha=0.6)
    ax.set_xlabel("flip probability (binned)")
    ax.set_ylabel("fraction of fits flipped")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize="small")
    ax.set_title("posterior flip probability: reliability")
    fig.tight_layout()
    p = out_dir / "reliability.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p


def _safe(label):
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label)


def _overlay_grid(best, worst, ds, path, plt, label):
    n = max(len(best), len(worst))
    # one fit a row (the fit over the image, from the side, from above, above the truth's same three):
    # best left, worst right
    fig, axes = plt.subplots(n, 2, figsize=(15, 5.2 * n + 0.6), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for (col, rows) in ((0, best), (1, worst)):
        for k, r in enumerate(rows):
            _overlay_cell(axes[k, col], r, ds)
    axes[0, 0].set_title("best\n" + axes[0, 0].get_title(), fontsize=9)
    axes[0, 1].set_title("worst\n" + axes[0, 1].get_title(), fontsize=9)
    fig.suptitle(f"{label}: best and worst fits by object Chamfer, each above its ground truth")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _overlay_cell(ax, r, ds):
    """One fit's three panels above its ground truth's
    (:func:`~sqfit.render.pictures.against_truth`), titled with its id and
    object Chamfer."""
    from ..datasets.format import read_sample
    from ..fit.result import FitResult
    from ..render.pictures import against_truth

    smp = read_sample(ds.root / "samples" / r["id"], r["id"])
    d = json.loads((Path(r["folder"]) / f"{r['id']}{RESULT}").read_text())
    res = FitResult.from_dict(d)
    res.camera = res.camera or smp.camera
    truth = {k: smp.gt[k]["primitives"] for k in ("human", "object") if (smp.gt.get(k) or {}).get("primitives")}
    ax.imshow(against_truth(res.overlay(smp.image), smp.image, smp.camera, truth, up=res.up))
    ax.set_title(f"{r['id']}: object CD {r['object_chamfer_cm']:.1f} cm", fontsize=9)


# --------------------------------------------------------------------------
# results without ground truth (a photo folder)
def fit_table(folders, dataset, category=None) -> list:
    """Per-sample rows of results that have no ground truth to score:
    ``id``, ``folder``, ``success``, ``seconds``, ``human_mask_iou``,
    ``object_mask_iou`` (how well each fit explains its own masks) and
    ``message``."""
    from ..datasets.format import load

    ds = load(dataset, "test", category)
    rows = []
    for folder in folders:
        for r in read_results(folder):
            d = r["data"]
            row = {"id": r["id"], "folder": str(folder), "success": r["ok"],
                   "seconds": float((d.get("run") or {}).get("seconds", d.get("seconds", 0.0)) or 0.0),
                   "human_mask_iou": None, "object_mask_iou": None, "message": d.get("message", "")}
            if r["ok"] and r["id"] in ds.ids:
                s = ds.sample(r["id"])
                row.update(metrics.fit_mask_iou(d, s.masks, s.camera))
            rows.append(row)
    return sorted(rows, key=lambda r: (r["folder"], r["id"]))


def format_fit_table(rows, fmt="md") -> str:
    """:func:`fit_table` rows as markdown, CSV or JSON."""
    cols = ("id", "success", "seconds", "human_mask_iou", "object_mask_iou", "message")
    if fmt == "json":
        return json.dumps(rows, indent=1) + "\n"
    cell = lambda v: "" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))  # noqa: E731
    if fmt == "csv":
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(cols)
        for r in rows:
            w.writerow([cell(r[c]) for c in cols])
        return buf.getvalue()
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"
