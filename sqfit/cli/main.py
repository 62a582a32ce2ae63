"""``sqfit`` subcommands.  Heavy imports happen inside each command so that
``sqfit --help`` stays instant."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

log = logging.getLogger("sqfit")


def _cmd_demo(args) -> int:
    from .demo import run_demo

    paths, table = run_demo(Path(args.out), size=args.size)
    print(table)
    for p in paths:
        print(p)
    return 0


def _cmd_convert(args) -> int:
    import json

    from ..templates.convert import urdf_to_template
    from ..templates.template import Template

    src = Path(args.model)
    if not src.exists():
        print(f"sqfit convert: error: MODEL {src} does not exist", file=sys.stderr)
        return 2
    if src.suffix.lower() != ".urdf":
        print(f"sqfit convert: error: MODEL must be a .urdf file, got {src.name}", file=sys.stderr)
        return 2
    up = [float(v) for v in args.up.split(",")]
    front = [float(v) for v in args.front.split(",")]
    data = urdf_to_template(src, name=args.name, up=up, front=front)
    Template(data)  # validates
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1) + "\n")
    for p in data["parts"]:
        log.info("%s: fit rms %.4f m", p["name"], p["fit_rms"])
    print(out)
    return 0


def _cmd_render(args) -> int:
    import cv2

    from ..render.pictures import render_template_picture

    img = render_template_picture(args.template, size=args.size)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), img[:, :, ::-1])
    print(out)
    return 0


def _cmd_synth(args, parser) -> int:
    from ..datasets.synth import synthesize

    if args.per_category < 1:
        parser.error("--per-category must be >= 1")
    if args.seed < 0:
        parser.error("--seed must be >= 0")
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    if not 0.0 <= args.train_fraction <= 1.0:
        parser.error("--train-fraction must lie in [0, 1]")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".sqfit-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        parser.error(f"OUT {out} is not writable: {exc}")
    if (out / "dataset.json").exists() and not args.overwrite:
        parser.error(f"OUT {out} already holds a dataset; add --overwrite to replace it")
    cats = args.categories.split(",") if args.categories else None
    meta = synthesize(out, args.per_category, args.seed, size=args.size, workers=args.workers,
                      overwrite=args.overwrite, train_fraction=args.train_fraction, categories=cats,
                      progress=not args.quiet)
    t = meta["timing"]
    print(f"{meta['total']} scenes in {t['wall_seconds']:.1f} s with {t['workers']} worker(s) "
          f"({meta['total'] / t['wall_seconds']:.2f} scenes/s) -> {out}")
    return 0


def parse_pairs(items, parser, flag) -> dict:
    """``NAME=VALUE`` strings as a dict (VALUE read as JSON or a Python
    literal when it parses, else as a string)."""
    import ast
    import json

    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            parser.error(f"{flag} must be NAME=VALUE, got {item!r}")
        try:
            out[name] = json.loads(value)
        except ValueError:
            try:
                out[name] = ast.literal_eval(value)
            except (ValueError, SyntaxError):
                out[name] = value
    return out


def _fit_options(args, parser) -> dict:
    """``--option NAME=VALUE`` pairs as keyword options of sqfit.fit (VALUE
    read as JSON or a Python literal when it parses, else as a string);
    unknown names and values of the wrong type are usage errors."""
    from ..fit.options import FitOptions

    opts = parse_pairs(args.option, parser, "--option")
    try:
        FitOptions().with_overrides(**opts)
    except (ValueError, TypeError) as exc:
        parser.error(f"--option: {exc}")
    return opts


def _posterior_options(args, parser):
    """None without ``--posterior``; else the :func:`sqfit.sample` keywords
    of the ``--posterior-option NAME=VALUE`` pairs (sampler settings, or
    nwalkers, nsteps, human), checked."""
    from dataclasses import fields

    from ..posterior.settings import SamplerSettings

    if not args.posterior:
        if args.posterior_option:
            parser.error("--posterior-option needs --posterior")
        return None
    kw = parse_pairs(args.posterior_option, parser, "--posterior-option")
    own = {"nwalkers": int, "nsteps": int, "human": bool}
    for name in set(kw) & set(own):
        if type(kw[name]) is not own[name]:
            parser.error(f"--posterior-option {name} must be {own[name].__name__}, got {kw[name]!r}")
    settings = {k: v for k, v in kw.items() if k not in own}
    bad = set(settings) - {f.name for f in fields(SamplerSettings)}
    if bad:
        parser.error(f"--posterior-option: unknown {sorted(bad)}; settings: nwalkers, nsteps, human, "
                     + ", ".join(f.name for f in fields(SamplerSettings)))
    try:
        SamplerSettings().with_overrides(**settings)
    except ValueError as exc:
        parser.error(f"--posterior-option: {exc}")
    return kw


def _cmd_batch(args, parser) -> int:
    import signal

    from .batch import check_results_folder, existing_results, run_batch
    from ..datasets.format import load
    from ..fit.options import VARIANTS

    if args.variant not in VARIANTS:
        parser.error(f"--variant must be one of {', '.join(VARIANTS)}, got {args.variant!r}")
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be >= 1")
    if args.limit is not None and args.limit < 1:
        parser.error("--limit must be >= 1")
    if args.per_category is not None and args.per_category < 1:
        parser.error("--per-category must be >= 1")
    try:
        load(args.dataset, args.split, args.category)
    except (FileNotFoundError, ValueError) as exc:  # DatasetError is a ValueError
        parser.error(f"DATASET: {exc}")
    try:
        out = check_results_folder(args.out)
    except OSError as exc:
        parser.error(f"--out {args.out} is not writable: {exc}")
    if existing_results(out) and not args.resume:
        parser.error(f"--out {out} already holds results; add --resume to complete them, or choose another folder")

    options = _fit_options(args, parser)
    posterior = _posterior_options(args, parser)

    def on_term(signum, frame):
        raise KeyboardInterrupt  # finished results are written, then the batch stops

    signal.signal(signal.SIGTERM, on_term)
    summary = run_batch(args.dataset, out, split=args.split, variant=args.variant, workers=args.workers,
                        limit=args.limit, per_category=args.per_category, resume=args.resume, dask=args.dask,
                        glb=args.glb, overlays=args.overlays, category=args.category, progress=not args.quiet,
                        options=options, posterior=posterior)
    print(summary)
    for sid, msg in summary.failures[:20]:
        print(f"  failed {sid}: {msg}", file=sys.stderr)
    if len(summary.failures) > 20:
        print(f"  ... and {len(summary.failures) - 20} more (see the *.error.json files)", file=sys.stderr)
    if summary.interrupted:
        return 130
    return 1 if summary.failed else 0


def _cmd_eval(args, parser) -> int:
    import json

    from .batch import BATCH_FILE
    from ..datasets.format import load
    from ..datasets.photos import PhotoFolder
    from ..evaluation.report import evaluate, format_report, make_plots

    for r in args.results:
        if not Path(r).is_dir():
            parser.error(f"RESULTS folder {r} does not exist")
    dataset, category = args.dataset, args.category
    if dataset is None:  # the dataset the (first) batch fitted
        meta = Path(args.results[0], BATCH_FILE)
        if not meta.exists():
            parser.error("--dataset is needed: RESULTS holds no batch.json naming its dataset")
        meta = json.loads(meta.read_text())
        dataset, category = meta["dataset"], category or meta.get("category")
    try:
        ds = load(dataset, args.split, category)
    except (FileNotFoundError, ValueError) as exc:  # DatasetError is a ValueError
        parser.error(f"--dataset: {exc}")
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be >= 1")
    if isinstance(ds, PhotoFolder):
        return _eval_without_truth(args, dataset, category)
    rows = evaluate(args.results, dataset, args.split, common=args.common, workers=args.workers,
                    progress=not args.quiet, fitted_by_all=args.fitted_by_all)
    if not rows:
        parser.error("no results found in " + ", ".join(args.results))
    text = format_report(rows, args.format)
    if args.output:
        Path(args.output).write_text(text)
        log.info("report written to %s", args.output)
    else:
        sys.stdout.write(text)
    if args.plots:
        for p in make_plots(rows, dataset, args.plots, args.split):
            log.info("wrote %s", p)
    return 0


def _eval_without_truth(args, dataset, category) -> int:
    """sqfit eval of a photo folder: nothing to score, the per-sample table."""
    from ..evaluation.report import fit_table, format_fit_table

    print(f"sqfit eval: {dataset} has no ground truth (a photo folder): there is nothing to score. "
          "The table lists each fit's success, seconds and how well it explains its own masks (IoU).",
          file=sys.stderr)
    text = format_fit_table(fit_table(args.results, dataset, category), args.format)
    if args.output:
        Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def _cmd_fit(args, parser) -> int:
    import cv2

    from ..fit import fit
    from ..fit.options import VARIANTS
    from ..observe.readers import read_image, read_mask_image

    if args.variant not in VARIANTS:
        parser.error(f"--variant must be one of {', '.join(VARIANTS)}, got {args.variant!r}")
    if args.human_mask is None and args.object_mask is None:
        parser.error("give --human-mask, --object-mask or both")
    options = _fit_options(args, parser)
    posterior = _posterior_options(args, parser)
    image = read_image(args.image, "IMAGE")
    masks = {}
    if args.human_mask:
        masks["human"] = read_mask_image(args.human_mask)
    if args.object_mask:
        masks["object"] = read_mask_image(args.object_mask)
    res = fit(image, masks, args.category, args.keypoints, args.camera, variant=args.variant,
              id=Path(args.image).stem, **options)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(args.image).stem
    if posterior is not None and res.success and res.object is not None:
        from ..posterior import sample

        post = sample(res, rng=0, **posterior)
        cv2.imwrite(str(out / f"{stem}_modes.png"), post.draw()[:, :, ::-1])
        log.info("posterior: %s", post)
    res.to_json(out / f"{stem}.json")
    written = [out / f"{stem}.json"] + ([out / f"{stem}_modes.png"] if res.posterior is not None else [])
    if res.success:
        written.append(res.export(out / f"{stem}.glb"))
        cv2.imwrite(str(out / f"{stem}_overlay.png"), res.overlay()[:, :, ::-1])
        written.append(out / f"{stem}_overlay.png")
    for p in written:
        print(p)
    if not res.success:
        print(f"sqfit fit: the fit failed: {res.message}", file=sys.stderr)
        return 1
    log.info("%s", res)
    return 0


def _cmd_train_regressor(args, parser) -> int:
    import shlex
    import time

    from ..datasets import load
    from ..regressor.prediction import SHIPPED_MODEL
    from ..regressor.training import train

    if args.seed < 0:
        parser.error("--seed must be >= 0")
    out = Path(args.out) if args.out else SHIPPED_MODEL
    dataset = load(args.dataset, args.split)
    command = "sqfit " + " ".join(shlex.quote(a) for a in args.argv)
    t0 = time.perf_counter()
    model = train(dataset, seed=args.seed, command=command)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)
    print(f"{model.meta['samples']} samples in {time.perf_counter() - t0:.1f} s -> {out} "
          f"({out.stat().st_size / 1e6:.2f} MB)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    p = argparse.ArgumentParser(prog="sqfit", description="Superquadric human-object reconstruction.")
    p.add_argument("--version", action="version", version=f"sqfit {__version__}")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors, no progress bar")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    # the same flags after the subcommand (sqfit batch ... --quiet)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="only warnings and errors, no progress bar")
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS, help="debug logging")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    _add = sub.add_parser
    sub.add_parser = lambda *a, **k: _add(*a, parents=[common], **k)
    sub.required = True
    _add_data_commands(sub)
    _add_fit_commands(sub)
    return p


def _add_data_commands(sub):
    """demo, convert, synth and render."""
    d = sub.add_parser("demo", help="run the main job on the embedded sample")
    d.add_argument("--out", default="sqfit-demo", help="output folder (default: %(default)s)")
    d.add_argument("--size", type=int, default=None, help="height of each panel in pixels, at least 256 (default: 256)")
    d.set_defaults(func=_cmd_demo)

    c = sub.add_parser("convert", help="convert a URDF (one mesh per link) to a sqfit template")
    c.add_argument("model", metavar="MODEL", help="path to MODEL.urdf")
    c.add_argument("--out", required=True, help="TEMPLATE.json to write")
    c.add_argument("--name", default=None, help="template name (default: the URDF robot name)")
    c.add_argument("--up", default="0,1,0", help="URDF up direction, e.g. 0,0,1 (default: %(default)s)")
    c.add_argument("--front", default="0,0,1", help="URDF front direction (default: %(default)s)")
    c.set_defaults(func=_cmd_convert)

    s = sub.add_parser("synth", help="generate a P3HAOI-style synthetic dataset")
    s.add_argument("out", metavar="OUT", help="dataset folder to write")
    s.add_argument("--per-category", type=int, required=True, help="scenes per category")
    s.add_argument("--seed", type=int, required=True, help="random seed (>= 0)")
    s.add_argument("--size", type=int, default=256, help="image size in pixels (default: %(default)s)")
    s.add_argument("--workers", type=int, default=1, help="worker processes (default: %(default)s)")
    s.add_argument("--train-fraction", type=float, default=0.7, help="train share per category (default: %(default)s)")
    s.add_argument("--categories", default=None, help="comma-separated subset of categories")
    s.add_argument("--overwrite", action="store_true", help="replace a dataset already in OUT")
    s.set_defaults(func=_cmd_synth, parser=s)

    r = sub.add_parser("render", help="render a template (a category or 'human') to a PNG")
    r.add_argument("template")
    r.add_argument("--out", required=True, help="PNG to write")
    r.add_argument("--size", type=int, default=256)
    r.set_defaults(func=_cmd_render)


def _add_fit_commands(sub):
    """batch, eval, fit and train-regressor."""
    for add in (_add_batch, _add_eval, _add_fit, _add_train_regressor):
        add(sub)


def _add_tuning(p, example):
    """The options a fit takes from the command line: fit options and
    weights, and the posterior's sampler (``example``: a --option example)."""
    p.add_argument("--option", action="append", metavar="NAME=VALUE",
                   help=f"a fit option or weight (docs/fitting.md), e.g. {example}; repeatable")
    p.add_argument("--posterior", action="store_true",
                   help="also sample the pose posterior (sqfit.sample): modes, flip probability, intervals")
    p.add_argument("--posterior-option", action="append", metavar="NAME=VALUE",
                   help="a sampler setting (docs/posterior.md), e.g. nsteps=200; repeatable")


