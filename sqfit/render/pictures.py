"""Pictures of templates, scenes and fits: template renders, IUV maps,
models drawn over an image and the observations of a sample."""

from __future__ import annotations

import math

import numpy as np

from ..geometry import constants
from ..geometry.camera import Camera, look_at
from ..geometry.placement import set_root_pose, world_to_camera_pose, yaw
from ..geometry.primitive import Superquadric
from ..templates.template import load_template
from .exact import render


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
    # the human's root is its pelvis joint, a little above the body's centre
    root = t.root.joint.center - [0, 0.05, 0] if t.kind == "human" else np.zeros(3)
    R, tt = world_to_camera_pose(np.eye(3), root, R_wc, t_wc)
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


def overlay_records(image, camera, records_by_model, alpha=0.5):
    """``image`` with primitive records (``{"human": [...], "object": [...]}``)
    rendered over it, blended with ``alpha``."""
    models = [(1 if k == "human" else 2, [Superquadric.from_record(r) for r in v]) for k, v in records_by_model.items() if v]
    r = render(models, camera)
    out = image.astype(float).copy()
    hit = r.instance > 0
    out[hit] = (1 - alpha) * out[hit] + alpha * r.rgb[hit]
    return out.astype(np.uint8)


def observation_picture(sample):
    """The sample's observed masks (human red, object blue) and keypoints."""
    import cv2

    img = (0.5 * sample.image).astype(np.uint8)
    img[sample.masks["human"]] = (0.5 * img[sample.masks["human"]] + [127, 30, 30]).astype(np.uint8)
    img[sample.masks["object"]] = (0.5 * img[sample.masks["object"]] + [30, 30, 127]).astype(np.uint8)
    for x, y, c in sample.keypoints:
        if c > 0:
            cv2.circle(img, (int(round(x)), int(round(y))), 2, (255, 255, 0), -1)
    return img


# --------------------------------------------------------------------------
# a fit from three sides
def _moved(prims, R, t):
    """Superquadrics moved by ``x -> R x + t``."""
    from ..geometry.rotations import quaternion_from_matrix

    return [Superquadric(p.size, p.eps, R @ p.translation + t, quaternion_from_matrix(R @ p.matrix)) for p in prims]


def view_directions(up):
    """Directions (photo camera frame) to look from for the side view (the
    photo camera's right, made level) and the top view (above), and the
    picture's up for each, given the scene's ``up`` axis (3,)."""
    u = np.asarray(up, float) / np.linalg.norm(up)
    right = np.array([1.0, 0.0, 0.0]) - u[0] * u
    if np.linalg.norm(right) < 1e-6:  # looking straight down: the camera's y is level
        right = np.array([0.0, 1.0, 0.0]) - u[1] * u
    right /= np.linalg.norm(right)
    forward = np.cross(right, u)  # level, away from the photo camera
    return {"side": (right, u), "top": (u, forward if forward[2] > 0 else -forward)}


def view_camera(prims, direction, up, size, fov_deg=40.0):
    """A camera of ``size`` px looking at the primitives' centre from
    ``direction`` with ``up`` up in the picture, far enough to see them
    all: returns ``(camera, R, t)`` with ``p_view = R p + t``."""
    pts = np.array([p.translation for p in prims])
    centre = 0.5 * (pts.min(0) + pts.max(0))
    extent = float(max(np.linalg.norm(pts - centre, axis=1).max() + max(p.size.max() for p in prims), 0.3))
    dist = 1.15 * extent / math.tan(math.radians(fov_deg) / 2) + extent
    R, t = look_at(centre + dist * np.asarray(direction, float), centre, up=up)
    f = 0.5 * size / math.tan(math.radians(fov_deg) / 2)
    K = np.array([[f, 0.0, (size - 1) / 2], [0.0, f, (size - 1) / 2], [0.0, 0.0, 1.0]])
    return Camera(K, size, size), R, t


def label(img, text):
    """``img`` with ``text`` on a white band along its top."""
    import cv2

    out = img.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 18), (255, 255, 255), -1)
    cv2.putText(out, text, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (20, 20, 20), 1, cv2.LINE_AA)
    return out


def side_view(models, direction, up, size=256):
    """The models ``[(instance id, [Superquadric])]`` seen from ``direction``
    with ``up`` up, the photo's camera drawn as a red dot when in view
    (H, W, 3) uint8."""
    import cv2

    prims = [p for _, ps in models for p in ps]
    cam, R, t = view_camera(prims, direction, up, size)
    r = render([(iid, _moved(ps, R, t)) for iid, ps in models], cam, background=np.full((size, size, 3), 235, np.uint8))
    img = r.rgb.copy()
    c = t  # the photo camera's centre, the origin of its frame
    if c[2] > 0:
        u, v = cam.project(c[None])[0]
        if 0 <= u < size and 0 <= v < size:
            cv2.circle(img, (int(round(u)), int(round(v))), 4, (220, 30, 30), -1)
    return img


def fit_views(image, camera, records_by_model, size=256, alpha=0.55, up=None):
    """Three labelled panels side by side: the fit over the image, the scene
    from the side and from above, each ``size`` px high (H, 3 W, 3) uint8.
    ``up`` (3,) is the scene's up axis in the photo camera's frame (the
    fitted person's; default: the camera's own up, -y).  Depth, posture and
    contact errors show only in the last two."""
    import cv2

    front = overlay_records(image, camera, records_by_model, alpha)
    h, w = front.shape[:2]
    front = cv2.resize(front, (max(1, round(w * size / h)), size), interpolation=cv2.INTER_NEAREST if h < size
                       else cv2.INTER_AREA)
    models = [(1 if k == "human" else 2, [Superquadric.from_record(r) for r in v])
              for k, v in records_by_model.items() if v]
    views = view_directions((0.0, -1.0, 0.0) if up is None else up)
    panels = [label(front, "fit over the image")]
    for name, text in (("side", "from the side"), ("top", "from above")):
        pic = side_view(models, *views[name], size) if models else np.full((size, size, 3), 235, np.uint8)
        panels.append(label(pic, text))
    return np.hstack(panels)


def against_truth(fit_picture, image, camera, truth_records, up=None, name=""):
    """A fit's three panels (:func:`fit_views`: over the image, from the
    side, from above) above the same three of the ground truth
    ``truth_records`` (``{"human": [...], "object": [...]}`` primitive
    records), seen along the same directions (``up``: the fit's up axis),
    so that a depth, posture or facing error shows as a difference between
    the rows.  (2 H, W, 3) uint8."""
    truth = fit_views(image, camera, truth_records, size=fit_picture.shape[0], up=up)
    return np.vstack([label(fit_picture, f"fit: {name}" if name else "fit"),
                      label(truth, f"truth: {name}" if name else "truth")])

