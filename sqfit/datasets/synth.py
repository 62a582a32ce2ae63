"""The P3HAOI-style synthetic scene generator.

One scene: an object instance (its template with per-part size and shape
jitter, a part state drawn within the joint limits), a human posed for the
category's interaction (a hand on the handle by inverse kinematics, a squat,
sitting, holding, or watching without contact), a camera on a sphere around
the pair, a textured and lit image, and observations corrupted as a detector
and a pose estimator would give them.  Everything is drawn from a generator
seeded by ``(seed, category, index)``, so a scene does not depend on which
worker made it.  See docs/dataset.md.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import constants
from ..geometry.camera import Camera, look_at
from ..geometry.rotations import matrix_from_axis_angle, matrix_turning, quaternion_from_matrix
from ..templates.ik import reach, wrist_position
from ..geometry.placement import set_root_pose, world_to_camera_pose, yaw as yaw_matrix
from ..render import render
from ..render.fast import unit_grid
from ..templates.template import CATEGORIES, Template, template_data, load_template
from . import appearance, furniture
from .corrupt import NoiseModel, corrupt_mask, detect_keypoints

RAD = math.pi / 180.0
_HUMAN = None
_GRID = unit_grid(8, 16)


def _human():
    global _HUMAN
    if _HUMAN is None:
        _HUMAN = load_template("human")
    return _HUMAN


@dataclass
class Scene:
    """Everything one synthetic sample holds (see docs/data-format.md)."""

    id: str
    category: str
    image: np.ndarray
    camera: Camera
    masks: dict  # observed (noisy) "human" and "object" masks
    keypoints: np.ndarray  # (17, 3) detections
    gt: dict
    gt_masks: dict  # clean visible masks: "human", "object", "parts": {"human/<p>": m, "object/<p>": m}
    iuv: np.ndarray  # (H, W, 3) uint8: I, U, V
    depth: np.ndarray  # (H, W) metres, inf on background
    info: dict = field(default_factory=dict)


# --------------------------------------------------------------------------
# helpers in the y-up world frame (floor at y = 0)
def _points(posed, names=None):
    eta, om = _GRID
    return np.vstack([p.surface(eta, om) for n, p in posed.primitives.items() if names is None or n in names])


def _place(P, yaw, pos):
    for ax, v in zip("xyz", (0.0, yaw, 0.0)):
        P.set(f"rot_{ax}", v)
    for ax, v in zip("xyz", pos):
        P.set(f"t{ax}", float(v))
    return P


def _yaw_facing(f):
    """Yaw turning the template's +z (front) to horizontal direction ``f``."""
    return math.atan2(f[0], f[2])


def _left_of(yaw):
    return np.array([math.cos(yaw), 0.0, -math.sin(yaw)])


#: The parts a person stands, kneels or sits on the floor with.
FEET = frozenset({"left_foot", "right_foot", "left_shin", "right_shin"})


def _to_floor(model, P, names=FEET):
    """Move the template ``model``'s parameters ``P`` up or down until the
    lowest point of the parts ``names`` (None: all) is on the floor, y = 0."""
    P.set("ty", P["ty"].value - _points(model.pose(P), names)[:, 1].min())
    return P


def _set(P, name, deg, noise_deg=0.0, rng=None):
    v = deg + (rng.normal(0, noise_deg) if rng is not None and noise_deg else 0.0)
    P.set(name, v * RAD, clip=True)


def _base_human(rng):
    """T-pose with the arms relaxed at the sides and a little variation."""
    h = _human()
    P = h.parameters()
    for p in list(P):
        if p.vary and p.name.endswith((".rx", ".ry", ".rz")):
            P.set(p.name, float(rng.normal(0, 4 * RAD)), clip=True)
    _set(P, "left_upper_arm.rz", -rng.uniform(65, 85))
    _set(P, "right_upper_arm.rz", rng.uniform(65, 85))
    _set(P, "left_forearm.ry", -rng.uniform(0, 25))
    _set(P, "right_forearm.ry", rng.uniform(0, 25))
    return P


def _crouch(P, rng, depth):
    """Bend hips and knees (``depth`` 0 standing .. 1 full squat), feet flat."""
    hip = -(15 + 100 * depth) + rng.normal(0, 5)
    knee = 20 + 110 * depth + rng.normal(0, 5)
    for side in ("left", "right"):
        _set(P, f"{side}_thigh.rx", hip)
        _set(P, f"{side}_shin.rx", knee)
        _set(P, f"{side}_foot.rx", -(hip + knee) * 0.5)
    for s in ("spine1", "spine2", "spine3"):
        _set(P, f"{s}.rx", 8 + 12 * depth, 3, rng)


def _kneel(P, rng):
    """Kneel upright on both knees: thighs near vertical, shins back along
    the floor, feet pointed."""
    for side in ("left", "right"):
        _set(P, f"{side}_thigh.rx", -rng.uniform(0, 20))
        _set(P, f"{side}_shin.rx", rng.uniform(85, 100))
        _set(P, f"{side}_foot.rx", -rng.uniform(30, 45))
    for s in ("spine1", "spine2", "spine3"):
        _set(P, f"{s}.rx", rng.uniform(2, 8))


