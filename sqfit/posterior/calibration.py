"""How well a posterior's claims hold against the ground truth: the
coverage of its credible intervals per parameter group, and the flip
probability's Brier score, expected calibration error and reliability.

Everything here reads the JSON forms (a result's ``posterior`` and a
gt.json), so ``sqfit eval`` scores a results folder without the chains.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry.rotations import matrix_from_quaternion
from .posterior import YAW, flipped, front_directions, unwrap

#: The groups that calibration reports, and which parameters belong to them.
GROUPS = ("depth", "yaw", "part_states", "scale")


def group_of(name) -> str | None:
    if name == "tz":
        return "depth"
    if name == YAW:
        return "yaw"
    if name.endswith(".q"):
        return "part_states"
    if name.startswith("log_s"):
        return "scale"
    return None


def truth(gt_object, names, root) -> dict:
    """The ground truth of the calibrated parameters: depth ``tz``, the
    yaw of the object's front, the leaves' states and the root's log scale
    factors (``root``: the root part's name)."""
    P = gt_object["parameters"]
    f = matrix_from_quaternion(gt_object["rotation"])[:, 2]
    out = {"tz": float(P["tz"]), YAW: math.atan2(f[0], f[2])}
    for n in names:
        if n.endswith(".q") and n in P:
            out[n] = float(P[n])
        elif n.startswith("log_s"):
            out[n] = math.log(float(P[f"{root}.{n[4:]}"]))
    return out


def mode_records(mean, category) -> list:
    """The primitive records of a mode's mean pose (``mean``: its named
    values, as in :attr:`Posterior.modes`)."""
    from ..templates.template import load_template

    t = load_template(category)
    P = t.parameters()
    for a in "xyz":
        P.set(f"rot_{a}", mean[f"rot_{a}"], clip=True)
        P.set(f"t{a}", mean[f"t{a}"], clip=True)
        for part in t.parts:
            P.set(f"{part.name}.s{a}", math.exp(mean[f"log_s{a}"]), clip=True)
    for leaf in t.leaves:
        if f"{leaf.name}.q" in mean:
            P.set(f"{leaf.name}.q", mean[f"{leaf.name}.q"], clip=True)
    return t.pose(P).records()


def score(post, gt) -> dict:
    """One result's calibration row from its ``posterior`` JSON and its
    gt.json: ``inside`` ``{parameter: (in the 50% interval, in the 90%
    interval)}``, ``flip_probability``, ``flipped`` (the best fit's front
    more than 90 degrees from the truth's, and so that of every pose the
    template's symmetries make look the same: :func:`flipped`),
    ``mass_on_truth`` (the weight of the modes facing the truth's way),
    ``ess_min`` and
    ``best_mode_object_chamfer_cm`` (the heaviest mode's mean pose against
    the truth)."""
    from ..evaluation import metrics

    from ..templates.template import load_template

    template = load_template(gt["category"])
    root, directions = template.root.name, front_directions(template)
    names = [*post["parameters"], YAW]
    t = truth(gt["object"], names, root)
    t[YAW] = unwrap(t[YAW], post["yaw_reference"])
    inside = {}
    for n, v in t.items():
        q = post["intervals"].get(n)
        if q is None or group_of(n) is None:
            continue
        inside[n] = (bool(q["25%"] <= v <= q["75%"]), bool(q["5%"] <= v <= q["95%"]))
    f_gt = matrix_from_quaternion(gt["object"]["rotation"])[:, 2]
    mass = sum(m["weight"] for m in post["modes"]
               if not flipped([m["mean"][f"rot_{a}"] for a in "xyz"], f_gt, directions))
    best = max(post["modes"], key=lambda m: m["weight"])
    cd = metrics.chamfer_cm(mode_records(best["mean"], gt["category"]), gt["object"]["primitives"],
                            metrics.height_scale(gt))
    return {"inside": inside, "flip_probability": float(post["flip_probability"]),
            "best_mode_object_chamfer_cm": float(cd),
            "flipped": bool(flipped(post["reference"][:3], f_gt, directions)), "mass_on_truth": float(mass),
            "ess_min": float(min(post["ess"].values())) if post["ess"] else None}


def expected_calibration_error(p, y, bins=10) -> float:
    """ECE of probabilities ``p`` for outcomes ``y`` over equal-width bins."""
    p, y = np.asarray(p, float), np.asarray(y, float)
    k = np.minimum((p * bins).astype(int), bins - 1)
    return float(sum(abs(p[k == b].mean() - y[k == b].mean()) * np.mean(k == b) for b in range(bins) if np.any(k == b)))


def reliability(p, y, bins=10) -> list:
    """Per non-empty bin: ``(mean predicted, observed frequency, count)``."""
    p, y = np.asarray(p, float), np.asarray(y, float)
    k = np.minimum((p * bins).astype(int), bins - 1)
    return [(float(p[k == b].mean()), float(y[k == b].mean()), int(np.sum(k == b))) for b in range(bins) if np.any(k == b)]


def summarise(rows) -> dict:
    """Calibration over rows of :func:`score`: per group the coverage of
    the 50% and 90% intervals (over every parameter of every scene), and of
    the flip probability the Brier score, ECE, reliability bins, its mean
    where the best fit is flipped and where it is not, and the mean mass on
    the truth's way where the fit is flipped."""
    out = {}
    for g in GROUPS:
        hits = [v for r in rows for n, v in r["inside"].items() if group_of(n) == g]
        out[g] = {"n": len(hits), "cover50": float(np.mean([h[0] for h in hits])) if hits else None,
                  "cover90": float(np.mean([h[1] for h in hits])) if hits else None}
    p = np.array([r["flip_probability"] for r in rows])
    y = np.array([r["flipped"] for r in rows], float)
    fl = y > 0.5
    out["flip"] = {"n": len(rows), "flipped": int(fl.sum()),
                   "brier": float(np.mean((p - y) ** 2)) if len(rows) else None,
                   "ece": expected_calibration_error(p, y) if len(rows) else None,
                   "reliability": reliability(p, y) if len(rows) else [],
                   "mean_p_where_flipped": float(p[fl].mean()) if fl.any() else None,
                   "mean_p_where_not": float(p[~fl].mean()) if (~fl).any() else None,
                   "mass_on_truth_where_flipped": float(np.mean([r["mass_on_truth"] for r, f in zip(rows, fl) if f]))
                   if fl.any() else None}
    ess = [r["ess_min"] for r in rows if r["ess_min"] is not None]
    out["ess_min_median"] = float(np.median(ess)) if ess else None
    cds = [r["best_mode_object_chamfer_cm"] for r in rows]
    out["best_mode_object_chamfer_cm"] = {"mean": float(np.mean(cds)), "median": float(np.median(cds))} if cds else None
    return out


def format_summary(summary) -> str:
    """:func:`summarise` as markdown: the coverage table and the flip's scores."""
    lines = ["| group | n | in 50% interval | in 90% interval |", "|---|---|---|---|"]
    cell = lambda v: "" if v is None else f"{v:.2f}"  # noqa: E731
    for g in GROUPS:
        s = summary[g]
        lines.append(f"| {g} | {s['n']} | {cell(s['cover50'])} | {cell(s['cover90'])} |")
    f = summary["flip"]
    lines += ["", f"flip probability over {f['n']} fits ({f['flipped']} flipped): Brier {cell(f['brier'])}, "
              f"ECE {cell(f['ece'])}; mean where the fit is flipped {cell(f['mean_p_where_flipped'])} "
              f"(mass on the truth's way {cell(f['mass_on_truth_where_flipped'])}), where it is not "
              f"{cell(f['mean_p_where_not'])}; median of the smallest ESS {cell(summary['ess_min_median'])}"]
    cd = summary.get("best_mode_object_chamfer_cm")
    if cd:
        lines += ["", f"object Chamfer of the heaviest mode's mean pose: mean {cd['mean']:.2f} cm, "
                      f"median {cd['median']:.2f} cm"]
    return "\n".join(lines) + "\n"
