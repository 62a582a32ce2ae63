"""``sqfit demo`` and template pictures.

Until the fitting engine lands, the demo renders a human beside each object
category with the exact renderer (RGB and the IUV map), writes the pictures
and prints how long each render took.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import numpy as np

from . import constants
from .geometry.camera import Camera, look_at
from .layout import set_root_pose, world_to_camera_pose, yaw
from .render import render
from .templates.template import categories, load_template

log = logging.getLogger(__name__)


def _object_extent(template):
    pts = np.vstack([p.primitive().corners() for p in template.parts])
    return float(np.ptp(pts, axis=0).max())


def render_template_picture(name, size=256, azimuth=35.0, elevation=20.0):
    """An RGB picture (size, size, 3) of a template in its common state."""
    t = load_template(name)
    cam = Camera.default(size, size)
    extent = 1.75 if t.kind == "human" else _object_extent(t)
    dist = 0.95 * extent / math.tan(math.radians(constants.DEFAULT_FOV_DEGREES) / 2) + 0.3
    az, el = math.radians(azimuth), math.radians(elevation)
    target = np.zeros(3)
    eye = dist * np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    R_wc, t_wc = look_at(eye, target)
    P = t.parameters()
    if t.kind == "human":
        pelvis = t.root.joint.center
        centre = np.zeros(3) + pelvis - np.array([0, 0.0, 0])
        R, tt = world_to_camera_pose(np.eye(3), centre - np.array([0, 0.05, 0]), R_wc, t_wc)
    else:
        R, tt = world_to_camera_pose(np.eye(3), np.zeros(3), R_wc, t_wc)
    set_root_pose(P, R, tt)
    models = {"human": t.pose(P)} if t.kind == "human" else {"object": t.pose(P)}
    return render(models, cam).rgb


def scene_params(category, azimuth=30.0, elevation=15.0, zoom=1.0):
    """Parameters of the human and the object for a simple demo scene: the
    object on the floor in its common state, the human standing 0.6 m in
    front of it facing it, a camera on a circle around them (``zoom`` > 1
    moves it closer)."""
    obj, hum = load_template(category), load_template("human")
    po, ph = obj.parameters(), hum.parameters()
    extent = _object_extent(obj)
    h0 = obj.data.get("support_height") or 1.0
    front = max(p.primitive().corners()[:, 2].max() for p in obj.parts)
    # pelvis height above the feet in the template
    feet = min(p.primitive().corners()[:, 1].min() for p in hum.parts)
    pelvis_h = hum.root.joint.center[1] - feet
    human_pos = np.array([0.0, pelvis_h, front + 0.45])
    obj_pos = np.array([0.0, h0, 0.0])
    target = 0.5 * (human_pos + obj_pos)
    dist = 1.2 * max(extent, 1.9) / math.tan(math.radians(constants.DEFAULT_FOV_DEGREES) / 2) / zoom
    az, el = math.radians(azimuth), math.radians(elevation)
    eye = target + dist * np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    R_wc, t_wc = look_at(eye, target)
    set_root_pose(po, *world_to_camera_pose(np.eye(3), obj_pos, R_wc, t_wc))
    set_root_pose(ph, *world_to_camera_pose(yaw(math.pi), human_pos, R_wc, t_wc))
    return (obj, po), (hum, ph)


def iuv_picture(r):
    """The IUV map as an RGB picture: hue from the part index, brightness
    from U, saturation from V."""
    import cv2

    H, W = r.part.shape
    hsv = np.zeros((H, W, 3), np.uint8)
    hit = r.instance > 0
    idx = r.part.astype(int) + 7 * (r.instance.astype(int) - 1)
    hsv[..., 0] = np.where(hit, (idx * 37) % 180, 0)
    hsv[..., 1] = np.where(hit, 80 + 175 * np.nan_to_num(r.uv[..., 1]), 0).astype(np.uint8)
    hsv[..., 2] = np.where(hit, 80 + 175 * np.nan_to_num(r.uv[..., 0]), 0).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def run_demo(out: Path, size=256, cats=None):
    """Render the demo scenes into ``out``; returns the written paths."""
    import cv2

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cam = Camera.default(size, size)
    tiles, paths = [], []
    for cat in cats or categories():
        (obj, po), (hum, ph) = scene_params(cat)
        t0 = time.perf_counter()
        r = render({"human": hum.pose(ph), "object": obj.pose(po)}, cam)
        dt = time.perf_counter() - t0
        log.info("%-16s rendered in %.3f s", cat, dt)
        tile = np.hstack([r.rgb, iuv_picture(r)])
        cv2.putText(tile, cat, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(tile)
        p = out / f"{cat}.png"
        cv2.imwrite(str(p), tile[:, :, ::-1])
        paths.append(p)
    cols = 3
    while len(tiles) % cols:
        tiles.append(np.zeros_like(tiles[0]))
    sheet = np.vstack([np.hstack(tiles[i : i + cols]) for i in range(0, len(tiles), cols)])
    p = out / "contact_sheet.png"
    cv2.imwrite(str(p), sheet[:, :, ::-1])
    paths.append(p)
    return paths
