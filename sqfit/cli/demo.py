"""``sqfit demo``.

The demo fits a handful of the embedded sample's test scenes with
:func:`sqfit.fit`, prints the paper's metrics against their ground truth, and
writes for each scene the image, the observations (masks and keypoints) and
the fit rendered over the image.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from ..render.pictures import label, observation_picture

log = logging.getLogger(__name__)


def demo_tile(sample, result, metrics, seconds, size=None):
    """One scene of the contact sheet: the photo, the observations, the fit
    over the photo, from the side and from above (panels ``size`` px high,
    at least 256), under a caption with the scene, category and metrics."""
    import cv2

    size = max(size or 256, 256)
    up = lambda img: cv2.resize(img, (round(img.shape[1] * size / img.shape[0]), size),  # noqa: E731
                                interpolation=cv2.INTER_NEAREST)
    fitted = result.overlay(size=size) if result.success else up(sample.image)
    row = np.hstack([label(up(sample.image), "photo"), label(up(observation_picture(sample)), "masks, keypoints"),
                     fitted])
    f = lambda k: "-" if metrics.get(k) is None else f"{metrics[k]:.1f}"  # noqa: E731
    text = (f"{sample.id} ({sample.category}): " + ("fitted" if result.success else "failed: " + result.message)
            + f" | object CD {f('object_chamfer_cm')} cm, human CD {f('human_chamfer_cm')} cm, "
            f"rotation error {f('rotation_error_deg')} deg, part error {f('part_state_error')} | {seconds:.1f} s")
    caption = np.full((26, row.shape[1], 3), 255, np.uint8)
    cv2.putText(caption, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    return np.vstack([caption, row])


DEMO_SCENES = ("refrigerator_0001", "laptop_0001", "drawer_0002")


def run_demo(out: Path, size=None, ids=DEMO_SCENES, dataset=None, variant="full"):
    """Fit ``ids`` of the embedded sample's test split.  Returns the written
    paths and a markdown table of each scene's metrics."""
    import cv2

    from ..datasets import load
    from ..fit import fit
    from ..evaluation.metrics import evaluate_sample
    from ..datasets.sample import sample_path

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = load(dataset or sample_path(), "test")
    tiles, paths, rows = [], [], []
    for sid in ids:
        if sid not in ds.ids:
            raise ValueError(f"scene {sid!r} is not in the test split of {ds.root}")
        smp = ds[ds.ids.index(sid)]
        t0 = time.perf_counter()
        res = fit(smp.image, smp.masks, smp.category, smp.keypoints, smp.camera, variant=variant, id=smp.id)
        dt = time.perf_counter() - t0
        m = evaluate_sample(res.to_dict(), smp.gt, n=4000) if res.success else {}
        tile = demo_tile(smp, res, m, dt, size)
        tiles.append(tile)
        p = out / f"{smp.id}.png"
        cv2.imwrite(str(p), tile[:, :, ::-1])
        paths.append(p)
        res.to_json(out / f"{smp.id}.json")
        paths.append(out / f"{smp.id}.json")
        f = lambda k: "" if m.get(k) is None else f"{m[k]:.1f}"  # noqa: E731
        states = ", ".join(f"{k} {np.degrees(v):.0f} deg" if smp.gt["object"]["joint_types"][k] == "revolute"
                           else f"{k} {100 * v:.0f} cm" for k, v in res.part_states.items())
        rows.append(f"| {smp.id} | {'yes' if res.success else 'no: ' + res.message} | {f('human_chamfer_cm')} | "
                    f"{f('object_chamfer_cm')} | {f('rotation_error_deg')} | {f('part_state_error')} | {states} | {dt:.1f} |")
        log.info("%s fitted in %.1f s", smp.id, dt)
    table = "\n".join(["| scene | success | human CD (cm) | object CD (cm) | rot. err (deg) | part err "
                       "| fitted states | seconds |", "|---|---|---|---|---|---|---|---|", *rows]) + "\n"
    width = max(t.shape[1] for t in tiles)
    sheet = np.vstack([np.pad(t, ((0, 0), (0, width - t.shape[1]), (0, 0)), constant_values=255) for t in tiles])
    p = out / "contact_sheet.png"
    cv2.imwrite(str(p), sheet[:, :, ::-1])
    paths.append(p)
    return paths, table
