"""Object pose search on the fast silhouette renderer with NLopt.

The search works on named parameters (:class:`SearchSpace`): the root's
rotation vector ``rot_*``, translation ``t*``, log scale factors ``log_s*``
(leaves keep the root's scale) and the leaves' joint values ``<leaf>.q``.
Its loss is the weighted sum of the registered terms that the stage table
gives it (:data:`sqfit.fit.recipes.STAGES`, stage ``object_search``): the
fast render against the masks (occlusion-aware: model pixels the human mask
covers may be hidden there), the part labels, and the priors from the
fitted person.  It tries rotation hypotheses (yaw about the up axis, so the
front/back flip is among them, at a few camera elevations), fits
translation and size for each by derivative-free NLopt, and refines the
best few over every parameter.
"""

from __future__ import annotations

import functools
import math

import nlopt
import numpy as np

from ..geometry.view import elevation_view
from ..geometry.placement import yaw as yaw_matrix
from ..geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle
from ..render.fast import render_labels
from ..templates.articulated import Parameter, Parameters
from ..templates.template import moving_leaves
from .context import ObjectPose, TermContext
from .problem import NumericInputs
from .terms import TERMS, sum_of_squares

#: The search's image terms (the rest are priors).
IMAGE_TERMS = ("search_silhouette", "search_coverage", "search_parts", "search_edges")
_SCALES = ("sx", "sy", "sz")


class SearchSpace:
    """The search's named parameters, their bounds and groups, over one
    template; ``params`` is a :class:`~sqfit.templates.articulated.Parameters`."""

    def __init__(self, template, options, rigid=False):
        self.t = template
        self.rigid = rigid
        # the leaves the search holds at their common states: every one when rigid, else the unseen hinges
        moving = moving_leaves(template, rigid, options.unseen_hinge_ratio)
        self.held = frozenset(p.name for p in template.leaves if p.name not in moving)
        # the template's size range and the fit's depth range bound the search
        lo_s, hi_s = (math.log(s) for s in template.scale_range)
        z0, z1 = options.depth_range
        P = Parameters()
        for a in "xyz":
            P.add(Parameter(f"rot_{a}", 0.0, -2 * math.pi, 2 * math.pi))
        P.add(Parameter("tx", 0.0, -z1, z1))
        P.add(Parameter("ty", 0.0, -z1, z1))
        P.add(Parameter("tz", max(z0, 1.0), z0, z1))
        for a in _SCALES:
            P.add(Parameter(f"log_{a}", 0.0, lo_s, hi_s))
        self.leaves = [p.name for p in template.leaves]
        for n in self.leaves:
            j = template.part(n).joint
            P.add(Parameter(f"{n}.q", j.common, *j.limits, vary=n not in self.held))
        self.params = P
        self.names = P.names(varying_only=False)
        self.lo = np.array([p.min for p in P])
        self.hi = np.array([p.max for p in P])
        group = {"rot_x": "rotation", "rot_y": "rotation", "rot_z": "rotation", "tx": "translation",
                 "ty": "translation", "tz": "depth", **{f"log_{a}": "log_scale" for a in _SCALES},
                 **{f"{n}.q": "joints" for n in self.leaves}}
        self.group_of = [group[n] for n in self.names]
        self._base_values = template.parameters().values()

    def indices(self, *groups):
        """Indices of the parameters in ``groups`` that the search may change."""
        held = {f"{n}.q" for n in self.held}
        return [k for k, (n, g) in enumerate(zip(self.names, self.group_of)) if g in groups and n not in held]

    def steps(self, steps):
        """Initial steps per parameter from ``((group, step), ...)``."""
        d = dict(steps)
        return np.array([d[g] for g in self.group_of])

    def start(self, R, t):
        """The vector of rotation ``R``, translation ``t``, the template's
        size and the leaves' common states."""
        z = np.array([p.value for p in self.params])
        z[:3] = axis_angle_from_matrix(R)
        z[3:6] = t
        z[6:9] = 0.0
        return z

    def pose_values(self, z):
        """Named values of ``z`` for forward kinematics (the fast path)."""
        v = dict(self._base_values)
        for k, ax in enumerate("xyz"):
            v[f"rot_{ax}"] = float(z[k])
            v[f"t{ax}"] = float(z[3 + k])
        for p in self.t.parts:
            for k, ax in enumerate(_SCALES):
                v[f"{p.name}.{ax}"] = math.exp(float(z[6 + k]))
        for k, n in enumerate(self.leaves):
            j = self.t.part(n).joint
            v[f"{n}.q"] = j.common if n in self.held else float(np.clip(z[9 + k], *j.limits))
        return v

    def to_params(self, z, base=None):
        """The template's Parameters of ``z`` (clipped into the template's bounds)."""
        P = (base if base is not None else self.t.parameters()).copy()
        for k, ax in enumerate("xyz"):
            P.set(f"rot_{ax}", z[k], clip=True)
            P.set(f"t{ax}", z[3 + k], clip=True)
        for p in self.t.parts:
            for k, ax in enumerate(_SCALES):
                P.set(f"{p.name}.{ax}", math.exp(z[6 + k]), clip=True)
        for k, n in enumerate(self.leaves):
            P.set(f"{n}.q", self.t.part(n).joint.common if n in self.held else z[9 + k], clip=True)
        return P

    def from_params(self, P):
        """The vector of a template's Parameters (leaves take the root's scale)."""
        z = [P[f"rot_{a}"].value for a in "xyz"] + [P[f"t{a}"].value for a in "xyz"]
        z += [math.log(P[f"{self.t.root.name}.{a}"].value) for a in _SCALES]
        z += [P[f"{n}.q"].value for n in self.leaves]
        return np.array(z)


