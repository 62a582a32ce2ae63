"""Templates: a tree of superquadric parts loaded from JSON data files.

Object templates (one per category) have one root part and leaves that turn
about (``revolute``) or slide along (``prismatic``) a predefined axis through
a pivot, both given in the root part's frame.  The human template is a deeper
tree of ball joints (``ball``, three Euler XYZ angles with per-axis limits).

Canonical frame of every template: +y up, +z front (the side a person faces
the object from, or the direction a person faces), +x completing a right-
handed frame.  Revolute limits are stored in degrees in the JSON and are
radians in memory; prismatic limits are metres.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..geometry.rotations import matrix_from_quaternion
from ..geometry.primitive import Superquadric, check_eps, check_quaternion, check_size
from . import articulated
from .articulated import Parameter, Parameters

CATEGORIES = (
    "door", "refrigerator", "microwave", "trashcan", "cardboard", "drawer",
    "car_trunk", "car_hood", "washing_machine", "oven", "dishwasher", "storage",
    "murphy_bed", "book", "car_door", "big_scissors", "laptop", "pizza_box",
)

#: Rest rotation of the default pose: canonical (+y up, +z front) to the
#: camera frame (y down, z forward) with the front facing the camera.
FACING_CAMERA = (math.pi, 0.0, 0.0)


@dataclass(frozen=True)
class Joint:
    """How a part moves relative to its parent."""

    type: str  # "revolute", "prismatic", "ball" or "free" (the root)
    axis: np.ndarray | None = None  # unit, parent (root) frame
    pivot: np.ndarray | None = None  # root frame, metres
    limits: np.ndarray | None = None  # (2,) radians or metres, (3, 2) radians for ball
    common: float | None = None  # most common state
    center: np.ndarray | None = None  # ball / free: joint centre in the rest frame

    @property
    def unit(self) -> str:
        return "m" if self.type == "prismatic" else "rad"


@dataclass(frozen=True)
class Part:
    """One primitive of a template in its rest pose (template frame)."""

    name: str
    parent: str | None
    size: np.ndarray
    eps: np.ndarray
    translation: np.ndarray
    rotation: np.ndarray
    joint: Joint
    handle: np.ndarray | None = None
    matrix: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "matrix", matrix_from_quaternion(self.rotation))

    def primitive(self) -> Superquadric:
        return Superquadric(self.size, self.eps, self.translation, self.rotation)


def _arr(d, key, n, where):
    if key not in d:
        raise ValueError(f"{where}: missing {key!r}")
    a = np.asarray(d[key], dtype=float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{where}: {key} must be {n} finite numbers, got {d[key]!r}")
    return a


def _direction(v, where):
    """A unit 3-vector from template data ``v``."""
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-9:
        raise ValueError(f"{where}: each must be 3 finite numbers, not all zero, got {v!r}")
    return a / np.linalg.norm(a)


@dataclass(frozen=True)
class Symmetry:
    """A half turn of an object's root that leaves the object's shape as it
    was, its leaves exchanged as ``leaves`` says: two poses the image cannot
    tell apart (the cardboard box turned about its up axis, the front flap
    where the back flap was)."""

    turn: np.ndarray  # (3, 3) rotation, template frame
    leaves: dict  # leaf name -> the leaf whose state it takes (every leaf)


def _parse_symmetry(d, template, leaves):
    """The :class:`Symmetry` of a ``symmetries`` record ``{"half_turn":
    axis, "swap": [[leaf, leaf], ...]}``, its leaves checked: each pair of
    the same joint type, no leaf in two pairs."""
    where = f"template {template}: symmetries"
    a = _direction(d.get("half_turn"), f"{where}: half_turn")
    mapping = {n: n for n in leaves}
    for pair in d.get("swap", []):
        if len(pair) != 2 or any(n not in leaves for n in pair) or len({*pair}) != 2:
            raise ValueError(f"{where}: each swap must name two different leaves of {sorted(leaves)}, got {pair!r}")
        if leaves[pair[0]].joint.type != leaves[pair[1]].joint.type:
            raise ValueError(f"{where}: swapped leaves {pair!r} must have the same joint type")
        if any(mapping[n] != n for n in pair):
            raise ValueError(f"{where}: leaf in two swaps: {pair!r}")
        mapping[pair[0]], mapping[pair[1]] = pair[1], pair[0]
    return Symmetry(turn=2.0 * np.outer(a, a) - np.eye(3), leaves=mapping)


def _parse_joint(d, kind, where):
    if d is None:
        return Joint("free", center=np.zeros(3))
    t = d.get("type")
    if t in ("revolute", "prismatic"):
        axis = _arr(d, "axis", 3, where)
        axis = axis / np.linalg.norm(axis)
        lim = _arr(d, "limits", 2, where)
        common = float(d.get("common", lim[0]))
        if t == "revolute":
            lim, common = np.radians(lim), math.radians(common)
        if not (lim[0] <= common <= lim[1]):
            raise ValueError(f"{where}: common state {common} outside limits {lim.tolist()}")
        return Joint(t, axis=axis, pivot=_arr(d, "pivot", 3, where), limits=lim, common=common)
    if t == "ball":
        lim = np.radians(np.asarray(d["limits"], float))
        if lim.shape != (3, 2) or np.any(lim[:, 0] > lim[:, 1]):
            raise ValueError(f"{where}: ball limits must be 3 [min, max] pairs in degrees")
        return Joint("ball", limits=lim, center=_arr(d, "center", 3, where))
    if t == "free":
        return Joint("free", center=_arr(d, "center", 3, where) if "center" in d else np.zeros(3))
    raise ValueError(f"{where}: joint type must be revolute, prismatic, ball or free, got {t!r}")


def _parse_part(p, i, template, kind):
    """The :class:`Part` of the ``i``-th part record ``p`` of template
    ``template``, its fields checked."""
    where = f"template {template}, part {p.get('name', i)}"
    return Part(
        name=p["name"],
        parent=p.get("parent"),
        size=check_size(p["size"], f"{where}: size"),
        eps=check_eps(p["eps"], f"{where}: eps"),
        translation=_arr(p, "translation", 3, where),
        rotation=check_quaternion(p.get("rotation", [1, 0, 0, 0]), f"{where}: rotation"),
        joint=_parse_joint(p.get("joint"), kind, where),
        handle=_arr(p, "handle", 3, where) if p.get("handle") is not None else None,
    )


def _check_tree(parts, template, kind):
    """Raise ValueError unless ``parts`` form a tree: unique names, parents
    before their children, one root; for an object, the root at the origin
    and every other part a leaf on it by a revolute or prismatic joint."""
    names = [p.name for p in parts]
    if len(set(names)) != len(names):
        raise ValueError(f"template {template}: part names must be unique")
    seen = set()
    for p in parts:
        if p.parent is not None and p.parent not in seen:
            raise ValueError(f"template {template}: parent {p.parent!r} of {p.name!r} must come first")
        seen.add(p.name)
    roots = [p for p in parts if p.parent is None]
    if len(roots) != 1:
        raise ValueError(f"template {template}: needs exactly one root part, got {len(roots)}")
    if kind != "object":
        return
    for p in parts[1:]:
        if p.parent != roots[0].name or p.joint.type not in ("revolute", "prismatic"):
            raise ValueError(
                f"template {template}: leaf {p.name!r} must hang from the root by a "
                "revolute or prismatic joint"
            )
    if np.linalg.norm(roots[0].translation) > 1e-9:
        raise ValueError(f"template {template}: the root part must sit at the origin")


class Template:
    """A tree of superquadric parts with its joints.

    An object has one root part (rotation, translation and per-axis scale)
    and leaf parts that turn about or slide along their joint's axis within
    its limits; the human is a 20-part tree.  Use :func:`load_template`
    rather than the constructor.

    Parameters
    ----------
    data : dict
        The template's JSON data (``sqfit/templates/data/<name>.json``).

    Examples
    --------
    >>> t = load_template("laptop")
    >>> t.part_names, [p.joint.type for p in t.leaves]
    (['base', 'lid'], ['revolute'])
    >>> P = t.parameters()
    >>> P.set("lid.q", 1.2)
    >>> sorted(t.pose(P).primitives)
    ['base', 'lid']
    """

    def __init__(self, data: dict):
        self.data = data
        self.name = data["name"]
        self.kind = data.get("kind", "object")
        if self.kind not in ("object", "human"):
            raise ValueError(f"template {self.name}: kind must be 'object' or 'human'")
        parts = [_parse_part(p, i, self.name, self.kind) for i, p in enumerate(data["parts"])]
        _check_tree(parts, self.name, self.kind)
        self.parts = parts
        self._by_name = {p.name: p for p in parts}
        self.up = np.asarray(data.get("up", [0, 1, 0]), float)
        self.front = np.asarray(data.get("front", [0, 0, 1]), float)
        self.scale_range = tuple(float(v) for v in data.get("scale_range", (0.8, 1.25)))
        self.interaction = data.get("interaction")
        self.rest_faces = [_direction(v, f"template {self.name}: rest_faces") for v in data.get("rest_faces", [])]
        self.keypoints = {
            k: (v["part"], np.asarray(v["point"], float)) for k, v in data.get("keypoints", {}).items()
        }
        leaves = {p.name: p for p in parts[1:]}
        self.symmetries = tuple(_parse_symmetry(d, self.name, leaves) for d in data.get("symmetries", []))

    # structure ---------------------------------------------------------------
    @property
    def root(self) -> Part:
        return self.parts[0]

    @property
    def leaves(self) -> list:
        return self.parts[1:]

    @property
    def part_names(self) -> list:
        return [p.name for p in self.parts]

    def part(self, name) -> Part:
        try:
            return self._by_name[name]
        except KeyError:
            raise ValueError(f"unknown part {name!r} of {self.name}; valid: {self.part_names}") from None

    # parameters --------------------------------------------------------------
    def parameters(self) -> Parameters:
        """Default parameters: the rest (or most common) pose facing the
        camera, 3 m in front of it."""
        P = Parameters()
        for ax, v in zip("xyz", FACING_CAMERA):
            P.add(Parameter(f"rot_{ax}", v, -2 * math.pi, 2 * math.pi))
        for ax, v in zip("xyz", (0.0, 0.0, 3.0)):
            P.add(Parameter(f"t{ax}", v, -1000.0, 1000.0))
        if self.kind == "object":
            lo, hi = self.scale_range
            for p in self.parts:
                for ax in ("sx", "sy", "sz"):
                    P.add(Parameter(f"{p.name}.{ax}", 1.0, lo, hi))
            for p in self.leaves:
                lim = p.joint.limits
                P.add(Parameter(f"{p.name}.q", p.joint.common, lim[0], lim[1]))
        else:
            P.add(Parameter("scale", 1.0, 0.5, 1.5, vary=False))
            for p in self.parts[1:]:
                for k, ax in enumerate(("rx", "ry", "rz")):
                    lo, hi = p.joint.limits[k]
                    P.add(Parameter(f"{p.name}.{ax}", float(np.clip(0.0, lo, hi)), lo, hi, vary=bool(hi > lo)))
        return P

    def parameters_at(self, values) -> Parameters:
        """:meth:`parameters` set to the named ``values`` (a fit result's or
        a ground truth's ``"parameters"``), each clipped into its bounds.

        >>> t = load_template("laptop")
        >>> bool(t.parameters_at({"tz": 2.0, "lid.q": 99.0})["lid.q"].value == t.part("lid").joint.limits[1])
        True
        """
        P = self.parameters()
        for name, value in values.items():
            P.set(name, value, clip=True)
        return P

    def part_states(self, params=None) -> dict:
        """Leaf joint values (radians or metres) of a parameter set."""
        values = (params or self.parameters()).values()
        return {p.name: float(values[f"{p.name}.q"]) for p in self.leaves} if self.kind == "object" else {}

    def pose(self, params=None, x=None) -> "PosedModel":
        """The posed model for ``params`` (defaults if None); ``x`` optionally
        replaces the varying values with a flat vector (numbers or CasADi)."""
        params = self.parameters() if params is None else params
        if isinstance(params, dict):
            base = self.parameters()
            for k, v in params.items():
                base.set(k, v)
            params = base
        values = params.values(x)
        fk = articulated.pose_object if self.kind == "object" else articulated.pose_human
        raw = fk(self, values)
        return PosedModel(self, values, raw, params if x is None or not _symbolic(x) else None)

    @functools.cached_property
    def fingerprint(self) -> str:
        """A digest of the template's data: equal for equal templates (the
        key of problems built on it)."""
        import hashlib

        return hashlib.sha1(json.dumps(self.data, sort_keys=True).encode()).hexdigest()

    def pose_values(self, values: dict) -> "PosedModel":
        """The posed model for named values (numbers or CasADi expressions:
        every parameter of :meth:`parameters` by name)."""
        fk = articulated.pose_object if self.kind == "object" else articulated.pose_human
        if any(_symbolic(v) for v in values.values()):
            return PosedModel(self, values, fk(self, values), None)
        params = self.parameters()
        for k, v in values.items():
            params.set(k, v)
        return PosedModel(self, params.values(), fk(self, params.values()), params)

    def __repr__(self) -> str:
        return f"Template({self.name!r}, {self.kind}, {len(self.parts)} parts)"


def _symbolic(x):
    from ..geometry.backend import is_symbolic

    return is_symbolic(x)


class PosedModel:
    """A template in one pose: ``primitives`` maps part name to
    :class:`~sqfit.Superquadric` (symbolic when the pose was)."""

    def __init__(self, template: Template, values: dict, raw: dict, params: Parameters | None):
        self.template = template
        self.values = values
        self.params = params
        self._transforms = raw.pop("__transforms__", None)
        self.raw = raw
        self.symbolic = params is None
        self.primitives = {
            name: Superquadric.from_matrix(*raw[name]) for name in template.part_names
        }

    def point(self, part_name, point_rest):
        """World position of a rest point attached to ``part_name``."""
        if self.template.kind == "object":
            return articulated.object_point(self.template, self.values, part_name, point_rest)
        return articulated.human_point(self.template, self.values, part_name, point_rest, self._transforms)

    def keypoints(self) -> np.ndarray:
        """Human COCO-17 keypoints (17, 3) in the world frame."""
        from .human import COCO17

        kp = self.template.keypoints
        return np.stack([np.asarray(self.point(*kp[name])).ravel() for name in COCO17])

    def handles(self) -> dict:
        """World positions of the leaves' handle points (objects)."""
        return {
            p.name: np.asarray(self.point(p.name, p.handle)).ravel()
            for p in self.template.leaves if p.handle is not None
        }

    def records(self) -> list:
        """Primitive records ``{"name", "size", "eps", "translation", "rotation"}``."""
        return [sq.to_record(name) for name, sq in self.primitives.items()]

    def to_trimesh(self, n_eta=24, n_omega=48):
        """A :class:`trimesh.Scene` with one named mesh per part, nested as the
        template's tree (so exported files keep separable, named parts)."""
        import trimesh

        scene = trimesh.Scene()
        base = self.template.name
        scene.graph.update(frame_to=base, frame_from=scene.graph.base_frame)
        for part in self.template.parts:
            mesh = self.primitives[part.name].to_trimesh(n_eta, n_omega)
            parent = base if part.parent is None else f"{base}/{part.parent}"
            scene.add_geometry(mesh, node_name=f"{base}/{part.name}", geom_name=f"{base}/{part.name}",
                               parent_node_name=parent)
        return scene

    def export(self, path) -> Path:
        """Write GLB, OBJ or PLY (chosen by the suffix) with named parts."""
        from .export import export_scene

        return export_scene(self.to_trimesh(), path)


