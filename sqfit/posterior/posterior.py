"""The :class:`Posterior` that :func:`sqfit.sample` returns: each mode's
chain, the modes' weights, and what is read off them (credible intervals,
effective sample sizes, the flip probability), with its JSON form."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..geometry.rotations import matrix_from_axis_angle

#: The central credible levels kept in the JSON form (quantiles in percent).
QUANTILES = (5.0, 25.0, 50.0, 75.0, 95.0)
#: The derived quantity of every posterior: the object's yaw in the camera's
#: x-z plane (radians), unwrapped about the best fit's.
YAW = "yaw"


def fronts(rotvecs):
    """The object's front (template +z) in the camera frame of rotation
    vectors (..., 3): (..., 3)."""
    return matrix_from_axis_angle(np.asarray(rotvecs, float))[..., :, 2]


def front_directions(template=None):
    """The template-frame directions an object's front may point along
    and look the same: +z, and +z turned by each of the template's
    symmetries (the cardboard box's half turn about its up axis adds -z).
    (k, 3); +z alone without ``template``."""
    out = [np.array([0.0, 0.0, 1.0])]
    for sym in getattr(template, "symmetries", ()):
        d = sym.turn @ out[0]
        if not any(np.allclose(d, e) for e in out):
            out.append(d)
    return np.array(out)


def flipped(rotvecs, front, directions=None):
    """Whether the object at rotation vectors (..., 3) faces away from
    ``front`` (3,): its front more than 90 degrees from it along every one
    of ``directions`` (:func:`front_directions`; +z alone by default), so
    that a symmetric object turned onto its twin is not flipped."""
    R = matrix_from_axis_angle(np.asarray(rotvecs, float))
    dirs = front_directions() if directions is None else np.asarray(directions, float)
    return np.all(np.einsum("...ij,kj,i->...k", R, dirs, np.asarray(front, float)) < 0, axis=-1)


def yaw_of(rotvec):
    """The object's yaw: the angle of its front (template +z) in the
    camera's x-z plane, ``atan2(f_x, f_z)`` (radians); of one rotation
    vector or of (..., 3)."""
    f = fronts(rotvec)
    return np.arctan2(f[..., 0], f[..., 2])


def unwrap(angle, about):
    """``angle`` moved by whole turns to within half a turn of ``about``."""
    return about + (angle - about + math.pi) % (2 * math.pi) - math.pi


def weighted_quantiles(values, weights, q_percent):
    """Quantiles of weighted samples (the weighted empirical distribution,
    linearly interpolated)."""
    order = np.argsort(values)
    v, w = np.asarray(values, float)[order], np.asarray(weights, float)[order]
    c = (np.cumsum(w) - 0.5 * w) / w.sum()
    return np.interp(np.asarray(q_percent) / 100.0, c, v)


def chain_diagnostics(chain):
    """Effective sample size and split-free R-hat per parameter of ``chain``
    (steps, walkers, ndim), each walker taken as a chain.

    The autocorrelation combines the walkers' own autocovariances with the
    spread of their means (Vehtari et al. 2021, without rank normalisation),
    summed by Geyer's initial monotone sequence: walkers that have not mixed
    (their means apart) lower the ESS and raise R-hat, which an
    autocorrelation of each walker about its own mean does not show.
    Returns ``(ess (ndim,), rhat (ndim,))``.
    """
    x = np.asarray(chain, float)
    n, m = x.shape[:2]
    x = x - x.mean(axis=0, keepdims=True)
    f = np.fft.rfft(x, n=2 * n, axis=0)
    acov = np.fft.irfft(f * np.conj(f), axis=0)[:n] / n  # (n, walkers, ndim), each walker about its own mean
    W = acov[0].mean(axis=0) * n / (n - 1)
    B_over_n = np.var(np.asarray(chain, float).mean(axis=0), axis=0, ddof=1) if m > 1 else np.zeros(x.shape[2])
    var_plus = W * (n - 1) / n + B_over_n
    var_plus = np.where(var_plus > 0, var_plus, np.inf)
    rho = 1.0 - (W - acov.mean(axis=1)) / var_plus  # (n, ndim)
    ess = np.empty(x.shape[2])
    for d in range(x.shape[2]):
        pairs = rho[: 2 * (n // 2), d].reshape(-1, 2).sum(axis=1)
        k = np.argmax(pairs < 0) if np.any(pairs < 0) else len(pairs)
        P = np.minimum.accumulate(pairs[:k]) if k else np.zeros(1)
        tau = max(-1.0 + 2.0 * P.sum(), 1.0 / np.log10(m * n + 10))
        ess[d] = m * n / tau
    with np.errstate(invalid="ignore", divide="ignore"):
        rhat = np.sqrt(var_plus / W)
    return ess, np.where(np.isfinite(rhat), rhat, np.nan)


@dataclass
class ModeChain:
    """One mode's emcee run.

    Attributes
    ----------
    start : (n_search,) array
        The search vector of the mode's local optimum.
    chain : (nsteps, nwalkers, ndim) array
        After burn-in.
    log_prob : (nsteps, nwalkers) array
    acceptance : (nwalkers,) array
    autocorr : (ndim,) array
        emcee's integrated autocorrelation time per parameter (steps).
    """

    start: np.ndarray
    chain: np.ndarray
    log_prob: np.ndarray
    acceptance: np.ndarray
    autocorr: np.ndarray

    @property
    def flat(self):
        return self.chain.reshape(-1, self.chain.shape[-1])

    @cached_property
    def _diagnostics(self):
        return chain_diagnostics(self.chain)

    @property
    def ess(self):
        """Effective sample size per parameter (:func:`chain_diagnostics`)."""
        return self._diagnostics[0]

    @property
    def rhat(self):
        """R-hat per parameter across the walkers (:func:`chain_diagnostics`)."""
        return self._diagnostics[1]


class Posterior:
    """Samples of the pose posterior of one fit, mode by mode.

    Attributes
    ----------
    names, groups : list of str
        The sampled parameters (the search's names: ``rot_*``, ``t*``,
        ``log_s*``, ``<leaf>.q``, and ``human.*`` with ``human=True``) and
        their groups (rotation, translation, depth, log_scale, joints, ...).
    mode_chains : list of ModeChain
        Empty for a posterior read from JSON.
    weights : (K,) array
        Each mode's posterior mass (its evidence by bridge sampling,
        :func:`sqfit.posterior.weights.mode_weights`).
    reference : (ndim,) array
        The best fit's sampled vector: the flip and the yaw refer to it.
    info : dict
        temperature, term_temperatures, nwalkers, nsteps, discard, log_evidence, dropped_modes and dropped_mass (modes stopped after
        the pilot, and their pilot weights), seconds.

    Examples
    --------
    :func:`sqfit.sample` makes one; its JSON form reads back without the chain:

    >>> d = {"parameters": ["tz"], "groups": ["depth"], "flip_probability": 0.25, "ess": {"tz": 410.0},
    ...      "intervals": {"tz": {"5%": 2.0, "50%": 2.5, "95%": 3.1}}, "reference": [0, 0, 0, 0, 0, 2.5],
    ...      "modes": [{"weight": 0.75}, {"weight": 0.25}]}
    >>> p = Posterior.from_dict(d)
    >>> p.flip_probability, p.weights.tolist(), p.intervals()["tz"]["95%"]
    (0.25, [0.75, 0.25], 3.1)
    """

    def __init__(self, names, groups, mode_chains, weights, reference, info, scene=None, summary=None):
        self.names, self.groups = list(names), list(groups)
        self.mode_chains = list(mode_chains)
        self.weights = np.asarray(weights, float)
        self.reference = np.asarray(reference, float)
        self.info = dict(info)
        self._scene = scene  # (search space, template, camera, image, human records, target) for pictures
        self._summary = summary  # the JSON form, when read back
        self._directions = front_directions(scene["template"] if scene else None)

    # what the chains say ------------------------------------------------------------
    def _need_chains(self):
        if not self.mode_chains:
            raise ValueError("this posterior was read from JSON and keeps no chain; sample again for it")

    @property
    def chain(self):
        """Every mode's chain side by side: (nsteps, K * nwalkers, ndim)."""
        self._need_chains()
        return np.concatenate([m.chain for m in self.mode_chains], axis=1)

    @property
    def log_prob(self):
        self._need_chains()
        return np.concatenate([m.log_prob for m in self.mode_chains], axis=1)

    @property
    def acceptance_fraction(self):
        self._need_chains()
        return np.concatenate([m.acceptance for m in self.mode_chains])

    @property
    def rhat(self) -> dict:
        """The largest R-hat over the modes, per parameter (walkers as chains,
        :func:`chain_diagnostics`): above about 1.1 the walkers have not
        mixed."""
        if self._summary is not None:
            return {n: max(m["rhat"][n] for m in self._summary["modes"]) for n in self.names}
        return dict(zip(self.names, np.max([m.rhat for m in self.mode_chains], axis=0).tolist()))

    @property
    def autocorr_time(self):
        """Per mode (K, ndim)."""
        self._need_chains()
        return np.array([m.autocorr for m in self.mode_chains])

    @property
    def ess(self) -> dict:
        """Effective sample size per parameter, summed over the modes."""
        if self._summary is not None:
            return dict(self._summary["ess"])
        return dict(zip(self.names, np.sum([m.ess for m in self.mode_chains], axis=0).tolist()))

    def samples(self, derived=True):
        """All samples with their weights: ``(x (N, ndim [+1]), w (N,))``;
        a mode's samples share its weight; with ``derived`` the last column
        is the yaw (:data:`YAW`)."""
        self._need_chains()
        xs, ws = [], []
        for m, W in zip(self.mode_chains, self.weights):
            f = m.flat
            xs.append(np.column_stack([f, self._yaws(f)]) if derived else f)
            ws.append(np.full(len(f), W / len(f)))
        return np.vstack(xs), np.concatenate(ws)

    def _yaws(self, flat):
        return unwrap(yaw_of(flat[:, :3]), float(yaw_of(self.reference[:3])))

    def _flipped(self, flat):
        return flipped(flat[:, :3], fronts(self.reference[:3]), self._directions)

    @property
    def flip_probability(self) -> float:
        """The posterior mass on the object facing the other way from the
        best fit (its front more than 90 degrees from the fit's, and so is
        that of every pose its template's symmetries make look the same:
        a cardboard box has no wrong way)."""
        if self._summary is not None:
            return float(self._summary["flip_probability"])
        return float(sum(W * self._flipped(m.flat).mean() for m, W in zip(self.mode_chains, self.weights)))

    def intervals(self, levels=QUANTILES) -> dict:
        """Quantiles (``levels`` in percent) per parameter and of the yaw,
        over all modes by their weights."""
        if self._summary is not None:
            return {k: dict(v) for k, v in self._summary["intervals"].items()}
        x, w = self.samples()
        return {n: dict(zip((f"{q:g}%" for q in levels), weighted_quantiles(x[:, k], w, levels).tolist()))
                for k, n in enumerate([*self.names, YAW])}

    @property
    def modes(self) -> list:
        """Per mode: ``weight``, ``mean`` and ``intervals`` (5, 25, 50, 75 and
        95% quantiles) per parameter and of the yaw, ``ess``, ``rhat``, ``acceptance``,
        ``log_prob_max``, ``front`` (3,) and ``flipped`` (against the best fit)."""
        if self._summary is not None:
            return [dict(m) for m in self._summary["modes"]]
        out = []
        f0 = matrix_from_axis_angle(self.reference[:3])[:, 2]
        for m, W in zip(self.mode_chains, self.weights):
            f = m.flat
            x = np.column_stack([f, self._yaws(f)])
            q = np.percentile(x, QUANTILES, axis=0)
            mean = x.mean(axis=0)
            fr = matrix_from_axis_angle(mean[:3])[:, 2]
            out.append({"weight": float(W), "mean": dict(zip([*self.names, YAW], mean.tolist())),
                        "intervals": {n: dict(zip((f"{p:g}%" for p in QUANTILES), q[:, k].tolist()))
                                      for k, n in enumerate([*self.names, YAW])},
                        "ess": dict(zip(self.names, m.ess.tolist())), "rhat": dict(zip(self.names, m.rhat.tolist())),
                        "acceptance": float(m.acceptance.mean()),
                        "log_prob_max": float(m.log_prob.max()), "front": fr.tolist(),
                        "flipped": bool(flipped(mean[:3], f0, self._directions))})
        return out

    def best_mode(self) -> dict:
        """The mode of the largest weight."""
        return max(self.modes, key=lambda m: m["weight"])

    # forms ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The JSON form: the modes, the flip probability, the credible
        intervals and the effective sample sizes; not the chain."""
        if self._summary is not None:
            return dict(self._summary)
        return {"parameters": self.names, "groups": self.groups, "flip_probability": self.flip_probability,
                "intervals": self.intervals(), "ess": self.ess, "modes": self.modes,
                "reference": self.reference.tolist(), "yaw_reference": float(yaw_of(self.reference[:3])),
                **self.info}

    @classmethod
    def from_dict(cls, d) -> "Posterior":
        """A posterior read from its JSON form (no chain)."""
        return cls(d["parameters"], d["groups"], [], [m["weight"] for m in d["modes"]], d["reference"],
                   {k: d[k] for k in ("temperature", "term_temperatures", "nwalkers", "nsteps", "discard", "log_evidence",
                                      "dropped_modes", "dropped_mass", "seconds") if k in d}, summary=dict(d))

    def summary(self):
        """A table like ArviZ's: per parameter the weighted mean, standard
        deviation, 5/50/95% quantiles and the effective sample size.

        Returns
        -------
        SummaryTable
            Prints as text, shows as HTML in a notebook, ``to_pandas()``.
        """
        from .plots import SummaryTable

        return SummaryTable.of(self)

    def to_arviz(self, mode=None):
        """The chain of one mode (default: the heaviest) as ArviZ
        InferenceData: chains are emcee's walkers, draws its steps after
        burn-in.  A mode's weight is not part of InferenceData; combine
        modes with :attr:`weights`."""
        from .plots import to_arviz

        return to_arviz(self, mode)

    def corner(self, **kwargs):
        """A corner plot (the corner package) of the weighted samples, the
        best fit marked."""
        from .plots import corner_plot

        return corner_plot(self, **kwargs)

    def draw(self, image=None, size=192):
        """The modes drawn over the image and from the side and above, one
        row per mode with its weight (uint8 RGB)."""
        from .plots import draw_modes

        return draw_modes(self, image, size)

    def __repr__(self) -> str:
        return (f"Posterior({len(self.weights)} modes, weights={np.round(self.weights, 3).tolist()}, "
                f"flip_probability={self.flip_probability:.3f})")