def _add_batch(sub):
    b = sub.add_parser("batch", help="fit a dataset split: one result file per sample, resumable",
                       description="Fit every sample of a split.  Each result is written atomically to "
                                   "RESULTS/<id>.json, a failure to RESULTS/<id>.error.json; --resume "
                                   "completes an interrupted batch.  Exit code 1 when a sample failed, "
                                   "130 when interrupted.")
    b.add_argument("dataset", metavar="DATASET",
                   help="a sqfit dataset folder (sqfit synth) or a photo folder (images/, masks/, keypoints/, ...)")
    b.add_argument("--split", default="test", choices=("train", "test"), help="(default: %(default)s)")
    b.add_argument("--out", required=True, metavar="RESULTS", help="results folder")
    b.add_argument("--variant", default="full", help="fit variant (default: %(default)s)")
    b.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    b.add_argument("--limit", type=int, default=None, metavar="K", help="only the first K samples")
    b.add_argument("--per-category", type=int, default=None, metavar="K",
                   help="only the first K samples of each category")
    b.add_argument("--resume", action="store_true", help="skip samples whose result is complete")
    b.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="fit on a Dask distributed scheduler, e.g. tcp://10.0.0.1:8786, instead of locally")
    b.add_argument("--glb", action="store_true", help="also write RESULTS/<id>.glb")
    b.add_argument("--overlays", action="store_true",
                   help="also write RESULTS/<id>.png: the fit over the image, from the side and from above")
    b.add_argument("--category", default=None,
                   help="the category of every photo of a photo folder (else its categories.csv)")
    _add_tuning(b, "yaw_hypotheses=12")
    b.set_defaults(func=_cmd_batch, parser=b)