@lru_cache(maxsize=None)
def template_data(name: str) -> dict:
    """The stored JSON data of template ``name`` (cached: copy before changing it)."""
    f = resources.files("sqfit.templates").joinpath("data", f"{name}.json")
    return json.loads(f.read_text())


def categories() -> list:
    """The 18 object categories, in the paper's order.

    Returns
    -------
    list of str

    Examples
    --------
    >>> len(categories()), categories()[:3]
    (18, ['door', 'refrigerator', 'microwave'])
    """
    return list(CATEGORIES)


def load_template(name: str) -> Template:
    """The template for an object category or ``"human"``.

    Parameters
    ----------
    name : str
        One of :func:`categories`, or ``"human"``.

    Returns
    -------
    Template

    Raises
    ------
    ValueError
        For an unknown name, listing the valid ones.

    Examples
    --------
    >>> load_template("refrigerator").part_names
    ['body', 'freezer_door', 'door']
    """
    valid = list(CATEGORIES) + ["human"]
    if not isinstance(name, str) or name not in valid:
        raise ValueError(f"unknown template {name!r}; valid names: {', '.join(valid)}")
    return Template(template_data(name))


def template_from_file(path) -> Template:
    """A template from a JSON file of the same format (e.g. ``sqfit convert``'s)."""
    return Template(json.loads(Path(path).read_text()))