def _seated_legs(P, rng):
    """Sit: hips and knees near a right angle."""
    for side in ("left", "right"):
        _set(P, f"{side}_thigh.rx", -90, 6, rng)
        _set(P, f"{side}_shin.rx", 90, 8, rng)


def _seat(h, P):
    """Put a seated person's feet on the floor; returns the height of the
    seat that the pelvis and thighs then rest on (the chair's)."""
    _to_floor(h, P)
    return float(_points(h.pose(P), {"pelvis", "left_thigh", "right_thigh"})[:, 1].min())


# --------------------------------------------------------------------------
# interaction poses
#: The parts that reach into an object: the only ones a placed person may have inside it.
ARM_PARTS = frozenset(f"{s}_{n}" for s in ("left", "right") for n in ("upper_arm", "forearm", "hand"))


def _step_clear(h, P, obj_posed, u, step=0.05, limit=3.0):
    """Move the placed person ``P`` back along the floor direction ``u``
    until no part but the arms (which reach) is inside the object: an open
    hood's or trunk lid's free edge lies over the car, and a person placed
    at arm's length from it would stand inside the car's body."""
    prims = list(obj_posed.primitives.values())
    keep = [n for n in h.part_names if n not in ARM_PARTS]
    for _ in range(int(limit / step)):
        pts = _points(h.pose(P), keep)
        if min(float(p.implicit(pts).min()) for p in prims) > 1.0:
            return P
        for ax, v in zip("xz", (u[0], u[2])):
            P.set(f"t{ax}", P[f"t{ax}"].value + step * v)
    return P


def _reach_pose(obj_posed, obj, rng, crouch=None, kneel=False):
    h = _human()
    handles = obj_posed.handles()
    leaf = list(handles)[rng.integers(len(handles))]
    target = handles[leaf]
    R0 = obj_posed.primitives[obj.root.name].matrix @ obj.root.matrix.T
    c = obj_posed.primitives[obj.root.name].translation
    front = R0 @ np.array([0.0, 0.0, 1.0])
    front[1] = 0
    front /= np.linalg.norm(front)
    u = target - c
    u[1] = 0
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 0.05 else front
    if u @ front < 0.3:
        u = front
    side = "right" if rng.random() < 0.5 else "left"
    P = _base_human(rng)
    if kneel:
        crouch = 0.0
        _kneel(P, rng)
    if crouch is None:
        crouch = float(np.clip((1.0 - target[1]) / 0.6, 0.0, 1.0)) if target[1] < 1.0 else 0.0
    if crouch > 0:
        _crouch(P, rng, crouch)
    yaw = _yaw_facing(-u)
    lateral = 0.17 if side == "right" else -0.17
    d = rng.uniform(0.35, 0.5) + 0.4 * crouch  # squatting knees need room
    pos = target + d * u + lateral * _left_of(yaw)
    _place(P, yaw + rng.normal(0, 8 * RAD), (pos[0], 1.0, pos[2]))
    _to_floor(h, P)
    _step_clear(h, P, obj_posed, u)
    P, dist = reach(h, P, side, target + 0.05 * u)
    posture = "kneeling" if kneel else ("squatting" if crouch > 0.5 else "standing")
    return P, {"interaction": "reach", "hand": side, "leaf": leaf, "hand_to_handle_m": dist, "posture": posture}


def _sit_pose(obj_posed, obj, rng):
    bed = obj_posed.primitives[obj.leaves[0].name]
    pts = bed.surface(*_GRID)
    top, zmax = pts[:, 1].max(), pts[:, 2].max()
    P = _base_human(rng)
    for side in ("left", "right"):
        _set(P, f"{side}_thigh.rx", -90, 6, rng)
        _set(P, f"{side}_shin.rx", 90, 8, rng)
        _set(P, f"{side}_upper_arm.ry", (-1 if side == "left" else 1) * rng.uniform(10, 30))
    half = 0.35 * bed.size[0]
    _place(P, rng.normal(0, 10 * RAD), (rng.uniform(-half, half), top + 0.1, zmax - rng.uniform(0.2, 0.35)))
    return P, {"interaction": "sit", "posture": "seated"}


def _table_under(obj_posed, obj, rng):
    """A table under a watched object, its top at the object's underside:
    ``(table, half depth, the object's front, its centre)``."""
    root = obj_posed.primitives[obj.root.name]
    c = root.translation
    front = (root.matrix @ obj.root.matrix.T) @ np.array([0.0, 0.0, 1.0])
    front[1] = 0
    front /= np.linalg.norm(front)
    top = float(_points(obj_posed)[:, 1].min())
    half_d = rng.uniform(0.35, 0.45)
    return furniture.table((c[0], c[2]), _yaw_facing(front), top, rng.uniform(0.5, 0.7), half_d), half_d, front, c


