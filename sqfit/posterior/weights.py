"""Mode weights from each mode's evidence, by bridge sampling.

The fraction of walkers in a mode says nothing of its probability: each
mode is sampled on its own, so the fraction is whatever the starts were.
Instead each mode's evidence (the integral of the unnormalised posterior
over the mode) is estimated by bridge sampling (Meng and Wong's optimal
bridge, iterated): between the mode's own chain and draws from a Student-t
fitted to the first half of that chain, the second half serving as the
posterior's samples.  Unlike plain importance sampling from the Student-t,
the bridge stays accurate when the Student-t fits the mode only roughly.
A mode's weight is its evidence over the sum of all modes'.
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
        C = C + np.eye(d) * 1e-10 * max(np.trace(C) / d, 1e-12)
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


def bridge_log_evidence(l_post, l_prop, iterations=100, tol=1e-10) -> float:
    """The optimal bridge sampling estimate of ``log Z``.

    ``l_post`` are ``log p - log q`` at samples of the posterior, ``l_prop``
    the same at draws from the proposal ``q`` (``-inf`` where ``p`` is 0).
    """
    l1, l2 = np.asarray(l_post, float), np.asarray(l_prop, float)
    n1, n2 = len(l1), len(l2)
    s1, s2 = n1 / (n1 + n2), n2 / (n1 + n2)
    shift = float(np.median(l1))
    e1, e2 = np.exp(l1 - shift), np.exp(np.where(np.isfinite(l2), l2 - shift, -np.inf))
    r = 1.0
    for _ in range(iterations):
        num = np.mean(e2 / (s1 * e2 + s2 * r))
        den = np.mean(1.0 / (s1 * e1 + s2 * r))
        new = num / den
        if abs(new - r) <= tol * r:
            r = new
            break
        r = new
    return float(np.log(r) + shift)


@dataclass(frozen=True)
class ModeMass:
    """What :func:`mode_weights` estimates: ``weights`` (K,) summing to one,
    ``log_evidence`` per mode (K,) and their total."""

    weights: np.ndarray
    log_evidence_modes: np.ndarray

    @property
    def log_evidence(self) -> float:
        return float(logsumexp(self.log_evidence_modes))


def mode_evidence(log_prob, samples, sample_logp, rng, n_draws, dof=4.0, inflation=1.3, max_samples=4000) -> float:
    """``log Z`` of one mode from its chain: ``samples`` (n, d) with their
    ``sample_logp`` (n,), in chain order (the first half fits the
    Student-t proposal, the second half, thinned to ``max_samples``, is the
    bridge's posterior side)."""
    x, lp = np.asarray(samples, float), np.asarray(sample_logp, float)
    half = len(x) // 2
    q = StudentT.fit(x[:half], dof, inflation)
    step = max(1, (len(x) - half) // max_samples)
    x2, lp2 = x[half::step], lp[half::step]
    draws = q.draw(rng, int(n_draws))
    lp_draws = np.array([log_prob(y) for y in draws])
    l_post = lp2 - q.logpdf(x2)
    l_prop = np.where(np.isfinite(lp_draws), lp_draws - q.logpdf(draws), -np.inf)
    return bridge_log_evidence(l_post, l_prop)


def mode_weights(log_prob, modes, rng, n_draws, dof=4.0, inflation=1.3) -> ModeMass:
    """Each mode's share of the posterior mass.

    Parameters
    ----------
    log_prob : callable
        ``log_prob(x) -> float``, the unnormalised log posterior (``-inf``
        outside its support).
    modes : list of (samples, sample_logp)
        Each mode's chain, flattened in step order, and its log probabilities.
    rng : numpy.random.Generator
    n_draws : int
        Proposal draws per mode.

    Examples
    --------
    Two Gaussians of mass 0.25 and 0.75:

    >>> from scipy.stats import norm
    >>> lp = lambda x: float(np.log(0.25 * norm.pdf(x[0], -5) + 0.75 * norm.pdf(x[0], 5)))
    >>> rng = np.random.default_rng(0)
    >>> chains = [c + rng.standard_normal((4000, 1)) for c in (-5.0, 5.0)]
    >>> w = mode_weights(lp, [(c, [lp(v) for v in c]) for c in chains], rng, 1000).weights
    >>> np.round(w, 2).tolist()
    [0.25, 0.75]
    """
    logz = np.array([mode_evidence(log_prob, x, lp, rng, n_draws, dof, inflation) for x, lp in modes])
    return ModeMass(np.exp(logz - logsumexp(logz)), logz)
