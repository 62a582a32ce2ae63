"""What sets the fitted object's distance from the camera.

    python benchmarks/object_distance.py DATASET RESULTS [--scan] [--limit N]

Scaled about the camera's centre (every translation and size times ``k``),
an object keeps its silhouette exactly: the image cannot tell its distance,
only its size can, and whatever ties it to the person.

From RESULTS (a ``sqfit batch`` folder of DATASET's test split), for every
fitted scene: the object Chamfer as fitted; with the fitted object scaled
until its centre is at the true distance (what the fit would score with the
distance right); and scaled until its distance over the true one is the
fitted person's (the object placed right relative to the person).  Means
and medians, cm.  For the objects that stand on the person's floor, also
the |log k| error of the distance as fitted and of the one that puts the
object on the floor through the fitted person's lowest point, with the
true up axis.

``--scan`` also fits each scene's person and searches its object again
(:func:`sqfit.fit.human.fit_human`, :func:`sqfit.fit.object.fit_object`, the
default options) and scans ``k`` of the search's solution over
``exp(-0.5 .. 0.5)``: the image terms' change along it, and for each of the
search's priors, the ``k`` it prefers alone against the ``k`` that puts the
object at its true distance (mean and median ``|log k|`` error), and the
same for the search's whole loss and for the size prior alone.
"""

import argparse
import json
from pathlib import Path

import numpy as np

import sqfit
from sqfit.evaluation.metrics import chamfer_cm, height_scale, surface_points, transform_records
from sqfit.fit.terms.priors import stands_on_floor
from sqfit.geometry.rotations import matrix_from_axis_angle

#: The scale factors ``k`` the scan tries.
KS = np.exp(np.linspace(-0.5, 0.5, 101))


def centre(records):
    return np.mean([p["translation"] for p in records], axis=0)


def floor_log_error(g, r, k_true):
    """For an object standing on the person's floor: the log of the ``k``
    that puts the fitted object's lowest point on the floor through the
    fitted person's lowest point, the floor's normal the true up axis, less
    the log of ``k_true``; None for other objects."""
    if not stands_on_floor(sqfit.load_template(g["category"])):
        return None
    up = matrix_from_axis_angle([g["object"]["parameters"][f"rot_{a}"] for a in "xyz"])[:, 1]
    feet = surface_points(r["human"]["primitives"], 1000, 4000)[1] @ up
    low = surface_points(r["object"]["primitives"], 1000, 4000)[1] @ up
    k = feet.min() / low.min()  # heights along up scale with k about the camera
    return float(np.log(k) - np.log(k_true)) if k > 0 else None


def distance_row(g, r):
    """``(as fitted, at the true distance, at the person's ratio)`` object
    Chamfers (cm) and :func:`floor_log_error`."""
    fo, go = r["object"]["primitives"], g["object"]["primitives"]
    sc, dist = height_scale(g), lambda rec: float(np.linalg.norm(centre(rec)))
    k_true = dist(go) / dist(fo)
    k_person = dist(r["human"]["primitives"]) / dist(g["human"]["primitives"]) * k_true
    moved = [transform_records(fo, k, np.eye(3), np.zeros(3)) for k in (k_true, k_person)]  # about the camera
    cds = [chamfer_cm(m, go, sc) for m in (fo, *moved)]
    return cds, floor_log_error(g, r, k_true), float(np.log(k_true))


def scan_row(s, opts, human):
    """Per term of the object search, the weighted values along ``KS`` of
    the search's solution for sample ``s``, and the log of the true ``k``."""
    from sqfit.cli.batch import sample_inputs
    from sqfit.fit.api import check_inputs
    from sqfit.fit.human import fit_human
    from sqfit.fit.object import fit_object

    masks, kp, _ = sample_inputs(s, "full")
    obs = check_inputs(s.image, masks, s.category, kp, s.camera)
    t = sqfit.load_template(s.category)
    ph = fit_human(human, obs, opts)[0] if kp is not None else None
    P, _, search = fit_object(t, obs, opts, ph)
    z = search.space.from_params(P)
    k_true = np.linalg.norm(centre(s.gt["object"]["primitives"])) / np.linalg.norm(centre(t.pose(P).records()))
    values = {}
    for k in KS:
        zk = z.copy()
        zk[3:6] *= k
        zk[6:9] += np.log(k)
        for name, v in search.loss_terms(zk).items():
            values.setdefault(name, []).append(search.weights[name] * v)
    return {n: np.array(v) for n, v in values.items()}, float(np.log(k_true))


def scan_summary(rows):
    """Print the image terms' change along ``k`` and each prior's error."""
    from sqfit.fit.search import IMAGE_TERMS

    lk = np.log(KS)
    image = [np.ptp(sum(v for n, v in T.items() if n in IMAGE_TERMS)) for T, _ in rows]
    total = [np.ptp(sum(T.values())) for T, _ in rows]
    print(f"\nalong k, the image terms change by {np.median(image):.2g} (median over scenes), the whole loss "
          f"by {np.median(total):.3g}")
    picks = {"the search's loss": [(lk[np.argmin(sum(T.values()))] - kt) for T, kt in rows]}
    for name in sorted({n for T, _ in rows for n in T} - set(IMAGE_TERMS)):
        picks[name] = [lk[np.argmin(T[name])] - kt for T, kt in rows if name in T and np.ptp(T[name]) > 1e-12]
    for name, e in picks.items():
        if not e:
            continue  # a prior that does not change along k (front, part_prior)
        e = np.abs(e)
        print(f"{name:>20s} alone: {len(e):3d} scenes, |log k| error mean {e.mean():.3f} median {np.median(e):.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results")
    ap.add_argument("--scan", action="store_true", help="also refit and scan the search's priors along k")
    ap.add_argument("--limit", type=int, default=None, help="only the first N fitted scenes")
    args = ap.parse_args(argv)
    ds = sqfit.datasets.load(args.dataset, "test")
    rows, floors, scans = [], [], []
    opts, human = sqfit.FitOptions(), sqfit.load_template("human")
    for sid in ds.ids[: args.limit]:
        f = Path(args.results) / f"{sid}.json"
        r = json.loads(f.read_text()) if f.exists() else {}
        if not r.get("success") or not (r.get("object") or {}).get("primitives"):
            continue
        s = ds.sample(sid)
        cds, floor, log_k = distance_row(s.gt, r)
        rows.append(cds)
        if floor is not None:
            floors.append((floor, log_k))
        if args.scan:
            scans.append(scan_row(s, opts, human))
        print(f"{sid:24s} object CD {rows[-1][0]:6.1f}  at the true distance {rows[-1][1]:6.1f}  "
              f"at the person's ratio {rows[-1][2]:6.1f}", flush=True)
    a = np.array(rows)
    for k, name in enumerate(("as fitted", "at the true distance", "at the person's distance ratio")):
        print(f"object Chamfer {name}: mean {a[:, k].mean():.1f} median {np.median(a[:, k]):.1f} cm ({len(a)} scenes)")
    if floors:
        f = np.abs(np.array(floors))
        print(f"objects on the person's floor ({len(f)}): |log k| error mean / median, as fitted "
              f"{f[:, 1].mean():.3f} / {np.median(f[:, 1]):.3f}; on the floor through the fitted person's lowest "
              f"point, true up axis, {f[:, 0].mean():.3f} / {np.median(f[:, 0]):.3f}")
    if scans:
        scan_summary(scans)


if __name__ == "__main__":
    main()