class ObjectSearch:
    """The search's loss over :class:`SearchSpace` vectors, and its optimiser.

    Parameters
    ----------
    template : Template
    camera : Camera
    object_mask, human_mask : (H, W) bool
        The observed masks (``human_mask`` may be None).
    options : FitOptions
    uses : tuple of Use
        The terms and weights of the stage (the stage table's active uses).
    human : HumanPose, optional
        The fitted person (fixed during the search), for the priors.
    stats : dict, optional
        The category's HOI statistics.
    part_labels : (H, W) int, optional
        Part labels (template part index + 1) from part masks; the IUV proxy
        sets them later.
    """

    def __init__(self, template, camera, object_mask, human_mask, options, uses, human=None, stats=None,
                 part_labels=None):
        self.t = template
        self.cam = camera
        self.options = options
        self.space = SearchSpace(template, options, rigid=options.flags.rigid)
        self.obj = np.asarray(object_mask, bool)
        self.hum = np.zeros_like(self.obj) if human_mask is None else np.asarray(human_mask, bool)
        self.uses = tuple(uses)
        self.weights = {u.term: getattr(options.weights, u.weight) for u in self.uses}
        self.ctx = TermContext(options, template, stats, human)
        # where a model pixel is an error: outside the object mask and not
        # possibly hidden by the human (computed once, used every evaluation)
        self.inputs = NumericInputs({"forbidden": ~self.obj & ~self.hum, "object_mask": self.obj,
                                     "object_area": max(int(self.obj.sum()), 1), "part_labels": part_labels})
        self._part_index = np.arange(len(template.parts))
        self.evals = 0
        self.regression = None  # the regressor's estimate, when the fit uses it
        self.contact = None  # the contact probabilities (sqfit.fit.contact)
        self.parts_held = False  # the leaves held at their common states (sqfit.fit.object.parts_evidence)

    @property
    def part_labels(self):
        return self.inputs.values["part_labels"]

    @part_labels.setter
    def part_labels(self, labels):
        self.inputs.values["part_labels"] = labels

    @functools.cached_property
    def mask_geometry(self):
        """``(centroid (u, v), ray through it, area)`` of the object mask; the
        area counts human pixels near the mask at half weight (they may hide
        object)."""
        ys, xs = np.nonzero(self.obj)
        c = np.array([xs.mean(), ys.mean()])
        y0, y1, x0, x1 = ys.min(), ys.max(), xs.min(), xs.max()
        my, mx = int(0.2 * (y1 - y0 + 1)), int(0.2 * (x1 - x0 + 1))
        hidden = np.count_nonzero(self.hum[max(y0 - my, 0): y1 + my + 1, max(x0 - mx, 0): x1 + mx + 1])
        return c, self.cam.rays(c[None])[0], float(self.obj.sum() + 0.5 * hidden)

    # loss ----------------------------------------------------------------------
    def render_scene(self, scene):
        """Part labels (H, W) of the posed parts ``scene`` (SceneArrays) on the fast renderer."""
        return render_labels(scene, self.cam, labels=self._part_index + 1)

    def pose(self, z):
        """The :class:`ObjectPose` of ``z``."""
        return ObjectPose(self.t, self.space.pose_values(z), log_scale=z[6:9], render=self.render_scene)

    def render(self, z):
        return self.pose(z).labels

    def loss_terms(self, z, human=None):
        """Unweighted value of each term at ``z`` (``sum r^2``), with the
        fitted person or another pose of it (``human``, a HumanPose)."""
        ctx = TermContext(self.ctx.options, self.t, self.ctx.stats, human or self.ctx.human, self.pose(z))
        return {u.term: sum_of_squares(TERMS[u.term](ctx, self.inputs)) for u in self.uses}

    def _weighted(self, values, names=None):
        total = 0.0
        for k, v in values.items():
            if names is None or k in names:
                total += self.weights[k] * v
        return total

    def image_loss(self, z):
        """The image part of the loss (silhouette, coverage, parts), no priors."""
        return self._weighted(self.loss_terms(z), IMAGE_TERMS)

    def loss(self, z):
        self.evals += 1
        return float(self._weighted(self.loss_terms(z)))

    def optimise(self, z0, free, max_evals, steps=None):
        """Derivative-free local optimisation (NLopt BOBYQA) of the parameter
        indices ``free`` of ``z0`` with initial ``steps`` (one per parameter;
        NLopt's own without); returns ``(z, loss)``."""
        z0 = np.array(z0, float)
        lo, hi = self.space.lo, self.space.hi
        idx = np.asarray(free, int)
        if len(idx) == 0:
            return z0, self.loss(z0)
        x0 = np.clip(z0[idx], lo[idx] + 1e-9, hi[idx] - 1e-9)
        z0[idx] = x0
        best = [self.loss(z0), z0.copy()]

        def f(x, grad):
            z = z0.copy()
            z[idx] = x
            v = self.loss(z)
            if v < best[0]:
                best[0], best[1] = v, z
            return v

        try:
            opt = nlopt.opt(nlopt.LN_BOBYQA, len(idx))
            opt.set_lower_bounds(lo[idx])
            opt.set_upper_bounds(hi[idx])
            opt.set_min_objective(f)
            opt.set_maxeval(int(max_evals))
            opt.set_xtol_rel(self.options.search_xtol_rel)
            if steps is not None:
                room = np.maximum(np.minimum(x0 - lo[idx], hi[idx] - x0), 1e-6)
                opt.set_initial_step(np.minimum(steps[idx], 0.9 * np.maximum(room, 0.5 * (hi[idx] - lo[idx]) * 0.1)))
            opt.optimize(x0)
        except (nlopt.RoundoffLimited, RuntimeError, ValueError):
            pass  # NLopt stopped early: keep the best point seen
        return best[1], best[0]


