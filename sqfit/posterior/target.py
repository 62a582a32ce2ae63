"""The log posterior that :func:`sqfit.sample` draws from.

Its log-likelihood is the object search's own loss (the terms and weights
of stage ``object_search`` in :data:`sqfit.fit.recipes.STAGES`), each term
over its temperature (:class:`~sqfit.posterior.settings.SamplerSettings`); its
log-prior is uniform over the object's rotations (the Haar measure, not a
flat density over rotation vectors) and flat over the other parameters
inside the search's bounds and the template's joint limits, ``-inf``
outside, returned before anything is posed.  With the
human's root sampled as well, the person's keypoints join the likelihood and
the interaction priors see the moved person.
"""

from __future__ import annotations

import math

import numpy as np

from ..fit.context import HumanPose, TermContext, root_frame_keypoints, root_matrix
from ..fit.evidence import hand_local, keypoint_sigma
from ..fit.problem import NumericInputs
from ..fit.scene import floor_from_human, human_template
from ..fit.terms import TERMS, sum_of_squares
from ..geometry.rotations import log_haar_density

#: The sampled human root parameters (``human=True``), each with its group.
HUMAN_ROOT = (("human.rot_x", "human_rotation"), ("human.rot_y", "human_rotation"),
              ("human.rot_z", "human_rotation"), ("human.tx", "human_translation"),
              ("human.ty", "human_translation"), ("human.tz", "human_translation"))


class Target:
    """``log p(x)`` over the named sampled parameters.

    Parameters
    ----------
    search : ObjectSearch
        The fit's object search on this image (its terms, weights, masks).
    settings : SamplerSettings
    human : Parameters, optional
        The fitted person's parameters; when given with ``obs``, the
        person's root is sampled too.
    obs : Observations, optional
        The fit's observations (the keypoints and camera), for ``human``.
    """

    def __init__(self, search, settings, human=None, obs=None):
        self.search, self.settings = search, settings
        sp = search.space
        self.index = sp.indices("rotation", "translation", "depth", "log_scale", "joints")
        self.names = [sp.names[k] for k in self.index]
        self.groups = [sp.group_of[k] for k in self.index]
        self._rotation = [k for k, g in enumerate(self.groups) if g == "rotation"]
        lo, hi = list(sp.lo[self.index]), list(sp.hi[self.index])
        self._human = None
        if human is not None and obs is not None and obs.keypoints is not None:
            self._human = _HumanRoot(human, obs, search.options, settings)
            for (name, group), v in zip(HUMAN_ROOT, self._human.x0):
                self.names.append(name)
                self.groups.append(group)
                span = math.pi if group == "human_rotation" else 1.0
                lo.append(v - span)
                hi.append(v + span)
        self.lo, self.hi = np.array(lo), np.array(hi)
        self.n_object = len(self.index)
        self.base = np.array([p.value for p in sp.params])
        temps = dict(settings.term_temperatures)
        #: each term's factor in ``-log p``: its weight over its temperature
        self.scale = {u.term: search.weights[u.term] / temps.get(u.term, settings.temperature) for u in search.uses}

    @property
    def ndim(self) -> int:
        return len(self.names)

    def split(self, x):
        """The search vector ``z`` and the human root (or None) of ``x``."""
        z = self.base.copy()
        z[self.index] = x[: self.n_object]
        return z, (x[self.n_object:] if self._human is not None else None)

    def join(self, z, human_root=None):
        """The sampled vector of a search vector ``z`` (and the human's root,
        default the fitted one)."""
        x = list(np.asarray(z, float)[self.index])
        if self._human is not None:
            x += list(self._human.x0 if human_root is None else human_root)
        return np.array(x)

    def energy(self, x) -> float:
        """``-log p(x)`` inside the bounds: each term's weighted value over
        its temperature (no bounds check)."""
        z, h = self.split(np.asarray(x, float))
        s = self.search
        human = None if h is None else self._human.pose(h)
        s.evals += 1
        out = sum(self.scale[k] * v for k, v in s.loss_terms(z, human).items())
        return float(out) + (self._human.keypoint_energy(human) if h is not None else 0.0)

    # the sampler's coordinates ------------------------------------------------------
    # emcee moves the walkers in tx/tz, ty/tz and log tz instead of tx, ty, tz:
    # there the silhouette's slide along the camera ray (nearer and smaller,
    # farther and larger) is a straight line, which an affine-invariant
    # ensemble follows; in (tx, ty, tz) it is curved.
    @property
    def sampled_names(self):
        """Names of the sampler's coordinates."""
        ray = {"tx": "tx/tz", "ty": "ty/tz", "tz": "log_tz"}
        return [ray.get(n, n) for n in self.names]

    def to_sampled(self, x):
        """The sampler's coordinates of ``x`` (..., ndim)."""
        y = np.array(x, float)
        tz = y[..., 5].copy()
        y[..., 3] /= tz
        y[..., 4] /= tz
        y[..., 5] = np.log(tz)
        return y

    def from_sampled(self, y):
        """``x`` (..., ndim) of the sampler's coordinates."""
        x = np.array(y, float)
        tz = np.exp(x[..., 5])
        x[..., 3] *= tz
        x[..., 4] *= tz
        x[..., 5] = tz
        return x

    def log_prob_sampled(self, y) -> float:
        """``log p`` in the sampler's coordinates: ``log p(x) + 3 log tz``
        (the Jacobian of ``(tx, ty, tz)`` over ``(tx/tz, ty/tz, log tz)``), so
        the samples mapped back are the posterior's."""
        if isinstance(y, dict):
            y = np.array([y[n] for n in self.sampled_names], float)
        if not np.all(np.isfinite(y)) or abs(y[5]) > 50:
            return -np.inf
        return self(self.from_sampled(y)) + 3.0 * float(y[5])

    def same_mode(self, xa, xb) -> bool:
        """True when two sampled vectors are one mode (:func:`sqfit.posterior.modes.same_mode`)."""
        from .modes import same_mode

        return same_mode(self.split(np.asarray(xa, float))[0], self.split(np.asarray(xb, float))[0], self.settings)

    def inside(self, x) -> bool:
        return bool(np.all(x >= self.lo) and np.all(x <= self.hi))

    def __call__(self, x) -> float:
        """``log p(x)``: ``-inf`` outside the bounds (before posing), else
        ``-energy`` plus the log Haar density of the object's rotation
        vector (:func:`~sqfit.geometry.rotations.log_haar_density`), so that
        the prior over rotations is uniform, not over rotation vectors.
        ``x`` is a vector or emcee's dict of named values."""
        if isinstance(x, dict):
            x = np.array([x[n] for n in self.names], float)
        x = np.asarray(x, float)
        if not self.inside(x):
            return -np.inf
        haar = float(log_haar_density(x[self._rotation])) if len(self._rotation) == 3 else 0.0
        return -np.inf if np.isneginf(haar) else haar - self.energy(x)