def _add_eval(sub):
    e = sub.add_parser("eval", help="score batch results against the dataset's ground truth",
                       description="Tables of the benchmark metrics per category and as means, one per "
                                   "variant found in RESULTS (several folders are compared side by side).")
    e.add_argument("results", metavar="RESULTS", nargs="+", help="results folder(s) of sqfit batch")
    e.add_argument("--dataset", default=None, help="dataset folder (default: the one the batch fitted)")
    e.add_argument("--split", default="test", choices=("train", "test"), help="(default: %(default)s)")
    e.add_argument("--category", default=None, help="a photo folder's category (as given to sqfit batch)")
    e.add_argument("--format", default="md", choices=("md", "csv", "json"), help="(default: %(default)s)")
    e.add_argument("--output", default=None, help="write the report to this file instead of stdout")
    e.add_argument("--plots", default=None, metavar="DIR", help="write matplotlib plots into DIR")
    e.add_argument("--workers", type=int, default=None,
                   help="processes computing the metrics (default: all cores; results are cached in RESULTS/.eval-cache)")
    e.add_argument("--common", action="store_true",
                   help="only the samples every variant has a result or failure for (compare like with like)")
    e.add_argument("--fitted-by-all", action="store_true",
                   help="only the samples every variant fitted (a failure leaves the sample out of every variant)")
    e.set_defaults(func=_cmd_eval, parser=e)