def rotation_hypotheses(n_yaw, elevations_deg, up_tilts_deg=(0.0,)):
    """Object rotations (template frame to camera) for an upright object seen
    from camera elevations ``elevations_deg`` at ``n_yaw`` yaws about its up
    axis (so facing the camera and the front/back flip are both included)."""
    out = []
    for el in elevations_deg:
        R_wc = elevation_view(math.radians(el))
        for tilt in up_tilts_deg:
            Rt = matrix_from_axis_angle([math.radians(tilt), 0, 0])
            for k in range(n_yaw):
                out.append(R_wc @ yaw_matrix(2 * math.pi * k / n_yaw) @ Rt)
    return out


def initial_translation(search, R, z=None):
    """Translation placing the hypothesis (rotation ``R``; size and joints
    of the vector ``z``, the template's if None) on the object mask's
    centroid ray at the depth whose silhouette area matches the mask's
    (occluded pixels counted at half weight)."""
    _, ray, area = search.mask_geometry
    z_ref = 3.0
    v = search.space.start(R, ray * z_ref)
    if z is not None:
        v[6:] = z[6:]
    lab = search.render(v)
    a_ref = max(np.count_nonzero(lab), 1)
    return ray * (z_ref * math.sqrt(a_ref / max(area, 1)))


def turned(search, z):
    """The search vector ``z`` turned half about the template's up axis
    through its parts' centre: the pose that shows the other side with
    nearly the same silhouette."""
    R = matrix_from_axis_angle(z[:3])
    centre = np.mean([np.asarray(p[2], float) for p in search.pose(z).raw.values()], axis=0)
    up = np.asarray(search.t.up, float)
    Rt = R @ matrix_from_axis_angle(np.pi * up / np.linalg.norm(up))
    out = np.array(z, float)
    out[:3], out[3:6] = axis_angle_from_matrix(Rt), centre + Rt @ (R.T @ (out[3:6] - centre))
    return out