class _HumanRoot:
    """The fitted person with a moving root: its pose, floor and keypoint
    log-likelihood."""

    def __init__(self, human, obs, options, settings):
        self.t = human_template()
        self.values = human.values()
        self.x0 = np.array([self.values[n.split(".", 1)[1]] for n, _ in HUMAN_ROOT])
        p0, _ = floor_from_human(human)
        R0 = root_matrix(self.values)
        self.floor_local = R0.T @ (p0 - self.x0[3:])
        self.root_keypoints = root_frame_keypoints(self.t, self.values)  # only the root moves
        self.hand_local = hand_local(human) if options.contact_mirrored_arms else None  # as the search's
        sigma = keypoint_sigma(obs, options.weights)
        self.inputs = NumericInputs({"K": obs.camera.K, "px": [1.0 / obs.scale], "keypoints": obs.keypoints,
                                     "keypoints_sigma": [sigma]})
        self.noise = settings.keypoint_noise_px

    def pose(self, h):
        v = dict(self.values)
        for (name, _), value in zip(HUMAN_ROOT, h):
            v[name.split(".", 1)[1]] = float(value)
        floor = np.asarray(h[3:6]) + root_matrix(v) @ self.floor_local
        return HumanPose(self.t, v, floor_point=floor, root_keypoints=self.root_keypoints, hand_local=self.hand_local)

    def keypoint_energy(self, pose):
        """``0.5 * sum r^2 / noise^2`` of the keypoint term."""
        ctx = TermContext(None, human=pose)
        r = TERMS["keypoints"](ctx, self.inputs)
        return 0.5 * sum_of_squares(r) / self.noise**2
