"""Write the 18 object templates (sqfit/templates/data/<category>.json).

The templates are data; this script only spells them out from real-world
dimensions so that a change is easy to review.  Dimensions are full extents in
metres in the canonical frame (+y up, +z front, +x right of the object as a
person facing it sees it... mirrored: +x is the object's left when seen from
its front); sizes in the JSON are semi-axes.  Run:

    python tools/make_object_templates.py
"""

import json
import math
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "sqfit" / "templates" / "data"
BOX = (0.2, 0.2)
# local z -> canonical y: rotation of -90 degrees about x
Y_AXIS_ROT = [math.cos(-math.pi / 4), math.sin(-math.pi / 4), 0.0, 0.0]
# a flat object at rest lies on either broad face: its +z or its -z up (the
# fit tries these for a book nobody holds; the scissors' were measured and
# left out: docs/development/log.md)
REST_FLAT = [[0, 0, 1], [0, 0, -1]]


def part(name, dims, centre, eps=BOX, round_axis=None, parent=None, joint=None, handle=None):
    W, H, D = dims
    if round_axis == "y":
        size, rot = [W / 2, D / 2, H / 2], Y_AXIS_ROT
    else:
        size, rot = [W / 2, H / 2, D / 2], [1.0, 0.0, 0.0, 0.0]
    p = {"name": name, "parent": parent, "size": size, "eps": list(eps),
         "translation": list(centre), "rotation": rot}
    if joint:
        p["joint"] = joint
    if handle is not None:
        p["handle"] = list(handle)
    return p


def rev(axis, pivot, lo, hi, common):
    return {"type": "revolute", "axis": axis, "pivot": pivot, "limits": [lo, hi], "common": common}


def pri(axis, pivot, lo, hi, common):
    return {"type": "prismatic", "axis": axis, "pivot": pivot, "limits": [lo, hi], "common": common}


def leaf(root, *a, **k):
    return part(*a, parent=root, **k)


T = {}

