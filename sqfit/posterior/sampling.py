"""``sqfit.sample``: emcee's ensemble sampler over the pose posterior of a
fit, one run per mode, the modes weighted by importance sampling."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from .modes import find_modes
from .posterior import ModeChain, Posterior
from .settings import SamplerSettings
from .target import Target
from .weights import StudentT, mode_weights

log = logging.getLogger(__name__)


def posterior_search(result):
    """The fit's object search rebuilt on its observations: the same view,
    terms, weights and part labels (the IUV proxy's, segmented at the fitted
    pose, where the fit used it)."""
    from ..fit.object import make_search, search_view
    from ..observe.maps import image_edges, iuv_proxy_labels

    obs = search_view(result.observations, result.options.search_max_px)
    ph = result.human.params if result.human is not None else None
    search = make_search(result.object.template, obs, result.options, ph)
    o = result.options
    if search.part_labels is None and o.flags.iuv and o.proxy_rounds > 0 and result.object.template.leaves:
        z = search.space.from_params(result.object.params)
        search.part_labels = iuv_proxy_labels(image_edges(obs.image), obs.masks["object"], search.render(z),
                                              erode_px=o.proxy_erode_px)
    return search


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
    one among them; each mode is sampled on its own and weighted by
    importance sampling.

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
    >>> 0.0 <= post.flip_probability <= 1.0, abs(post.weights.sum() - 1.0) < 1e-9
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
    modes = _modes(target, z_fit, settings, backend)
    chains = [_run_mode(target, z, k, nwalkers, nsteps, rng, backend, settings, progress)
              for k, (_, z) in enumerate(modes)]
    comps = [StudentT.fit(c.flat, settings.proposal_dof, settings.proposal_inflation) for c in chains]
    mass = mode_weights(target, comps, rng, settings.proposal_draws)
    order = np.argsort(-mass.weights)
    info = {"temperature": settings.temperature, "nwalkers": nwalkers, "nsteps": nsteps,
            "discard": int(settings.discard_fraction * nsteps), "log_evidence": mass.log_evidence,
            "importance_ess": mass.ess, "seconds": time.perf_counter() - t0}
    scene = {"space": search.space, "target": target, "template": result.object.template,
             "camera": result.camera, "image": result.image,
             "human": result.human.records() if result.human is not None else None}
    post = Posterior(target.names, target.groups, [chains[k] for k in order], mass.weights[order],
                     target.join(z_fit), info, scene=scene)
    result.posterior = post
    return post


def _sizes(target, settings, nwalkers, nsteps):
    d = target.ndim
    nwalkers = settings.walkers_per_parameter * d if nwalkers is None else int(nwalkers)
    if nwalkers < 2 * d:
        raise ValueError(f"nwalkers must be at least {2 * d} (twice the {d} sampled parameters), got {nwalkers}")
    nsteps = settings.nsteps if nsteps is None else int(nsteps)
    if nsteps < 10:
        raise ValueError(f"nsteps must be at least 10, got {nsteps}")
    return nwalkers, nsteps


def _modes(target, z_fit, settings, backend):
    """The modes to sample: those of a backend that holds them (a resumed
    run samples the same modes), else :func:`find_modes`."""
    if backend is not None and Path(backend).exists():
        import h5py

        with h5py.File(backend, "r") as f:
            if "sqfit_modes" in f.attrs:
                zs = np.atleast_2d(f.attrs["sqfit_modes"])
                if zs.shape[1] != len(target.search.space.names):
                    raise ValueError(f"backend {backend} holds modes of {zs.shape[1]} search parameters, this "
                                     f"fit has {len(target.search.space.names)}: choose another file")
                return [(None, z) for z in zs]
    modes = find_modes(target, z_fit, settings)
    if backend is not None:
        import h5py

        Path(backend).parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(backend, "a") as f:
            f.attrs["sqfit_modes"] = np.array([z for _, z in modes])
    return modes


def _start(target, z, nwalkers, rng, settings):
    """Walkers in a small ball about the mode ``z``, each inside the bounds
    with a finite log probability."""
    spread = dict(settings.start_spread)
    sd = np.array([spread[g] for g in target.groups])
    x0 = target.join(z)
    lo, hi = target.lo + 1e-9, target.hi - 1e-9
    walkers = []
    for _ in range(50 * nwalkers):
        x = np.clip(x0 + sd * rng.standard_normal(len(x0)), lo, hi)
        if np.isfinite(target(x)):
            walkers.append(x)
            if len(walkers) == nwalkers:
                return np.array(walkers)
    raise ValueError("could not place the walkers: the mode has no finite log probability about it")


def _run_mode(target, z, k, nwalkers, nsteps, rng, backend, settings, progress):
    import emcee

    be = _backend(backend, k, nwalkers, target.ndim)
    moves = [(emcee.moves.DEMove(), settings.de_fraction), (emcee.moves.DESnookerMove(), 1 - settings.de_fraction)]
    sampler = emcee.EnsembleSampler(nwalkers, target.ndim, target, moves=moves, backend=be,
                                    parameter_names=target.names)
    done = be.iteration if be is not None and be.initialized else 0
    if done == 0:
        sampler.random_state = np.random.RandomState(int(rng.integers(2**31))).get_state()
        start = _start(target, z, nwalkers, rng, settings)
    else:
        start = sampler.get_last_sample()
        rng.integers(2**31)  # the same draws as a fresh run, so the importance sampler's match
        _start(target, z, nwalkers, rng, settings)
    if nsteps > done:
        sampler.run_mcmc(start, nsteps - done, progress=progress)
    discard = int(settings.discard_fraction * nsteps)
    chain = sampler.get_chain(discard=discard)[: nsteps - discard]
    tau = emcee.autocorr.integrated_time(chain, tol=0, quiet=True)
    return ModeChain(np.asarray(z, float), chain, sampler.get_log_prob(discard=discard)[: nsteps - discard],
                     sampler.acceptance_fraction, np.asarray(tau, float))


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