def _seated_watch_pose(obj_posed, obj, rng):
    """Seated on a chair at a table, the object on the table in front, the
    hands on the table beside it; returns the pose, the scene record and
    the furniture (the table under the object, the chair)."""
    h = _human()
    tab, half_d, front, c = _table_under(obj_posed, obj, rng)
    d = half_d + rng.uniform(0.2, 0.35)
    pos = c + d * front + np.cross([0, 1, 0], front) * rng.uniform(-0.15, 0.15)
    yaw = _yaw_facing(-front)
    rng.uniform(0.42, 0.5)  # the seat's height once; drawn still, so that the scene's later draws stay as they were
    P = _base_human(rng)
    _seated_legs(P, rng)
    for side, sign in (("left", -1), ("right", 1)):
        _set(P, f"{side}_upper_arm.ry", sign * rng.uniform(25, 45))
        _set(P, f"{side}_upper_arm.rz", sign * rng.uniform(55, 70))
        _set(P, f"{side}_forearm.ry", sign * rng.uniform(50, 80))
    _set(P, "neck.rx", rng.uniform(5, 25))
    _place(P, yaw + rng.normal(0, 6 * RAD), (pos[0], 1.0, pos[2]))
    seat = _seat(h, P)
    chair_at = np.array([P["tx"].value, P["tz"].value]) - 0.08 * front[[0, 2]]
    return P, {"interaction": "watch", "posture": "seated"}, tab + furniture.chair(chair_at, yaw, seat)


def _watch_pose(obj_posed, obj, rng):
    h = _human()
    c = obj_posed.primitives[obj.root.name].translation
    R0 = obj_posed.primitives[obj.root.name].matrix @ obj.root.matrix.T
    front = R0 @ np.array([0.0, 0.0, 1.0])
    front[1] = 0
    front /= np.linalg.norm(front)
    d = rng.uniform(0.7, 1.6)
    lateral = np.cross([0, 1, 0], front) * rng.uniform(-0.3, 0.3)
    pos = c + d * front + lateral
    P = _base_human(rng)
    _set(P, "neck.rx", rng.uniform(5, 25))
    _set(P, "head.rx", rng.uniform(5, 20))
    to = c - pos
    to[1] = 0
    _place(P, _yaw_facing(to / np.linalg.norm(to)), (pos[0], 1.0, pos[2]))
    _to_floor(h, P)
    return P, {"interaction": "watch", "posture": "standing"}


def _hold_pose(obj, po, rng):
    """Pose the human with both arms forward, then place the object between
    the hands and reach the hands to its sides (or handles)."""
    h = _human()
    P = _base_human(rng)
    _set(P, "left_upper_arm.ry", -rng.uniform(45, 70))
    _set(P, "right_upper_arm.ry", rng.uniform(45, 70))
    _set(P, "left_upper_arm.rz", -rng.uniform(25, 45))
    _set(P, "right_upper_arm.rz", rng.uniform(25, 45))
    _set(P, "left_forearm.ry", -rng.uniform(40, 80))
    _set(P, "right_forearm.ry", rng.uniform(40, 80))
    yaw = rng.uniform(-math.pi, math.pi)
    _place(P, yaw, (0.0, 1.0, 0.0))
    _to_floor(h, P)
    f = np.array([math.sin(yaw), 0.0, math.cos(yaw)])
    left = _left_of(yaw)
    mid = 0.5 * (wrist_position(h, P, "left") + wrist_position(h, P, "right"))
    if obj.name == "big_scissors":
        R = yaw_matrix(yaw - math.pi / 2) @ matrix_from_axis_angle([rng.normal(0, 0.15), 0, 0])
        centre = mid + 0.32 * f
    else:
        R = yaw_matrix(yaw + math.pi)
        if obj.name == "book":
            R = R @ matrix_from_axis_angle([-rng.uniform(20, 50) * RAD, 0, 0])
        lift = obj.root.size[1] if obj.name != "book" else 0.05
        centre = mid + 0.05 * f + np.array([0, lift, 0])
    set_root_pose(po, R, centre)
    posed = obj.pose(po)
    if obj.name == "big_scissors":
        targets = {"right": np.asarray(posed.point(obj.root.name, [-0.3, 0, 0])).ravel(),
                   "left": posed.handles()[obj.leaves[0].name]}
    else:
        half = float(np.max(posed.primitives[obj.root.name].size[[0, 2]]))
        targets = {"left": centre + half * left, "right": centre - half * left}
    dist = {}
    for side, tgt in targets.items():
        P, dist[side] = reach(h, P, side, tgt)
    return P, {"interaction": "hold", "hand_to_object_m": dist, "posture": "standing"}


