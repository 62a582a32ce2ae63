"""Every setting of :func:`sqfit.sample` in one documented place: the
likelihood's temperature and noise scales, the sampler's size, how the modes
are found and how their weights are estimated."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from ..fit.options import coerced


@dataclass(frozen=True)
class SamplerSettings:
    """Settings of the posterior sampler.

    The log-likelihood is the object search's own loss (the stage table's
    ``object_search`` terms and weights), each term over its temperature:
    ``log p = -sum_k w_k E_k / T_k``, with ``T_k`` from
    ``term_temperatures`` or else ``temperature``.  The loss is a weighted
    sum of area fractions of the object mask and of priors, so it has no
    natural noise scale; the temperatures are chosen on a training split
    (docs/posterior.md) and never on a test split.  With ``human=True`` the person's keypoints add
    ``-0.5 * sum r^2 / keypoint_noise_px^2`` (``r`` the keypoint term's
    Geman-McClure residuals, pixels at 256 px).

    Examples
    --------
    >>> s = SamplerSettings().with_overrides(nsteps=100)
    >>> s.nsteps, s.walkers_per_parameter
    (100, 3)
    """

    temperature: float = 0.05  # the loss's temperature (chosen on a training split)
    # the terms that tie the object to the fitted person and its size prior are
    # softer: the person's own depth is uncertain (chosen on the same split)
    term_temperatures: tuple = (("scale_prior", 1.0), ("floor", 1.0), ("above_floor", 1.0), ("contact", 1.0),
                                ("reach", 1.0), ("near", 1.0))
    keypoint_noise_px: float = 8.0  # human=True: the keypoints' noise scale, pixels at 256 px
    walkers_per_parameter: int = 3  # default nwalkers: this many per sampled parameter
    nsteps: int = 400  # default steps per mode
    pilot_steps: int = 50  # every mode runs this far; then modes lighter than min_mode_weight stop
    min_mode_weight: float = 0.01
    pilot_draws: int = 400  # the pilot's Student-t draws per mode
    discard_fraction: float = 0.3  # the first steps dropped as burn-in
    # the walkers' initial spread about a mode, per parameter group
    start_spread: tuple = (("rotation", 0.03), ("translation", 0.01), ("depth", 0.03), ("log_scale", 0.02),
                           ("joints", 0.05), ("human_rotation", 0.02), ("human_translation", 0.01))
    # modes: the fit, and the fit turned about the object's up axis by these
    mode_yaws_deg: tuple = (0.0, 180.0, 90.0, -90.0)
    mode_evals: int = 300  # NLopt evaluations to bring each candidate to its local optimum
    mode_window: float = 25.0  # a candidate this far (log probability) below the best is dropped
    mode_distinct_deg: float = 30.0  # optima closer in rotation than this ...
    mode_distinct_depth: float = 0.1  # ... and in depth than this fraction are one mode
    # mode weights: each mode's evidence by bridge sampling against a Student-t fitted to its chain
    proposal_draws: int = 1000  # the Student-t's draws per mode
    proposal_dof: float = 4.0  # the Student-t's degrees of freedom
    proposal_inflation: float = 1.3  # its scale over the chain's sample covariance
    # emcee's moves and their shares: "de" (differential evolution), "snooker"
    # (DE snooker), "stretch" (the affine-invariant stretch), "walk" (the walk move)
    moves: tuple = (("de", 0.8), ("snooker", 0.2))
    ray_coordinates: bool = True  # walkers move in tx/tz, ty/tz, log tz (else in tx, ty, tz)

    def with_overrides(self, **kw) -> "SamplerSettings":
        """A copy with settings replaced by name (each checked against its
        field's type); unknown names raise ValueError."""
        names = {f.name for f in fields(self)}
        bad = set(kw) - names
        if bad:
            raise ValueError(f"unknown sampler settings {sorted(bad)}; settings: {sorted(names)}")
        return replace(self, **{k: coerced(k, v, getattr(self, k)) for k, v in kw.items()})
