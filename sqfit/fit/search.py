"""Object pose search on the fast silhouette renderer with NLopt.

A compact vector ``z = (rotation vector (3), translation (3), log root scale
(3), joint values (L))`` describes an object hypothesis (leaves keep the
root's scale).  The loss compares the fast render with the observed masks:
model pixels outside the object mask cost unless the human mask covers them
(the object may be hidden there: occlusion-aware), object-mask pixels the
model misses cost, and part labels that disagree with the given part masks or
the IUV proxy cost.  The search tries rotation hypotheses (yaw about the up
axis, so the front/back flip is among them, at a few camera elevations), fits
translation and size for each by derivative-free NLopt, and refines the best
few over all of ``z``.
"""

from __future__ import annotations

import functools
import math

import nlopt
import numpy as np

from ..geometry.camera import look_at
from ..geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle
from ..geometry.placement import yaw as yaw_matrix
from ..render.fast import render_labels
from ..render.scene import SceneArrays
from ..templates.articulated import pose_object
from . import terms


class ObjectSearch:
    """Loss and optimisation of one object hypothesis vector ``z``."""

    def __init__(self, template, camera, obs_object, obs_human, part_labels=None, weights=None,
                 rigid=False, scale_prior=4.0, base_params=None):
        self.t = template
        self.cam = camera
        self.obj = np.asarray(obs_object, bool)
        self.hum = np.zeros_like(self.obj) if obs_human is None else np.asarray(obs_human, bool)
        # where a model pixel is an error: outside the object mask and not
        # possibly hidden by the human (computed once, used every evaluation)
        self.forbidden = ~self.obj & ~self.hum
        self.n_obj = max(int(self.obj.sum()), 1)
        self.part_labels = part_labels
        self.w_parts = 1.0 if weights is None else weights.parts
        self.w_cov = 1.0 if weights is None else weights.object_coverage
        self.w_scale = scale_prior
        self.rigid = rigid
        self.P0 = base_params if base_params is not None else template.parameters()
        self.leaves = [p.name for p in template.leaves]
        self._base_values = self.P0.values()
        self._part_index = np.arange(len(template.parts))
        self.evals = 0
        self.front_prior = None  # (R_human, expected front in the human frame, weight)
        self.floor_prior = None  # (floor point, up direction, expected root height, half height, weight)
        self.contact_prior = None  # (wrists (2, 3) of the fitted human, weight)
        self.near_prior = None  # (keypoints (17, 3) of the fitted human, radius in metres, weight)

    # z <-> parameters --------------------------------------------------------
    def bounds(self):
        lo = [-2 * math.pi] * 3 + [-50.0, -50.0, 0.1] + [math.log(0.6)] * 3
        hi = [2 * math.pi] * 3 + [50.0, 50.0, 100.0] + [math.log(1.6)] * 3
        for n in self.leaves:
            lim = self.t.part(n).joint.limits
            lo.append(lim[0])
            hi.append(lim[1])
        return np.array(lo), np.array(hi)

    def values(self, z):
        """Named values of ``z`` for forward kinematics (the fast path of the
        search; :meth:`params` builds the checked parameter set)."""
        v = dict(self._base_values)
        for k, ax in enumerate("xyz"):
            v[f"rot_{ax}"] = float(z[k])
            v[f"t{ax}"] = float(z[3 + k])
        for p in self.t.parts:
            for k, ax in enumerate(("sx", "sy", "sz")):
                v[f"{p.name}.{ax}"] = math.exp(float(z[6 + k]))
        for k, n in enumerate(self.leaves):
            lo, hi = self.t.part(n).joint.limits
            v[f"{n}.q"] = self.t.part(n).joint.common if self.rigid else float(np.clip(z[9 + k], lo, hi))
        return v

    def params(self, z):
        P = self.P0.copy()
        for k, ax in enumerate("xyz"):
            P.set(f"rot_{ax}", z[k], clip=True)
            P.set(f"t{ax}", z[3 + k], clip=True)
        for p in self.t.parts:
            for k, ax in enumerate(("sx", "sy", "sz")):
                P.set(f"{p.name}.{ax}", math.exp(z[6 + k]), clip=True)
        for k, n in enumerate(self.leaves):
            q = self.t.part(n).joint.common if self.rigid else z[9 + k]
            P.set(f"{n}.q", q, clip=True)
        return P

    def z_from_params(self, P):
        """The search vector of a full parameter set (leaves take the root's scale)."""
        z = [P[f"rot_{a}"].value for a in "xyz"] + [P[f"t{a}"].value for a in "xyz"]
        z += [math.log(P[f"{self.t.root.name}.{a}"].value) for a in ("sx", "sy", "sz")]
        z += [P[f"{n}.q"].value for n in self.leaves]
        return np.array(z)

    def image_loss(self, z):
        """The image part of the loss (silhouette, coverage, parts), no priors."""
        return self._image_part(self.loss_terms(z)[0])

    def _image_part(self, values):
        return values["silhouette"] + self.w_cov * values["coverage"] + self.w_parts * values.get("parts", 0.0)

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

    def initial_z(self, R, t):
        z = np.zeros(9 + len(self.leaves))
        z[:3] = axis_angle_from_matrix(R)
        z[3:6] = t
        z[9:] = [self.t.part(n).joint.common for n in self.leaves]
        return z

    # loss ----------------------------------------------------------------------
    def render(self, z, raw=None):
        raw = pose_object(self.t, self.values(z)) if raw is None else raw
        prims = [raw[p.name] for p in self.t.parts]
        scene = SceneArrays(np.array([p[0] for p in prims]), np.array([p[1] for p in prims]),
                            np.array([p[2] for p in prims]), np.array([p[3] for p in prims]),
                            np.full(len(prims), 2), self._part_index, self.t.part_names)
        return render_labels(scene, self.cam, labels=self._part_index + 1)

    def loss_terms(self, z):
        raw = pose_object(self.t, self.values(z))
        lab = self.render(z, raw)
        model = lab > 0
        fp = np.count_nonzero(model & self.forbidden)
        fn = np.count_nonzero(self.obj & ~model)
        out = {"silhouette": fp / self.n_obj, "coverage": fn / self.n_obj}
        if self.part_labels is not None:
            # labelled pixels the model does not explain with the same part
            # (a part rendered elsewhere or missing both count)
            known = self.obj & (self.part_labels > 0)
            out["parts"] = np.count_nonzero(known & (lab != self.part_labels)) / self.n_obj
        out["scale"] = float(np.sum(np.asarray(z[6:9]) ** 2))
        R = None if self.front_prior is None and self.floor_prior is None else matrix_from_axis_angle(z[:3])
        if self.front_prior is not None:
            Rh, e, _ = self.front_prior
            f = Rh.T @ R @ np.array([0.0, 0.0, 1.0])
            out["front"] = float(np.linalg.norm(e) - f @ e)
        if self.floor_prior is not None:
            p0, up, h0, a_y, _ = self.floor_prior
            r = terms.floor_residuals(z[3:6], up, R[:, 1], p0, h0 + a_y * (math.exp(z[7]) - 1.0))[0]
            out["floor"] = float(r) ** 2
        if self.contact_prior is not None:
            wrists, _ = self.contact_prior
            d = terms.contact_distance(wrists, raw)
            out["contact"] = float(terms.contact_residuals(wrists, raw, distance=d)[0]) ** 2  # in [0, 1)
            out["reach"] = float(terms.reach_residuals(wrists, raw, distance=d)[0]) ** 2
        if self.near_prior is not None:
            kp, radius, _ = self.near_prior
            out["near"] = float(terms.reach_residuals(kp, raw, reach=radius)[0]) ** 2
        return out, lab

    def loss(self, z):
        values, _ = self.loss_terms(z)
        v = (self._image_part(values) + self.w_scale * values["scale"]
             + (self.front_prior[2] * values["front"] if self.front_prior is not None else 0.0)
             + (self.floor_prior[4] * values["floor"] if self.floor_prior is not None else 0.0)
             + (self.contact_prior[1] * (values["contact"] + values["reach"]) if self.contact_prior is not None else 0.0)
             + (self.near_prior[2] * values["near"] if self.near_prior is not None else 0.0))
        self.evals += 1
        return float(v)

    def optimise(self, z0, free, max_evals, step=None):
        """Derivative-free local optimisation (NLopt BOBYQA) of the entries
        ``free`` (indices) of ``z``; returns ``(z, loss)``."""
        z0 = np.array(z0, float)
        lo, hi = self.bounds()
        idx = np.asarray(free)
        if self.rigid:
            idx = idx[idx < 9]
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
            opt.set_xtol_rel(1e-4)
            if step is not None:
                room = np.maximum(np.minimum(x0 - lo[idx], hi[idx] - x0), 1e-6)
                opt.set_initial_step(np.minimum(np.asarray(step, float)[idx], 0.9 * np.maximum(room, 0.5 * (hi[idx] - lo[idx]) * 0.1)))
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
        e = math.radians(el)
        R_wc, _ = look_at(np.array([0.0, math.sin(e), math.cos(e)]), np.zeros(3))
        for tilt in up_tilts_deg:
            Rt = matrix_from_axis_angle([math.radians(tilt), 0, 0])
            for k in range(n_yaw):
                out.append(R_wc @ yaw_matrix(2 * math.pi * k / n_yaw) @ Rt)
    return out


def initial_translation(search, R):
    """Translation placing the hypothesis on the object mask's centroid ray at
    the depth whose silhouette area matches the mask's (occluded pixels
    counted at half weight)."""
    _, ray, area = search.mask_geometry
    z_ref = 3.0
    lab = search.render(search.initial_z(R, ray * z_ref))
    a_ref = max(np.count_nonzero(lab), 1)
    return ray * (z_ref * math.sqrt(a_ref / max(area, 1)))