#: The share of scenes of a contact category whose person does not touch the
#: object (standing by, turned away, passing by), and the share of cameras
#: below or above the usual elevations.
NONCONTACT_FRACTION = 0.3
ODD_CAMERA_FRACTION = 0.2
#: Postures beyond standing: the share of the people apart from the object
#: who sit on a chair, of the watched object's people who sit at a table
#: (the object on it), and of the squatting categories' people who kneel.
SEATED_APART_FRACTION = 0.3
SEATED_WATCH_FRACTION = 0.5
KNEEL_FRACTION = 0.4
#: The share of scenes with a counter between the camera and the pair (it
#: hides their lower parts; it is neither the person nor the object).
OCCLUDER_FRACTION = 0.2
#: The lowest camera elevation (degrees) for an object on a table.
TABLE_MIN_ELEVATION_DEG = 10.0


def _above_table(el):
    """A camera elevation (radians) for an object on a table: the usual band
    (-10..40 degrees) squeezed onto TABLE_MIN_ELEVATION_DEG..40, a low camera
    (-25..-10) turned into a high one (40..65)."""
    d = math.degrees(el)
    if d < -10.0:
        return math.radians(40.0 + (d + 25.0) / 15.0 * 25.0)
    return math.radians(TABLE_MIN_ELEVATION_DEG + (min(d, 40.0) + 10.0) / 50.0 * (40.0 - TABLE_MIN_ELEVATION_DEG))
#: A hand whose surface comes this close (metres) to the object's surface
#: is in contact in the ground truth.
CONTACT_GT_M = 0.05


def _horizontal_radius(posed, centre):
    pts = _points(posed)
    return float(np.max(np.linalg.norm((pts - centre)[:, [0, 2]], axis=1)))


def _apart_pose(obj_posed, obj, rng, seated=False):
    """A person who does not touch the object: standing by it, turned away
    from it, passing by, or (``seated``) seated on a chair beside it, clear
    of it by 0.3 to 1.5 m.  Returns the pose, the scene record and the
    furniture (the chair)."""
    h = _human()
    c = obj_posed.primitives[obj.root.name].translation
    kind = ("stand_by", "turned_away", "pass_by")[rng.integers(3)]
    if seated:
        kind = "seated"
    clear = _horizontal_radius(obj_posed, c) + 0.25
    d = clear + (rng.uniform(0.3, 1.0) if kind != "pass_by" else rng.uniform(0.8, 1.5))
    az = rng.uniform(-math.pi, math.pi)
    out = np.array([math.sin(az), 0.0, math.cos(az)])
    pos = c + d * out
    P = _base_human(rng)
    if kind == "stand_by":
        yaw = rng.uniform(-math.pi, math.pi)
    elif kind == "turned_away":
        yaw = _yaw_facing(out) + rng.normal(0, 15 * RAD)
    elif kind == "pass_by":  # walking past: facing along the tangent, mid-stride
        yaw = _yaw_facing(np.cross([0.0, 1.0, 0.0], out)) + rng.normal(0, 10 * RAD)
        stride = rng.uniform(15, 30)
        _set(P, "left_thigh.rx", -stride)
        _set(P, "right_thigh.rx", stride)
        _set(P, "left_shin.rx", rng.uniform(5, 25))
        _set(P, "right_shin.rx", rng.uniform(5, 25))
    if kind == "seated":
        yaw = rng.uniform(-math.pi, math.pi)
        rng.uniform(0.42, 0.55)  # the seat's height once (see _seated_watch_pose)
        _seated_legs(P, rng)
        _place(P, yaw, (pos[0], 1.0, pos[2]))
        seat = _seat(h, P)
        facing = np.array([math.sin(yaw), math.cos(yaw)])
        return P, {"interaction": "apart", "apart": kind, "posture": "seated"}, furniture.chair(
            np.array([pos[0], pos[2]]) + 0.08 * facing, yaw, seat)
    _place(P, yaw, (pos[0], 1.0, pos[2]))
    _to_floor(h, P)
    return P, {"interaction": "apart", "apart": kind, "posture": "standing"}, []


def _dense_surface(posed, names=None):
    from ..geometry import superquadric as sq

    return np.vstack([sq.mesh_arrays(p.size, p.eps, p.translation, p.matrix, 24, 48)[0]
                      for n, p in posed.primitives.items() if names is None or n in names])


