"""``sqfit.sample``: emcee's ensemble sampler over the pose posterior of a
fit, one run per mode, the modes weighted by their evidence (bridge sampling)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from ..geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle
from ..geometry.view import view_rotation
from .modes import find_modes
from .posterior import ModeChain, Posterior
from .settings import SamplerSettings
from .target import Target
from .weights import mode_weights

log = logging.getLogger(__name__)


def posterior_search(result):
    """The fit's object search rebuilt on its observations: the same view,
    terms and weights.  Part labels enter only from given part masks: the
    IUV proxy's labels are segmented about the fit's own pose, so as
    evidence they would make every other hypothesis look worse than it is."""
    from ..fit.object import make_search, search_view

    obs = search_view(result.observations, result.options.search_max_px)
    ph = result.human.params if result.human is not None else None
    return make_search(result.object.template, obs, result.options, ph)


def check_result(result):
    """ValueError unless ``result`` is a successful fit with an object and
    its observations."""
    if not getattr(result, "success", False):
        raise ValueError(f"result: cannot sample a failed fit ({getattr(result, 'message', '')})")
    if result.object is None:
        raise ValueError("result: the fit has no object to sample (no object mask was given)")
    if getattr(result, "observations", None) is None or getattr(result, "options", None) is None:
        raise ValueError("result: it holds no observations (a result read from JSON); fit the image again "
                         "in this process with sqfit.fit, then sample")


def sample(result, *, nwalkers=None, nsteps=None, rng=None, backend=None, human=False, settings=None,
           progress=False, **overrides) -> Posterior:
    """Sample the pose posterior of a fit with emcee.

    The object's rotation, translation, log scale and part states (and,
    with ``human=True``, the person's root rotation and translation) are
    sampled under the fit's own search loss (docs/posterior.md).  The
    walkers start at each distinct local optimum near the fit, the flipped
    one among them; each mode is sampled on its own and weighted by its
    evidence (bridge sampling).

    Parameters
    ----------
    result : FitResult
        A successful fit from :func:`sqfit.fit` in this process.
    nwalkers : int, optional
        Walkers per mode; default ``walkers_per_parameter`` times the number
        of parameters; at least twice that number.
    nsteps : int, optional
        Steps per mode (default ``SamplerSettings.nsteps``); the first
        ``discard_fraction`` are burn-in.
    rng : int or numpy.random.Generator, optional
        Seeds the walkers' starts, emcee's moves and the importance draws:
        the same seed gives the same posterior.
    backend : str or Path, optional
        An HDF5 file (emcee's HDFBackend, one group per mode): the chains
        are written there, and a run with the same file resumes them.
    human : bool
        Sample the person's root too (its keypoints join the likelihood).
    settings : SamplerSettings, optional
        ``**overrides`` replace single settings (``temperature=0.02``, ...).
    progress : bool
        emcee's progress bar.

    Returns
    -------
    Posterior
        Also attached to the result as ``result.posterior``.

    Raises
    ------
    ValueError
        A failed fit, a fit without an object or without its observations;
        ``nwalkers`` below twice the number of parameters; a backend that
        holds chains of another shape.

    Examples
    --------
    >>> import sqfit
    >>> from sqfit.datasets.sample import sample_path
    >>> test = sqfit.datasets.load(sample_path(), "test")
    >>> s = test[test.ids.index("trashcan_0000")]
    >>> r = sqfit.fit(s.image, s.masks, s.category, s.keypoints, s.camera)
    >>> post = sqfit.sample(r, nsteps=60, rng=0)
    >>> 0.0 <= post.flip_probability <= 1.0, bool(abs(post.weights.sum() - 1.0) < 1e-9)
    (True, True)
    """
    t0 = time.perf_counter()
    check_result(result)
    settings = (settings or SamplerSettings()).with_overrides(**overrides)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    search = posterior_search(result)
    target = Target(search, settings, human=result.human.params if human and result.human else None,
                    obs=result.observations)
    nwalkers, nsteps = _sizes(target, settings, nwalkers, nsteps)
    z_fit = search.space.from_params(result.object.params)
    modes = _modes(target, z_fit, settings, backend, regressor_starts(result, z_fit, settings))
    chains, mass, dropped = sample_modes(target, [z for _, z in modes], nwalkers, nsteps, rng, settings, backend,
                                         progress)
    post = _posterior(result, search, target, settings, chains, mass, dropped, z_fit, nwalkers, nsteps, t0)
    result.posterior = post
    return post


def _posterior(result, search, target, settings, chains, mass, dropped, z_fit, nwalkers, nsteps, t0):
    """The :class:`Posterior` of the sampled modes, heaviest first."""
    order = np.argsort(-mass.weights)
    info = {"temperature": settings.temperature, "term_temperatures": [list(t) for t in settings.term_temperatures],
            "nwalkers": nwalkers, "nsteps": nsteps, "discard": int(settings.discard_fraction * nsteps),
            "log_evidence": mass.log_evidence, "dropped_modes": len(dropped), "dropped_mass": float(sum(dropped)),
            "seconds": time.perf_counter() - t0}
    scene = {"space": search.space, "target": target, "template": result.object.template,
             "camera": result.camera, "image": result.image,
             "human": result.human.records() if result.human is not None else None}
    return Posterior(target.names, target.groups, [chains[k] for k in order], mass.weights[order],
                     target.join(z_fit), info, scene=scene)


def sample_modes(target, starts, nwalkers, nsteps, rng, settings, backend=None, progress=False):
    """Sample each mode on its own from its start, then weigh the modes.

    Every mode first runs ``pilot_steps``; modes whose pilot weight is below
    ``min_mode_weight`` stop there, the others run to ``nsteps``.
    ``target`` has ``names``, ``groups``, ``ndim``, ``lo``, ``hi``,
    ``join(start) -> x`` and ``target(x) -> log p``.  Returns ``(chains,
    mass, dropped)``: a :class:`ModeChain` per kept mode, the
    :class:`~sqfit.posterior.weights.ModeMass` of the kept modes, and the
    pilot weights of the dropped ones.
    """
    runs = [_ModeRun(target, z, k, nwalkers, rng, backend, settings) for k, z in enumerate(starts)]
    pilot = min(settings.pilot_steps, nsteps)
    keep, dropped = list(range(len(runs))), []
    if len(runs) > 1 and pilot < nsteps:
        for r in runs:
            r.advance(pilot, progress)
        w = _weigh([r.chain(pilot) for r in runs], target, rng, settings, settings.pilot_draws).weights
        keep = [k for k in keep if w[k] >= settings.min_mode_weight]
        dropped = [float(w[k]) for k in range(len(runs)) if k not in keep]
    for k in keep:
        runs[k].advance(nsteps, progress)
    chains = [runs[k].chain(nsteps) for k in keep]
    if hasattr(target, "same_mode"):
        chains = merge_modes(chains, target.same_mode)
    return chains, _weigh(chains, target, rng, settings, settings.proposal_draws), dropped


def merge_modes(chains, same_mode):
    """Chains whose means are one mode (``same_mode(x_a, x_b)``: started
    apart, they met during burn-in) become one, their walkers side by side."""
    merged = []
    for c in chains:
        mean = c.flat.mean(axis=0)
        for j, m in enumerate(merged):
            if same_mode(mean, m.flat.mean(axis=0)):
                merged[j] = ModeChain(m.start, np.concatenate([m.chain, c.chain], axis=1),
                                      np.concatenate([m.log_prob, c.log_prob], axis=1),
                                      np.concatenate([m.acceptance, c.acceptance]),
                                      np.maximum(m.autocorr, c.autocorr))
                break
        else:
            merged.append(c)
    return merged


def _weigh(chains, target, rng, settings, draws):
    modes = [(c.flat, c.log_prob.reshape(-1)) for c in chains]
    return mode_weights(target, modes, rng, draws, settings.proposal_dof, settings.proposal_inflation)


def _sizes(target, settings, nwalkers, nsteps):
    d = target.ndim
    nwalkers = settings.walkers_per_parameter * d if nwalkers is None else int(nwalkers)
    if nwalkers < 2 * d:
        raise ValueError(f"nwalkers must be at least {2 * d} (twice the {d} sampled parameters), got {nwalkers}")
    nsteps = settings.nsteps if nsteps is None else int(nsteps)
    if nsteps < 10:
        raise ValueError(f"nsteps must be at least 10, got {nsteps}")
    return nwalkers, nsteps


def regressor_starts(result, z_fit, settings):
    """Extra mode starts from the regressor the fit started from: the fit's
    vector turned to each yaw mode of the regressor's distribution that holds
    at least ``min_mode_weight`` (its elevation, along the mask's ray)."""
    regression = result.regression
    if regression is None:
        return []
    out = []
    for theta, mass in regression.yaw_modes(2):
        if mass >= settings.min_mode_weight:
            z = np.array(z_fit, float)
            z[:3] = axis_angle_from_matrix(view_rotation(theta, regression.elevation, regression.ray))
            out.append(z)
    return out


def _modes(target, z_fit, settings, backend, extra=()):
    """The modes to sample: those of a backend that holds them (a resumed
    run samples the same modes), else :func:`find_modes` from the fit and
    the ``extra`` starts."""
    import importlib.util

    if backend is not None and importlib.util.find_spec("h5py") is None:  # emcee's HDF backend needs it too
        raise ImportError("backend= needs h5py: pip install 'sqfit[posterior]'")
    if backend is not None and Path(backend).exists():
        import h5py

        with h5py.File(backend, "r") as f:
            if "sqfit_modes" in f.attrs:
                zs = np.atleast_2d(f.attrs["sqfit_modes"])
                if zs.shape[1] != len(target.search.space.names):
                    raise ValueError(f"backend {backend} holds modes of {zs.shape[1]} search parameters, this "
                                     f"fit has {len(target.search.space.names)}: choose another file")
                return [(None, z) for z in zs]
    modes = find_modes(target, z_fit, settings, extra)
    if backend is not None:
        import h5py

        Path(backend).parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(backend, "a") as f:
            f.attrs["sqfit_modes"] = np.array([z for _, z in modes])
    return modes


def principal_rotation(x, groups):
    """The sampled vector ``x`` with the entries of group ``"rotation"`` (a
    rotation vector, when there are three) at an angle of at most pi: the
    same rotation, where :class:`~sqfit.posterior.target.Target`'s Haar
    density is largest."""
    x = np.array(x, float)
    k = [i for i, g in enumerate(groups) if g == "rotation"]
    if len(k) == 3:
        x[k] = axis_angle_from_matrix(matrix_from_axis_angle(x[k]))
    return x


def _start(target, z, nwalkers, rng, settings):
    """Walkers in a small ball about the mode ``z``, each inside the bounds
    with a finite log probability."""
    spread = dict(settings.start_spread)
    sd = np.array([spread[g] for g in target.groups])
    x0 = principal_rotation(target.join(z), target.groups)
    lo, hi = target.lo + 1e-9, target.hi - 1e-9
    walkers = []
    for _ in range(50 * nwalkers):
        x = np.clip(x0 + sd * rng.standard_normal(len(x0)), lo, hi)
        if np.isfinite(target(x)):
            walkers.append(x)
            if len(walkers) == nwalkers:
                return np.array(walkers)
    raise ValueError("could not place the walkers: the mode has no finite log probability about it")


class _ModeRun:
    """One mode's emcee sampler, advanced in steps (a pilot, then the rest),
    continued from its backend when that holds steps already."""

    def __init__(self, target, z, k, nwalkers, rng, backend, settings):
        import emcee

        self.z, self.settings = np.asarray(z, float), settings
        be = _backend(backend, k, nwalkers, target.ndim)
        kinds = {"de": emcee.moves.DEMove, "snooker": emcee.moves.DESnookerMove, "stretch": emcee.moves.StretchMove,
                 "walk": emcee.moves.WalkMove}
        moves = [(kinds[name](), share) for name, share in settings.moves]
        # the target's own sampler coordinates when it has them (Target: along the camera ray)
        self.coords = target if settings.ray_coordinates and hasattr(target, "to_sampled") else None
        fn = target.log_prob_sampled if self.coords else target
        names = target.sampled_names if self.coords else target.names
        self.sampler = emcee.EnsembleSampler(nwalkers, target.ndim, fn, moves=moves, backend=be,
                                             parameter_names=names)
        self.done = be.iteration if be is not None and be.initialized else 0
        seed = int(rng.integers(2**31))
        start = _start(target, z, nwalkers, rng, settings)  # drawn on resume too: the rng stays in step
        if self.done == 0:
            self.sampler.random_state = np.random.RandomState(seed).get_state()
            self.state = self.coords.to_sampled(start) if self.coords else start
        else:
            self.state = self.sampler.get_last_sample()

    def advance(self, upto, progress=False):
        """Run until the chain has ``upto`` steps."""
        if upto > self.done:
            self.state = self.sampler.run_mcmc(self.state, upto - self.done, progress=progress)
            self.done = upto

    def chain(self, n):
        """The :class:`ModeChain` of the first ``n`` steps, burn-in dropped."""
        import emcee

        discard = int(self.settings.discard_fraction * n)
        chain, log_prob = self.sampler.get_chain()[discard:n], self.sampler.get_log_prob()[discard:n]
        if self.coords:  # back to the target's parameters, and its density
            log_prob = log_prob - 3.0 * chain[..., 5]
            chain = self.coords.from_sampled(chain)
        with np.errstate(invalid="ignore", divide="ignore"):  # a walker that never moved has no autocorrelation
            tau = emcee.autocorr.integrated_time(chain, tol=0, quiet=True)
        tau = np.where(np.isfinite(tau), tau, len(chain))  # counted as one sample per walker
        return ModeChain(self.z, chain, log_prob, self.sampler.acceptance_fraction, np.asarray(tau, float))


def _backend(path, k, nwalkers, ndim):
    """emcee's HDFBackend for mode ``k`` in ``path`` (None without a path);
    ValueError if it holds chains of another shape."""
    if path is None:
        return None
    import emcee

    be = emcee.backends.HDFBackend(str(path), name=f"mode{k}")
    if be.initialized and be.iteration > 0 and tuple(be.shape) != (nwalkers, ndim):
        raise ValueError(f"backend {path} holds chains of {be.shape[0]} walkers x {be.shape[1]} parameters; "
                         f"this run has {nwalkers} x {ndim}: choose another file or the same sizes")
    return be