def _add_fit(sub):
    f = sub.add_parser("fit", help="fit one image; writes the result JSON, a GLB and an overlay PNG")
    f.add_argument("image", metavar="IMAGE")
    f.add_argument("--human-mask", default=None, metavar="M", help="human mask image (nonzero = human)")
    f.add_argument("--object-mask", default=None, metavar="M", help="object mask image")
    f.add_argument("--category", required=True, help="object category (see sqfit.categories())")
    f.add_argument("--keypoints", default=None, metavar="K", help="COCO / OpenPose keypoint JSON")
    f.add_argument("--camera", default=None, metavar="J", help="camera JSON with K, width, height")
    f.add_argument("--variant", default="full", help="fit variant (default: %(default)s)")
    f.add_argument("--out", required=True, metavar="DIR", help="output folder")
    _add_tuning(f, "hoi=0.5")
    f.set_defaults(func=_cmd_fit, parser=f)


def _add_train_regressor(sub):
    t = sub.add_parser("train-regressor", help="train the feature regressor on a dataset split",
                       description="Train the regressor (docs/regressor.md) on every sample of a split with "
                                   "ground truth; the model records this command.")
    t.add_argument("dataset", metavar="DATASET", help="a sqfit dataset folder (sqfit synth)")
    t.add_argument("--split", default="train", choices=("train", "test"), help="(default: %(default)s)")
    t.add_argument("--out", default=None, metavar="MODEL",
                   help="model file to write (default: the model shipped in the package)")
    t.add_argument("--seed", type=int, default=0, help="seed of the held-out fifth that picks the penalties")
    t.set_defaults(func=_cmd_train_regressor, parser=t)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    level = logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    size = getattr(args, "size", None)
    if size is not None and size < 16:
        parser.error("--size must be at least 16")
    try:
        if getattr(args, "parser", None) is not None:
            return int(args.func(args, args.parser) or 0)
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"sqfit {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