def hand_contact(human_posed, object_posed, threshold=CONTACT_GT_M):
    """Per-hand contact of posed models: ``{"left": bool, "right": bool,
    "left_m": d, "right_m": d}``, ``d`` the smallest distance (metres)
    between the hand's surface and the object's (dense surface samples)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(_dense_surface(object_posed))
    out = {}
    for side in ("left", "right"):
        d = float(tree.query(_dense_surface(human_posed, {f"{side}_hand"}))[0].min())
        out[side], out[f"{side}_m"] = bool(d <= threshold), d
    return out


# --------------------------------------------------------------------------
def jittered_template(name, rng, eps_jitter=0.15):
    """The category's template with each part's shape exponents scaled by a
    factor in ``1 +- eps_jitter`` (clipped to the bounds)."""
    data = copy.deepcopy(template_data(name))
    for p in data["parts"]:
        e = np.asarray(p["eps"]) * rng.uniform(1 - eps_jitter, 1 + eps_jitter, 2)
        p["eps"] = np.clip(e, constants.EPS_MIN, constants.EPS_MAX).tolist()
    return Template(data)


def _object_world(obj, rng):
    """Object parameters in the world: size jitter, a part state, on its support."""
    po = obj.parameters()
    for p in obj.parts:
        for ax in ("sx", "sy", "sz"):
            po.set(f"{p.name}.{ax}", rng.uniform(0.8, 1.2))
    for leaf in obj.leaves:
        lo, hi = leaf.joint.limits
        q = leaf.joint.common if rng.random() < 0.2 else rng.uniform(lo, hi)
        if obj.interaction == "sit":
            q = rng.uniform(0.9 * hi, hi)  # one sits on an open bed
        po.set(f"{leaf.name}.q", q)
    sup = obj.data.get("support_height")
    if sup is not None:
        a_y = float(np.abs(obj.root.matrix @ obj.root.size)[1])
        y = sup + a_y * (po[f"{obj.root.name}.sy"].value - 1.0)
        _place(po, 0.0, (0.0, y, 0.0))
    return po


def _visible_fraction(points, camera):
    uv = camera.project(points)
    ok = (points[:, 2] > 0.05) & (uv[:, 0] >= 0) & (uv[:, 0] < camera.width) & (uv[:, 1] >= 0) & (uv[:, 1] < camera.height)
    return float(ok.mean())


def _rest_on_floor(obj, po, rng):
    """Lay an object that nobody holds on the floor, on its broadest face:
    the root part's thinnest axis (jittered size) up, a random yaw, and the
    posed object lowered until its lowest surface point is on the floor
    (y = 0), its moving parts at their states.  Returns ``po``."""
    size = obj.root.size * np.array([po[f"{obj.root.name}.s{a}"].value for a in "xyz"])
    thin = obj.root.matrix[:, int(np.argmin(size))]
    R = yaw_matrix(rng.uniform(-math.pi, math.pi)) @ matrix_turning(thin, (0.0, 1.0, 0.0))
    set_root_pose(po, R, (0.0, 0.0, 0.0))
    return _to_floor(obj, po, names=None)


def _interaction(obj, po, rng, third, apart, seated_apart, seated_watch, kneel):
    """The person's pose for the scene's kind, its record and the furniture
    it uses (world frame); ``po`` may move (an object at rest on the
    floor).  ``third`` draws what the scenes before furniture did not."""
    kind = obj.interaction
    if apart and kind != "watch":
        if obj.data.get("support_height") is None:  # not held: it lies on the floor
            _rest_on_floor(obj, po, rng)
        return _apart_pose(obj.pose(po), obj, rng, seated=seated_apart)
    if kind == "hold":
        return (*_hold_pose(obj, po, rng), [])
    posed = obj.pose(po)
    if kind == "sit":
        return (*_sit_pose(posed, obj, rng), [])
    if kind == "watch":
        if seated_watch:
            return _seated_watch_pose(posed, obj, rng)
        return (*_watch_pose(posed, obj, rng), _table_under(posed, obj, third)[0])
    squat = kind == "squat"
    return (*_reach_pose(posed, obj, rng, crouch=rng.uniform(0.6, 0.9) if squat else None, kneel=squat and kneel), [])


def _counter_between(eye, person, rng):
    """A counter across the line from the ``person`` (a world point) to the
    camera at ``eye``, 0.4 to 0.8 m in front of the person."""
    to = (eye - person) * np.array([1.0, 0.0, 1.0])
    to /= max(np.linalg.norm(to), 1e-9)
    at = person + rng.uniform(0.4, 0.8) * to
    return furniture.counter((at[0], at[2]), _yaw_facing(to), rng.uniform(0.5, 0.95), rng.uniform(0.6, 1.2))


def _streams(category, index, seed):
    """The scene's random streams and what the side and third streams draw.

    ``rng`` draws the object, the person and the view; the scene's kind and
    its camera's band come from a stream of their own (``side``), postures
    and furniture from a third (``third``), so that the scenes without them
    are drawn as they were before those existed.  Returns ``(rng, side,
    third, flags)``, flags a dict of booleans."""
    key = [int(seed), CATEGORIES.index(category), int(index)]
    rng = np.random.default_rng(key)
    side = np.random.default_rng([*key, 7])
    flags = {"apart": side.random() < NONCONTACT_FRACTION, "odd_camera": side.random() < ODD_CAMERA_FRACTION}
    third = np.random.default_rng([*key, 11])
    for name, share in (("seated_apart", SEATED_APART_FRACTION), ("seated_watch", SEATED_WATCH_FRACTION),
                        ("kneel", KNEEL_FRACTION), ("occluder", OCCLUDER_FRACTION)):
        flags[name] = third.random() < share
    return rng, side, third, flags


def _to_camera(P, R_wc, t_wc):
    """A copy of the parameters ``P`` with its root pose in the camera's frame."""
    Pc = P.copy()
    R = matrix_from_axis_angle([P[f"rot_{a}"].value for a in "xyz"])
    set_root_pose(Pc, *world_to_camera_pose(R, [P[f"t{a}"].value for a in "xyz"], R_wc, t_wc))
    return Pc


