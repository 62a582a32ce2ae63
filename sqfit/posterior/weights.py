"""Mode weights by importance sampling.

The fraction of walkers in a mode says nothing of its probability: each
mode is sampled on its own, so the fraction is whatever the starts were.
Instead each mode's chain is summarised by a multivariate Student-t
(its mean, its covariance inflated), and the posterior's mass is estimated
by importance sampling from the equal mixture of these Student-t's, with
the deterministic-mixture estimator (an equal number of draws from each
component, each weighted by ``p(x) / q(x)`` with ``q`` the whole mixture).
A draw counts toward the mode whose component gives it the highest density,
so the weights sum to one and a mode sampled twice is not counted twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import gammaln, logsumexp


@dataclass(frozen=True)
class StudentT:
    """A multivariate Student-t: ``mean`` (d,), Cholesky factor ``chol`` of
    its scale matrix (d, d), ``dof`` degrees of freedom."""

    mean: np.ndarray
    chol: np.ndarray
    dof: float

    @classmethod
    def fit(cls, samples, dof=4.0, inflation=1.3):
        """The Student-t whose covariance is ``inflation**2`` times the
        sample covariance of ``samples`` (n, d)."""
        x = np.asarray(samples, float)
        d = x.shape[1]
        C = np.atleast_2d(np.cov(x.T)) if len(x) > 1 else np.eye(d)
        C = C + np.eye(d) * 1e-12 * max(np.trace(C) / d, 1e-12)
        scale = C * inflation**2 * (dof - 2.0) / dof
        return cls(x.mean(axis=0), np.linalg.cholesky(scale), float(dof))

    def logpdf(self, x):
        x = np.atleast_2d(np.asarray(x, float))
        d = len(self.mean)
        y = np.linalg.solve(self.chol, (x - self.mean).T)
        m = np.sum(y * y, axis=0)
        log_det = 2.0 * np.sum(np.log(np.diag(self.chol)))
        nu = self.dof
        return (gammaln(0.5 * (nu + d)) - gammaln(0.5 * nu) - 0.5 * d * np.log(nu * np.pi) - 0.5 * log_det
                - 0.5 * (nu + d) * np.log1p(m / nu))

    def draw(self, rng, n):
        d = len(self.mean)
        g = rng.standard_normal((n, d))
        w = rng.chisquare(self.dof, size=(n, 1)) / self.dof
        return self.mean + (g @ self.chol.T) / np.sqrt(w)


@dataclass(frozen=True)
class ModeMass:
    """What :func:`mode_weights` estimates: ``weights`` (K,) summing to one,
    ``log_evidence`` (the log of the unnormalised posterior's integral) and
    ``ess`` (Kish's effective number of the importance draws)."""

    weights: np.ndarray
    log_evidence: float
    ess: float


def mode_weights(log_prob, components, rng, n_draws) -> ModeMass:
    """Each mode's share of the posterior mass.

    Parameters
    ----------
    log_prob : callable
        ``log_prob(x) -> float``, the unnormalised log posterior (``-inf``
        outside its support).
    components : list of StudentT
        One per mode.
    rng : numpy.random.Generator
    n_draws : int
        Draws in all (split equally between the components).

    Examples
    --------
    Two Gaussians of mass 0.25 and 0.75:

    >>> from scipy.stats import norm
    >>> lp = lambda x: np.log(0.25 * norm.pdf(x[0], -5) + 0.75 * norm.pdf(x[0], 5))
    >>> comps = [StudentT(np.array([m]), np.eye(1), 4.0) for m in (-5.0, 5.0)]
    >>> w = mode_weights(lp, comps, np.random.default_rng(0), 4000).weights
    >>> np.round(w, 2).tolist()
    [0.25, 0.75]
    """
    K = len(components)
    per = max(int(n_draws) // K, 1)
    draws = np.vstack([c.draw(rng, per) for c in components])
    logq_k = np.stack([c.logpdf(draws) for c in components])  # (K, n)
    logq = logsumexp(logq_k, axis=0) - np.log(K)
    logp = np.array([log_prob(x) for x in draws])
    logw = np.where(np.isfinite(logp), logp - logq, -np.inf)
    if not np.any(np.isfinite(logw)):
        raise ValueError("no importance draw has a finite log probability; the modes' chains are degenerate")
    owner = np.argmax(logq_k, axis=0)
    total = logsumexp(logw)
    weights = np.array([np.exp(logsumexp(logw[owner == k]) - total) if np.any(owner == k) else 0.0
                        for k in range(K)])
    w = np.exp(logw - logw.max())
    return ModeMass(weights / weights.sum(), float(total - np.log(len(draws))), float(w.sum() ** 2 / np.sum(w * w)))
