"""What a term sees of one hypothesis: the posed models, numbers or CasADi.

Each posed quantity (primitives, surface samples, keypoints, root rotation)
is computed on first use and then shared by every term of the stage, so a
CasADi problem holds it once and the search computes it once per
evaluation.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..geometry.backend import is_symbolic
from ..geometry.rotations import matrix_from_axis_angle
from ..templates.articulated import object_point, pose_object
from ..templates.human import COCO17
from . import terms

log = logging.getLogger(__name__)

#: COCO indices of the two wrists.
WRISTS = (COCO17.index("left_wrist"), COCO17.index("right_wrist"))


def root_matrix(values):
    """The root rotation (3, 3) of named values: numbers or CasADi."""
    rv = [values["rot_x"], values["rot_y"], values["rot_z"]]
    if is_symbolic(*rv):
        import casadi as ca

        return matrix_from_axis_angle(ca.vertcat(*rv))
    return matrix_from_axis_angle(rv)


_SAID_NO_HANDLE = set()


def handle_leaves(template):
    """The moving parts of ``template`` with a handle point (template data);
    a moving part without one is left out of the handle term, which is said
    once per template at debug level."""
    missing = [p.name for p in template.leaves if p.handle is None]
    if missing and template.name not in _SAID_NO_HANDLE:
        _SAID_NO_HANDLE.add(template.name)
        log.debug("template %s: no handle point for %s; the handle term leaves them out", template.name,
                  ", ".join(missing))
    return [p for p in template.leaves if p.handle is not None]


def flat3(point):
    """A posed point (numpy (3,) or a CasADi column) as three entries."""
    return [point[k] for k in range(3)]


def _column(R, k):
    return [R[i, k] for i in range(3)]


class _Posed:
    """What both models share: the root rotation, its up axis and surface
    samples of the posed primitives ``raw``."""

    @cached_property
    def R(self):
        return root_matrix(self.values)

    @cached_property
    def up(self):
        """The model's up axis in the camera frame, three entries."""
        return _column(self.R, 1)

    @cached_property
    def samples(self):
        return terms.primitive_samples(self.raw)

    def projections(self, K):
        """The pixel coordinates ``(us, vs)`` of :attr:`samples` through the
        intrinsics ``K`` of the context's camera (computed once: the terms on
        these samples share them, and a problem their Jacobian)."""
        if not hasattr(self, "_projections"):
            self._projections = terms.sample_projections(self.samples, K)
        return self._projections

    @cached_property
    def coarse_samples(self):
        return terms.primitive_samples(self.raw, coarse=True)


class HumanPose(_Posed):
    """The posed human of named ``values``; ``floor_point`` (3,) fixes the
    floor under the feet (a fixed human), otherwise it moves with the root
    through the input ``floor_local``.  ``root_keypoints`` (17, 3), the
    keypoints in the root's frame (:func:`root_frame_keypoints`), stand in
    for the body's kinematics when only the root moves from the pose they
    were taken at (numbers only)."""

    def __init__(self, template, values, floor_point=None, root_keypoints=None, hand_local=None):
        self.template = template
        self.values = values
        self._floor_point = floor_point
        self._root_keypoints = root_keypoints
        self._hand_local = hand_local

    @cached_property
    def keypoints(self):
        """The 17 COCO keypoints, a list of (x, y, z)."""
        if self._root_keypoints is not None:
            t = np.array([self.values[f"t{a}"] for a in "xyz"], float)
            return [tuple(p) for p in t + self._root_keypoints @ np.asarray(self.R, float).T]
        return terms.human_keypoints_3d(self.template, self.values)

    @cached_property
    def wrists(self):
        return [self.keypoints[i] for i in WRISTS]

    @cached_property
    def hands(self):
        """Per hand (left, right), the places its wrist may be: the wrist
        alone, or with ``hand_local`` ((2 * m, 3) in the root's frame,
        numbers or CasADi) those ``m`` places each, moving with the root."""
        if self._hand_local is None:
            return [[w] for w in self.wrists]
        t, R, L = [self.values[f"t{a}"] for a in "xyz"], self.R, self._hand_local
        pts = [tuple(t[i] + sum(R[i, j] * L[r, j] for j in range(3)) for i in range(3)) for r in range(L.shape[0])]
        m = len(pts) // 2
        return [pts[:m], pts[m:]]

    @cached_property
    def raw(self):
        return self.template.pose_values(self.values).raw

    def floor_point(self, inputs):
        """A point of the floor under the feet, camera frame."""
        if self._floor_point is not None:
            return list(self._floor_point)
        import casadi as ca

        local = inputs.array("floor_local", (3,))
        p0 = ca.vertcat(*[self.values[f"t{a}"] for a in "xyz"]) + self.R @ ca.vertcat(*local)
        return [p0[k] for k in range(3)]