def _elevation(rng, side, odd_camera, interaction):
    """A camera elevation (radians): -10..40 degrees, or for an odd camera
    a low (-25..-10) or a high (40..65) one; above the table of a watched
    object."""
    el = rng.uniform(-10, 40) * RAD
    if odd_camera:
        el = (rng.uniform(-25, -10) if side.random() < 0.5 else rng.uniform(40, 65)) * RAD
    if interaction == "watch":  # an object on a table: a camera below its top sees only the table
        el = _above_table(el)
    return el


def _eye_in_view(centre, dist, az, el, pts_h, pts_o, world_o, cam):
    """The camera's position and pose at azimuth ``az`` and elevation
    ``el``: ``dist`` from ``centre``, moved back until at least half of
    each model's points are in view and the eye is outside the object.
    Returns ``(eye, R_wc, t_wc, dist)``."""
    for _ in range(8):
        eye = centre + dist * np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
        R_wc, t_wc = look_at(eye, centre)
        ch, co = pts_h @ R_wc.T + t_wc, pts_o @ R_wc.T + t_wc
        inside = any(float(p.implicit(eye[None])[0]) < 1.2 for p in world_o.primitives.values())
        if _visible_fraction(ch, cam) >= 0.5 and _visible_fraction(co, cam) >= 0.5 and not inside:
            break
        dist *= 1.15
    return eye, R_wc, t_wc, dist


def _choose_view(h, obj, ph, po, world_f, cam, rng, side, third, flags):
    """Up to 12 cameras on a full circle of azimuth, the first that sees at
    least 30% of the person and of the object (a counter between person and
    camera in the occluder scenes, dropped once it hid too much); else the
    last.  Returns ``(view, attempts)``, view a dict of the posed models in
    the camera's frame, the furniture, the angles, the distance, the
    visible fractions and the depth-tested render."""
    world_h, world_o = h.pose(ph), obj.pose(po)
    pts_h, pts_o = _points(world_h), _points(world_o)
    allp = np.vstack([pts_h, pts_o])
    centre = 0.5 * (pts_h.mean(0) + pts_o.mean(0)) + rng.normal(0, 0.05, 3)
    radius = np.linalg.norm(allp - centre, axis=1).max()
    fov = 2 * math.atan(0.5 * cam.width / cam.K[0, 0])
    occluder = flags["occluder"]
    for attempt in range(12):
        az = rng.uniform(-math.pi, math.pi)
        el = _elevation(rng, side, flags["odd_camera"], obj.interaction)
        dist = radius / math.sin(fov / 2) * rng.uniform(0.75, 1.05)
        eye, R_wc, t_wc, dist = _eye_in_view(centre, dist, az, el, pts_h, pts_o, world_o, cam)
        ph_c, po_c = _to_camera(ph, R_wc, t_wc), _to_camera(po, R_wc, t_wc)
        mh, mo = h.pose(ph_c), obj.pose(po_c)
        extra = _counter_between(eye, pts_h.mean(0), third) if occluder else []
        fur = furniture.moved(world_f + extra, R_wc, t_wc)
        seen = render(_models(mh, mo, list(fur)), cam)  # the image's render, made once
        vis_h, vis_o = visible_fractions(seen.instance, list(mh.primitives.values()),
                                         list(mo.primitives.values()), cam)
        view = dict(ph=ph_c, po=po_c, mh=mh, mo=mo, fur=fur, az=az, el=el, dist=dist, vis_h=vis_h, vis_o=vis_o,
                    seen=seen)
        if vis_o >= 0.3 and vis_h >= 0.3:
            break
        occluder = False  # it hid too much: the next cameras go without it
    return view, attempt + 1


def make_scene(category, index, seed, size=256, noise=NoiseModel()) -> Scene:
    """Generate one scene (deterministic in ``(category, index, seed)``)."""
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}; valid: {', '.join(CATEGORIES)}")
    rng, side, third, flags = _streams(category, index, seed)
    h = _human()
    obj = jittered_template(category, rng)
    po = _object_world(obj, rng)
    ph, info, world_f = _interaction(obj, po, rng, third, flags["apart"], flags["seated_apart"],
                                     flags["seated_watch"], flags["kneel"])
    f = constants.default_focal(size, size) * rng.uniform(0.85, 1.2)
    cam = Camera(np.array([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1.0]]), size, size)
    v, attempts = _choose_view(h, obj, ph, po, world_f, cam, rng, side, third, flags)
    info["contact"] = hand_contact(v["mh"], v["mo"])
    info["occluder"] = bool(len(v["fur"]) > len(world_f))
    view = dict(azimuth_deg=math.degrees(v["az"]), elevation_deg=math.degrees(v["el"]), distance_m=float(v["dist"]),
                visible_fraction_human=float(v["vis_h"]), visible_fraction_object=float(v["vis_o"]),
                attempts=attempts)
    return _finish(f"{category}_{index:04d}", category, rng, size, noise, obj, h, v["ph"], v["po"], v["mh"], v["mo"],
                   cam, {**info, **view}, v["fur"], third, v["seen"])


