"""``sqfit`` subcommands.  Heavy imports happen inside each command so that
``sqfit --help`` stays instant."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

log = logging.getLogger("sqfit")


def _cmd_demo(args) -> int:
    from ..demo import run_demo

    out = run_demo(Path(args.out), size=args.size)
    for p in out:
        print(p)
    return 0


def _cmd_convert(args) -> int:
    import json

    from ..convert import urdf_to_template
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

    from ..demo import render_template_picture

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


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    p = argparse.ArgumentParser(prog="sqfit", description="Superquadric human-object reconstruction.")
    p.add_argument("--version", action="version", version=f"sqfit {__version__}")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    d = sub.add_parser("demo", help="run the main job on the embedded sample")
    d.add_argument("--out", default="sqfit-demo", help="output folder (default: %(default)s)")
    d.add_argument("--size", type=int, default=None, help="height of each picture in pixels (default: the sample's)")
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
    s.set_defaults(func=_cmd_synth, needs_parser=True)

    r = sub.add_parser("render", help="render a template (a category or 'human') to a PNG")
    r.add_argument("template")
    r.add_argument("--out", required=True, help="PNG to write")
    r.add_argument("--size", type=int, default=256)
    r.set_defaults(func=_cmd_render)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    size = getattr(args, "size", None)
    if size is not None and size < 16:
        parser.error("--size must be at least 16")
    try:
        if getattr(args, "needs_parser", False):
            return int(args.func(args, parser) or 0)
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"sqfit {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