T["door"] = dict(interaction="open_door", support_height=1.05, parts=[
    part("frame", (0.1, 2.1, 0.15), (0, 0, 0)),
    leaf("frame", "door", (0.9, 2.05, 0.045), (0.505, 0, 0),
         joint=rev([0, -1, 0], [0.05, 0, 0.0225], 0, 110, 45), handle=(0.87, -0.05, 0.06)),
])
T["refrigerator"] = dict(interaction="pull_handle", support_height=0.9, parts=[
    part("body", (0.7, 1.8, 0.64), (0, 0, 0), eps=(0.15, 0.15)),
    leaf("body", "freezer_door", (0.7, 0.5, 0.06), (0, 0.65, 0.35), eps=(0.15, 0.15),
         joint=rev([0, 1, 0], [0.35, 0, 0.38], 0, 120, 0), handle=(-0.3, 0.5, 0.41)),
    leaf("body", "door", (0.7, 1.28, 0.06), (0, -0.26, 0.35), eps=(0.15, 0.15),
         joint=rev([0, 1, 0], [0.35, 0, 0.38], 0, 120, 70), handle=(-0.3, 0.2, 0.41)),
])
T["microwave"] = dict(interaction="pull_handle", support_height=1.05, parts=[
    part("body", (0.5, 0.3, 0.36), (0, 0, 0)),
    leaf("body", "door", (0.36, 0.28, 0.03), (-0.07, 0, 0.195),
         joint=rev([0, -1, 0], [-0.25, 0, 0.21], 0, 110, 90), handle=(0.1, 0, 0.21)),
])
T["trashcan"] = dict(interaction="pull_handle", support_height=0.3, parts=[
    part("body", (0.35, 0.6, 0.35), (0, 0, 0), eps=(0.2, 1.0), round_axis="y"),
    leaf("body", "lid", (0.36, 0.03, 0.36), (0, 0.315, 0), eps=(0.2, 1.0), round_axis="y",
         joint=rev([-1, 0, 0], [0, 0.3, -0.18], 0, 100, 60), handle=(0, 0.33, 0.17)),
])
# the box turned half about its up axis is the same box, the flaps exchanged
T["cardboard"] = dict(interaction="hold", support_height=0.15,
                      symmetries=[{"half_turn": [0, 1, 0], "swap": [["front_flap", "back_flap"]]}], parts=[
    part("box", (0.4, 0.3, 0.3), (0, 0, 0), eps=(0.1, 0.1)),
    leaf("box", "front_flap", (0.4, 0.01, 0.15), (0, 0.155, 0.075), eps=(0.1, 0.1),
         joint=rev([1, 0, 0], [0, 0.15, 0.15], 0, 180, 100), handle=(0, 0.16, 0.02)),
    leaf("box", "back_flap", (0.4, 0.01, 0.15), (0, 0.155, -0.075), eps=(0.1, 0.1),
         joint=rev([-1, 0, 0], [0, 0.15, -0.15], 0, 180, 100), handle=(0, 0.16, -0.02)),
])
T["drawer"] = dict(interaction="pull_handle", support_height=0.35, parts=[
    part("cabinet", (0.5, 0.7, 0.6), (0, 0, 0)),
    leaf("cabinet", "drawer", (0.44, 0.18, 0.56), (0, 0.22, 0.025),
         joint=pri([0, 0, 1], [0, 0.22, 0.305], 0, 0.5, 0.25), handle=(0, 0.22, 0.33)),
])
CAR_BODY = dict(dims=(1.8, 1.4, 4.5), eps=(0.2, 0.3))
T["car_trunk"] = dict(interaction="pull_handle", support_height=0.85, parts=[
    part("car_body", CAR_BODY["dims"], (0, 0, 0), eps=CAR_BODY["eps"]),
    leaf("car_body", "trunk_lid", (1.5, 0.04, 0.8), (0, 0.72, 1.75),
         joint=rev([-1, 0, 0], [0, 0.72, 1.35], 0, 85, 75), handle=(0, 0.7, 2.15)),
])
T["car_hood"] = dict(interaction="pull_handle", support_height=0.85, parts=[
    part("car_body", CAR_BODY["dims"], (0, 0, 0), eps=CAR_BODY["eps"]),
    leaf("car_body", "hood", (1.5, 0.04, 1.0), (0, 0.72, 1.6),
         joint=rev([-1, 0, 0], [0, 0.72, 1.1], 0, 80, 70), handle=(0, 0.7, 2.1)),
])
T["car_door"] = dict(interaction="open_door", support_height=0.85, parts=[
    part("car_body", (4.5, 1.4, 1.8), (0, 0, 0), eps=(0.2, 0.3)),
    leaf("car_body", "door", (1.1, 0.9, 0.06), (0.3, 0.05, 0.93),
         joint=rev([0, 1, 0], [0.85, 0.05, 0.96], 0, 70, 50), handle=(-0.18, 0.2, 0.98)),
])
T["washing_machine"] = dict(interaction="squat", support_height=0.425, parts=[
    part("body", (0.6, 0.85, 0.6), (0, 0, 0)),
    leaf("body", "door", (0.4, 0.4, 0.05), (0, 0.1, 0.325), eps=(0.2, 1.0),
         joint=rev([0, -1, 0], [-0.2, 0.1, 0.35], 0, 120, 90), handle=(0.18, 0.1, 0.35)),
])
T["oven"] = dict(interaction="squat", support_height=0.425, parts=[
    part("body", (0.6, 0.85, 0.6), (0, 0, 0)),
    leaf("body", "door", (0.56, 0.5, 0.04), (0, -0.1, 0.32),
         joint=rev([1, 0, 0], [0, -0.35, 0.34], 0, 90, 80), handle=(0, 0.12, 0.37)),
])
T["dishwasher"] = dict(interaction="squat", support_height=0.41, parts=[
    part("body", (0.6, 0.82, 0.6), (0, 0, 0)),
    leaf("body", "door", (0.6, 0.75, 0.05), (0, 0.02, 0.325),
         joint=rev([1, 0, 0], [0, -0.355, 0.35], 0, 90, 85), handle=(0, 0.36, 0.37)),
])
# upside down (half about the front axis), the same cabinet, its doors exchanged
T["storage"] = dict(interaction="pull_handle", support_height=0.9,
                    symmetries=[{"half_turn": [0, 0, 1], "swap": [["left_door", "right_door"]]}], parts=[
    part("cabinet", (0.8, 1.8, 0.45), (0, 0, 0)),
    leaf("cabinet", "left_door", (0.4, 1.78, 0.03), (-0.2, 0, 0.24),
         joint=rev([0, -1, 0], [-0.4, 0, 0.255], 0, 120, 80), handle=(-0.03, 0, 0.27)),
    leaf("cabinet", "right_door", (0.4, 1.78, 0.03), (0.2, 0, 0.24),
         joint=rev([0, 1, 0], [0.4, 0, 0.255], 0, 120, 0), handle=(0.03, 0, 0.27)),
])
T["murphy_bed"] = dict(interaction="sit", support_height=1.1, parts=[
    part("cabinet", (1.7, 2.2, 0.5), (0, 0, 0)),
    leaf("cabinet", "bed", (1.55, 2.05, 0.35), (0, 0.025, 0.1),
         joint=rev([1, 0, 0], [0, -1.0, 0.275], 0, 90, 90), handle=(0, 0.95, 0.3)),
])
T["book"] = dict(interaction="hold", support_height=None, rest_faces=REST_FLAT, parts=[
    part("back_cover", (0.15, 0.23, 0.015), (0, 0, 0), eps=(0.1, 0.1)),
    leaf("back_cover", "front_cover", (0.15, 0.23, 0.015), (0, 0, 0.016), eps=(0.1, 0.1),
         joint=rev([0, -1, 0], [-0.075, 0, 0.008], 0, 180, 150), handle=(0.07, 0, 0.024)),
])
T["big_scissors"] = dict(interaction="hold", support_height=None, parts=[
    part("blade_a", (0.7, 0.05, 0.012), (0, 0, 0), eps=(0.3, 0.5)),
    leaf("blade_a", "blade_b", (0.7, 0.05, 0.012), (0, 0, 0.013), eps=(0.3, 0.5),
         joint=rev([0, 0, 1], [0.1, 0, 0.0065], 0, 60, 25), handle=(-0.3, 0, 0.013)),
])
T["laptop"] = dict(interaction="watch", support_height=0.76, parts=[
    part("base", (0.33, 0.02, 0.23), (0, 0, 0), eps=(0.1, 0.2)),
    leaf("base", "lid", (0.33, 0.012, 0.23), (0, 0.016, 0), eps=(0.1, 0.2),
         joint=rev([-1, 0, 0], [0, 0.01, -0.115], 0, 135, 110), handle=(0, 0.022, 0.11)),
])
T["pizza_box"] = dict(interaction="hold", support_height=None, parts=[
    part("base", (0.4, 0.04, 0.4), (0, 0, 0), eps=(0.1, 0.1)),
    leaf("base", "lid", (0.4, 0.01, 0.4), (0, 0.025, 0), eps=(0.1, 0.1),
         joint=rev([-1, 0, 0], [0, 0.02, -0.2], 0, 120, 90), handle=(0, 0.03, 0.19)),
])


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for name, spec in T.items():
        data = {
            "name": name,
            "kind": "object",
            "format_version": 1,
            "units": "metres; revolute limits and common states in degrees, prismatic in metres",
            "up": [0, 1, 0],
            "front": [0, 0, 1],
            "scale_range": [0.8, 1.25],
            "interaction": spec["interaction"],
            "support_height": spec["support_height"],
            **({"rest_faces": spec["rest_faces"]} if "rest_faces" in spec else {}),
            **({"symmetries": spec["symmetries"]} if "symmetries" in spec else {}),
            "parts": spec["parts"],
        }
        (OUT / f"{name}.json").write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {len(T)} templates to {OUT}")


if __name__ == "__main__":
    main()