def visible_fractions(instance, human, obj, cam):
    """The shares of the person's and the object's silhouettes that the
    image shows.

    Each one's pixels in the scene's depth-tested render (the renderer that
    makes the image) over its pixels rendered alone.  The fast renderer's
    painter's order (by each primitive's centre) would count a person behind
    a car's near side as seen.

    Parameters
    ----------
    instance : (H, W) int array
        The scene's instance image (:func:`sqfit.render.render`: 1 the
        person, 2 the object, 3 furniture, which hides but is not counted).
    human, obj : list of Superquadric
        The person's and the object's primitives, in the camera's frame.
    cam : Camera

    Returns
    -------
    tuple of float
        ``(human, object)``, each in [0, 1] (0 for a model out of view).
    """
    out = []
    for i, prims in ((1, human), (2, obj)):
        alone = render([(i, prims)], cam).instance == i
        out.append(float(np.count_nonzero(instance == i) / max(np.count_nonzero(alone), 1)))
    return tuple(out)


def _models(mh, mo, fur):
    """The renderers' models: person (1), object (2) and furniture (3)."""
    models = [(1, list(mh.primitives.values())), (2, list(mo.primitives.values()))]
    return models + [(3, fur)] if fur else models


def _model_gt(posed, params):
    return {"primitives": posed.records(),
            "parameters": {p.name: p.value for p in params}}


def _iuv_image(r, gt_human, gt_object, n_h):
    """The true IUV image of the render ``r``: part index (the person's
    parts from 1, the object's after the ``n_h`` of the person's, 0 the
    background) and the UV coordinates at 0..255."""
    iuv = np.zeros((*r.instance.shape, 3), np.uint8)
    iuv[..., 0] = np.where(gt_human, r.part + 1, np.where(gt_object, r.part + 1 + n_h, 0))
    iuv[..., 1] = np.round(255 * np.nan_to_num(r.uv[..., 0])).astype(np.uint8)
    iuv[..., 2] = np.round(255 * np.nan_to_num(r.uv[..., 1])).astype(np.uint8)
    return iuv


def _finish(sid, category, rng, size, noise, obj, h, ph, po, mh, mo, cam, info, fur, third, r):
    """The scene's image, masks, keypoints and ground truth from the chosen
    view and ``r``, its depth-tested render."""
    bg = appearance.background((size, size), rng)
    base = rng.uniform(0.1, 0.9, 3)
    alb_o = np.tile(base, (len(obj.parts), 1))  # one material for all parts
    alb_f = third.uniform(0.2, 0.7, 3) if fur else None
    image = appearance.shade(r, appearance.human_albedo(h.part_names, rng), alb_o, bg, rng, alb_f)

    gt_human, gt_object = r.instance == 1, r.instance == 2
    parts = {f"human/{n}": gt_human & (r.part == i) for i, n in enumerate(h.part_names)}
    parts.update({f"object/{n}": gt_object & (r.part == i) for i, n in enumerate(obj.part_names)})
    masks = {"human": corrupt_mask(gt_human, rng, noise), "object": corrupt_mask(gt_object, rng, noise)}

    kp3 = mh.keypoints()
    kp2 = cam.project(kp3)
    det, kinfo = detect_keypoints(kp2, kp3[:, 2], r.depth, rng, noise)
    n_h = len(h.part_names)
    iuv = _iuv_image(r, gt_human, gt_object, n_h)

    R_obj = matrix_from_axis_angle([po[f"rot_{a}"].value for a in "xyz"])
    gt = {
        "id": sid,
        "category": category,
        "human": {**_model_gt(mh, ph), "height": constants.HUMAN_HEIGHT,
                  "keypoints_3d": kp3.tolist(), "keypoints_2d": kp2.tolist()},
        "object": {**_model_gt(mo, po), "part_states": obj.part_states(po),
                   "rotation": quaternion_from_matrix(R_obj).tolist(),
                   "translation": [po[f"t{a}"].value for a in "xyz"],
                   "joint_types": {p.name: p.joint.type for p in obj.leaves}},
        "contact": info.get("contact"),
        "furniture": furniture.records(fur),
        "camera": cam.to_dict(),
        "iuv_index": {"background": 0, "human": {n: i + 1 for i, n in enumerate(h.part_names)},
                      "object": {n: i + 1 + n_h for i, n in enumerate(obj.part_names)}},
        "scene": {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in info.items()
                  if not isinstance(v, dict)} | {k: v for k, v in info.items() if isinstance(v, dict)},
        "keypoint_noise": {k: v.astype(int).tolist() for k, v in kinfo.items()},
    }
    return Scene(sid, category, image, cam, masks, det, gt,
                 {"human": gt_human, "object": gt_object, "parts": parts}, iuv, r.depth, info)