def unseen_hinges(template, ratio):
    """The revolute leaves whose hinge no image shows: the root is narrower
    across the joint's axis than ``ratio`` times the leaf (0: none).

    The door's root is a post 15 cm across and its leaf 90 cm: the image
    shows where the leaf is turned to, but hardly how that turn splits
    between the post's and the hinge's, so a fit cannot tell the hinge's
    angle from the image.  Widths are each part's largest half extent along
    the template axes across the joint's axis (at the rest pose).

    >>> unseen_hinges(load_template("door"), 0.5), unseen_hinges(load_template("laptop"), 0.5)
    (('door',), ())
    """
    root = np.abs(template.root.matrix) @ template.root.size
    out = []
    for p in template.leaves:
        across = np.abs(p.joint.axis) < 0.5
        if p.joint.type == "revolute" and across.any():
            leaf = np.abs(p.matrix) @ p.size
            if root[across].max() < ratio * leaf[across].max():
                out.append(p.name)
    return tuple(out)


def moving_leaves(template, rigid, ratio):
    """The leaves a fit moves: none when ``rigid``, else every leaf but the
    :func:`unseen_hinges` (at ``ratio``), which stay at their common states."""
    if rigid:
        return ()
    unseen = unseen_hinges(template, ratio)
    return tuple(p.name for p in template.leaves if p.name not in unseen)
