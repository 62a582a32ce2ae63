"""Render the pictures used in the docs and the README; with --table, print
the template table of docs/representation.md instead.

    python tools/make_doc_pictures.py
    python tools/make_doc_pictures.py --table
"""

from pathlib import Path

import cv2
import numpy as np

from sqfit import categories
from sqfit.render.pictures import iuv_picture, render_template_picture, scene_params
from sqfit.geometry.camera import Camera
from sqfit.render import render

DOCS = Path(__file__).resolve().parents[1] / "docs" / "img"


def main():
    DOCS.mkdir(parents=True, exist_ok=True)
    for name in categories() + ["human"]:
        img = render_template_picture(name, size=160)
        cv2.imwrite(str(DOCS / f"template_{name}.png"), img[:, :, ::-1])
    cam = Camera.default(256, 256)
    tiles = []
    for cat, az in (("refrigerator", 25), ("laptop", 60), ("washing_machine", -30)):
        (o, po), (h, ph) = scene_params(cat, azimuth=az, elevation=15, zoom=1.8)
        r = render({"human": h.pose(ph), "object": o.pose(po)}, cam)
        tiles.append(np.vstack([r.rgb, iuv_picture(r)]))
    cv2.imwrite(str(DOCS / "scenes.png"), np.hstack(tiles)[:, :, ::-1])
    print(f"wrote pictures to {DOCS}")


if __name__ == "__main__" and "--table" not in __import__("sys").argv:
    main()


def template_table() -> str:
    """The markdown table of the 19 templates for docs/representation.md."""
    import math

    from sqfit import load_template

    rows = ["| template | picture | parts | joints (limits; common state) | interaction |",
            "|---|---|---|---|---|"]
    for name in categories() + ["human"]:
        t = load_template(name)
        if t.kind == "human":
            joints = "20 parts, 19 ball joints (Euler XYZ limits below)"
            parts = ", ".join(t.part_names[:6]) + ", ..."
        else:
            js = []
            for p in t.leaves:
                j = p.joint
                if j.type == "revolute":
                    js.append(f"{p.name}: revolute {math.degrees(j.limits[0]):.0f} to "
                              f"{math.degrees(j.limits[1]):.0f} deg; {math.degrees(j.common):.0f}")
                else:
                    js.append(f"{p.name}: prismatic {j.limits[0]:.2f} to {j.limits[1]:.2f} m; {j.common:.2f}")
            joints = "<br>".join(js)
            dims = " x ".join(f"{2 * v:.2f}" for v in sorted(t.root.size, reverse=True))
            parts = f"root {t.root.name} ({dims} m); " + ", ".join(p.name for p in t.leaves)
        rows.append(f"| {name} | ![{name}](img/template_{name}.png) | {parts} | {joints} | "
                    f"{t.interaction or 'n/a'} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__" and "--table" in __import__("sys").argv:
    print(template_table())