# --------------------------------------------------------------------------
# whole datasets
def split_ids(category, n, seed, train_fraction=0.7):
    """Deterministic train/test ids of one category."""
    rng = np.random.default_rng([int(seed), CATEGORIES.index(category), 7919])
    order = rng.permutation(n)
    n_train = int(round(train_fraction * n))
    ids = [f"{category}_{i:04d}" for i in range(n)]
    return sorted(ids[i] for i in order[:n_train]), sorted(ids[i] for i in order[n_train:])


def _task(args):
    import time

    from .format import write_sample

    category, index, seed, size, out = args
    t = time.perf_counter()
    scene = make_scene(category, index, seed, size)
    write_sample(out / "samples" / scene.id, scene)
    return scene.id, time.perf_counter() - t


def _check_synth_arguments(cats, per_category, seed, train_fraction):
    """ValueError naming the first bad argument of :func:`synthesize`."""
    for c in cats:
        if c not in CATEGORIES:
            raise ValueError(f"unknown category {c!r}; valid: {', '.join(CATEGORIES)}")
    if int(per_category) < 1:
        raise ValueError(f"per_category must be >= 1, got {per_category}")
    if int(seed) < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    if not (0.0 <= train_fraction <= 1.0):
        raise ValueError(f"train_fraction must lie in [0, 1], got {train_fraction}")


def _prepare_folder(out, overwrite):
    """Empty ``samples`` and ``splits`` folders under ``out``; a dataset
    already there is removed only with ``overwrite``."""
    import shutil

    if (out / "dataset.json").exists():
        if not overwrite:
            raise FileExistsError(f"{out} already holds a dataset; pass overwrite=True (--overwrite) to replace it")
        for sub in ("samples", "splits"):
            shutil.rmtree(out / sub, ignore_errors=True)
        (out / "dataset.json").unlink()
    (out / "samples").mkdir(parents=True, exist_ok=True)
    (out / "splits").mkdir(exist_ok=True)


def _run_tasks(tasks, workers, progress):
    """Each scene's seconds, the scenes made in ``workers`` processes."""
    import multiprocessing as mp
    import os

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), unit="scene", desc="sqfit synth")
    seconds = []
    if workers > 1:
        ctx = mp.get_context("fork") if hasattr(os, "fork") else mp.get_context("spawn")
        with ctx.Pool(int(workers)) as pool:
            for _sid, dt in pool.imap_unordered(_task, tasks, chunksize=1):
                seconds.append(dt)
                if bar:
                    bar.update()
    else:
        for t in tasks:
            seconds.append(_task(t)[1])
            if bar:
                bar.update()
    if bar:
        bar.close()
    return seconds


def _write_splits(out, cats, per_category, seed, train_fraction):
    """``splits/train.txt`` and ``splits/test.txt``; returns the counts per
    category."""
    train, test, counts = [], [], {}
    for c in cats:
        tr, te = split_ids(c, int(per_category), seed, train_fraction)
        train += tr
        test += te
        counts[c] = {"train": len(tr), "test": len(te)}
    (out / "splits" / "train.txt").write_text("".join(f"{i}\n" for i in train))
    (out / "splits" / "test.txt").write_text("".join(f"{i}\n" for i in test))
    return counts


def synthesize(out, per_category, seed, size=256, workers=1, overwrite=False, train_fraction=0.7,
               categories=None, progress=True):
    """Generate a dataset folder (see docs/dataset.md).

    Returns the dataset.json dict.  Raises FileExistsError when ``out``
    already holds a dataset and ``overwrite`` is False.
    """
    import time
    from pathlib import Path

    from .. import __version__
    from .format import FORMAT_NAME, FORMAT_VERSION, write_json

    out = Path(out)
    cats = list(categories or CATEGORIES)
    _check_synth_arguments(cats, per_category, seed, train_fraction)
    _prepare_folder(out, overwrite)
    tasks = [(c, i, int(seed), int(size), out) for c in cats for i in range(int(per_category))]
    t0 = time.perf_counter()
    seconds = _run_tasks(tasks, workers, progress)
    wall = time.perf_counter() - t0
    counts = _write_splits(out, cats, per_category, seed, train_fraction)
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "categories": cats,
        "counts": counts,
        "total": len(tasks),
        "generator": {"name": "sqfit synth", "sqfit_version": __version__, "seed": int(seed),
                      "per_category": int(per_category), "size": int(size),
                      "train_fraction": train_fraction, "noise": NoiseModel().to_dict()},
        "timing": {"wall_seconds": wall, "workers": int(workers),
                   "median_scene_seconds": float(np.median(seconds))},
    }
    write_json(out / "dataset.json", meta)
    return meta