def root_frame_keypoints(template, values):
    """The 17 keypoints of the human ``template`` at named numeric ``values``
    in its root's frame (17, 3): ``R^T (k - t)``, unchanged while only the
    root moves."""
    return root_frame(terms.human_keypoints_3d(template, values), values)


def root_frame(points, values):
    """Camera-frame ``points`` (n, 3) in the frame of the root at named
    numeric ``values``: ``R^T (p - t)``."""
    t = np.array([values[f"t{a}"] for a in "xyz"], float)
    return (np.asarray(points, float).reshape(-1, 3) - t) @ np.asarray(root_matrix(values), float)


class ObjectPose(_Posed):
    """The posed object of named ``values``.  The search gives its own log
    scale (it works on it) and its fast render."""

    def __init__(self, template, values, log_scale=None, render=None):
        self.template = template
        self.values = values
        if log_scale is not None:
            self.log_scale = log_scale
        self._render = render

    @cached_property
    def raw(self):
        if any(is_symbolic(v) for v in self.values.values()):
            return self.template.pose_values(self.values).raw
        return pose_object(self.template, self.values)

    @cached_property
    def t(self):
        return [self.values[f"t{a}"] for a in "xyz"]

    @cached_property
    def scale(self):
        """The root's scale factors (sx, sy, sz)."""
        return [self.values[f"{self.template.root.name}.{a}"] for a in ("sx", "sy", "sz")]

    @cached_property
    def log_scale(self):
        import casadi as ca

        return [ca.log(s) if is_symbolic(s) else np.log(s) for s in self.scale]

    @cached_property
    def part_centres(self):
        return terms.object_part_centres(self.template, self.values)

    @cached_property
    def handles(self):
        """The handle points of the moving parts that have one, a list of
        (x, y, z) in the camera frame."""
        return [flat3(object_point(self.template, self.values, p.name, p.handle))
                for p in handle_leaves(self.template)]

    @cached_property
    def scene(self):
        """The posed parts as :class:`~sqfit.render.scene.SceneArrays` in
        the template's part order (numbers only: the search's renders)."""
        from ..render.scene import SceneArrays

        raw = [self.raw[p.name] for p in self.template.parts]
        return SceneArrays(*(np.array([r[k] for r in raw]) for k in range(4)), np.full(len(raw), 2),
                           np.arange(len(raw)), self.template.part_names)

    @cached_property
    def labels(self):
        """The fast render's part labels (H, W) (the search only)."""
        if self._render is None:
            raise ValueError("this object pose has no fast render (the search's terms need one)")
        return self._render(self.scene)

    @cached_property
    def silhouette(self):
        """The fast render's silhouette (H, W) bool (the search only)."""
        return self.labels > 0


@dataclass
class TermContext:
    """Everything a term reads besides the image's inputs.

    Attributes
    ----------
    options : FitOptions
        Weights and settings of the fit.
    template : Template or None
        The object's template.
    stats : dict or None
        The category's HOI statistics (:func:`sqfit.fit.scene.hoi_statistics`).
    human, object : HumanPose, ObjectPose or None
        The posed models of the hypothesis.
    """

    options: object
    template: object = None
    stats: dict | None = None
    human: HumanPose | None = None
    object: ObjectPose | None = None

    @cached_property
    def wrist_weights(self):
        """The wrists' :func:`~sqfit.fit.terms.formulas.surface_weights` on
        the object, summed per hand over the places its wrist may be
        (:attr:`HumanPose.hands`), shared by :attr:`wrist_distance` and
        :attr:`wrist_distances`."""
        hands = self.human.hands
        w = terms.surface_weights([p for h in hands for p in h], self.object.raw, self.options.contact_tau_m)
        m = len(hands[0])
        per_hand = [w[k * m:(k + 1) * m] for k in range(2)]
        return [sum(ws[1:], ws[0]) for ws in per_hand]  # each hand's soft minimum over its places too

    @cached_property
    def wrist_distance(self):
        """Soft-minimum distance (metres) of the nearer wrist to the object's
        surface (the contact terms without ``contact_gating``)."""
        return terms.soft_min_distance(self.wrist_weights, self.options.contact_tau_m)

    @cached_property
    def wrist_distances(self):
        """Soft-minimum distance (metres) of each wrist (left, right) to the
        object's surface."""
        return terms.soft_min_distances(self.wrist_weights, self.options.contact_tau_m)
