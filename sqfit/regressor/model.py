"""The regressor: linear models on standardised features (numpy and scipy).

- **Yaw**: a softmax over :data:`YAW_BINS` bins of the view yaw (a full
  turn, so an object and its front/back flip are different bins), with
  weights shared by every category plus a correction of each category's own,
  both L2-penalised.  It is trained on soft labels (a von Mises kernel of
  one bin's width about the true yaw).  The refined yaw is the circular mean
  of the most probable bin and its two neighbours.
- **Elevation, log size and depth ratio**: ridge regression per category,
  the penalty chosen by leave-one-out error (closed form from an SVD).
- **Part states**: the same, one model per category and leaf, on the
  fraction of the joint's range.

Each continuous output keeps its leave-one-out RMS error: that is the spread
:func:`sqfit.regress` reports.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from ..templates.template import CATEGORIES
from .features import FEATURE_VERSION, LENGTH
from .targets import CONTINUOUS

MODEL_FORMAT = "sqfit-regressor"
YAW_BINS = 24
#: The soft labels' von Mises concentration: about one bin wide.
LABEL_KAPPA = 1.0 / (2 * math.pi / YAW_BINS) ** 2
#: The ridge penalties tried (on standardised features).
RIDGE_PENALTIES = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)
#: The softmax penalties tried: ``(shared, per category)``, per sample.
SOFTMAX_PENALTIES = ((1e-4, 1e-3), (1e-3, 1e-3), (1e-3, 1e-2), (1e-2, 1e-1))


class ModelError(ValueError):
    """A regressor model that cannot be used; the message says how to
    retrain."""


def bin_centres(n=YAW_BINS):
    return 2 * math.pi * np.arange(n) / n


def soft_labels(theta, n=YAW_BINS, kappa=LABEL_KAPPA):
    """(len(theta), n) von Mises weights of each yaw over the bins, rows summing to 1."""
    d = np.cos(np.asarray(theta, float)[:, None] - bin_centres(n)[None])
    w = np.exp(kappa * (d - 1.0))
    return w / w.sum(axis=1, keepdims=True)


def _softmax(a):
    a = a - a.max(axis=1, keepdims=True)
    e = np.exp(a)
    return e / e.sum(axis=1, keepdims=True)


def with_bias(Z):
    """``Z`` with a column of ones appended (the models' intercept)."""
    return np.hstack([Z, np.ones((len(Z), 1))])


def fit_softmax(Z, cats, Y, penalties, n_categories, maxiter=300):
    """Shared and per-category softmax weights ``(W0 (d, k), Wc (C, d, k))``
    minimising the mean cross-entropy against soft labels ``Y`` plus
    ``penalties[0] |W0|^2 + penalties[1] sum |Wc|^2``.  A category without
    samples keeps ``Wc = 0`` (its minimum), so only the others are optimised:
    training on a few categories does not pay for all of them."""
    n, d = Z.shape
    k = Y.shape[1]
    present = [c for c in range(n_categories) if np.any(cats == c)]
    groups = [np.flatnonzero(cats == c) for c in present]
    size = d * k

    def f(w):
        W0, Wc = w[:size].reshape(d, k), w[size:].reshape(len(present), d, k)
        logits = Z @ W0
        for j, g in enumerate(groups):
            logits[g] += Z[g] @ Wc[j]
        P = _softmax(logits)
        loss = -np.sum(Y * np.log(P + 1e-300)) / n
        G = (P - Y) / n
        gWc = np.stack([Z[g].T @ G[g] for g in groups]) if groups else np.zeros_like(Wc)
        loss += penalties[0] * np.sum(W0**2) + penalties[1] * np.sum(Wc**2)
        grad = np.r_[(Z.T @ G + 2 * penalties[0] * W0).ravel(), (gWc + 2 * penalties[1] * Wc).ravel()]
        return loss, grad

    res = minimize(f, np.zeros(size * (1 + len(present))), jac=True, method="L-BFGS-B",
                   options={"maxiter": maxiter})
    Wc = np.zeros((n_categories, d, k))
    Wc[present] = res.x[size:].reshape(len(present), d, k)
    return res.x[:size].reshape(d, k), Wc


def softmax_probs(Z, cats, W0, Wc):
    logits = Z @ W0
    for c in np.unique(cats):
        g = cats == c
        logits[g] += Z[g] @ Wc[c]
    return _softmax(logits)


def fit_ridge(Z, y, penalties=RIDGE_PENALTIES):
    """Ridge weights (d + 1,) of ``y`` on ``Z`` (the last weight the mean),
    the penalty chosen by leave-one-out error; returns ``(w, loo_rms)``."""
    mu = float(y.mean())
    if len(y) < 3:
        return np.r_[np.zeros(Z.shape[1]), mu], float(np.std(y)) if len(y) else 0.0
    Zc = Z - Z.mean(axis=0)
    U, s, Vt = np.linalg.svd(Zc, full_matrices=False)
    uty = U.T @ (y - mu)
    best = None
    for lam in penalties:
        f = s**2 / (s**2 + lam)
        fitted = U @ (f * uty)
        h = (U**2) @ f + 1.0 / len(y)
        loo = np.sqrt(np.mean(((y - mu - fitted) / np.maximum(1 - h, 1e-6)) ** 2))
        if best is None or loo < best[0]:
            best = (loo, lam, Vt.T @ (s / (s**2 + lam) * uty))
    loo, _, w = best
    return np.r_[w, mu - Z.mean(axis=0) @ w], float(loo)


@dataclass
class Regressor:
    """A trained regressor (see the module's notes); :func:`train` makes one,
    :meth:`save` and :meth:`load` store it."""

    mean: np.ndarray
    std: np.ndarray
    yaw_shared: np.ndarray
    yaw_category: np.ndarray
    continuous: np.ndarray  # (C, LENGTH + 1, len(CONTINUOUS))
    continuous_spread: np.ndarray  # (C, len(CONTINUOUS))
    parts: dict = field(default_factory=dict)  # "category/leaf" -> (LENGTH + 1,)
    parts_spread: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def standardise(self, X):
        return (np.atleast_2d(X) - self.mean) / self.std

    def predict(self, x, category):
        """``(yaw probabilities (YAW_BINS,), continuous (5,), continuous spread
        (5,), parts {leaf: fraction}, parts spread {leaf: rms})`` of one
        feature vector."""
        c = CATEGORIES.index(category)
        zb = with_bias(self.standardise(x))
        p = softmax_probs(zb, np.array([c]), self.yaw_shared, self.yaw_category)[0]
        zb = zb[0]
        cont = zb @ self.continuous[c]
        prefix = f"{category}/"
        parts = {k[len(prefix):]: float(zb @ w) for k, w in self.parts.items() if k.startswith(prefix)}
        spread = {k[len(prefix):]: v for k, v in self.parts_spread.items() if k.startswith(prefix)}
        return p, cont, self.continuous_spread[c], parts, spread

    # storage ------------------------------------------------------------------
    def save(self, path):
        """Write the model to ``path`` (.npz, float32 weights), atomically."""
        from ..datasets.format import write_bytes

        keys = sorted(self.parts)
        meta = {**self.meta, "format": MODEL_FORMAT, "feature_version": FEATURE_VERSION, "yaw_bins": YAW_BINS,
                "categories": list(CATEGORIES), "continuous": list(CONTINUOUS), "part_keys": keys,
                "parts_spread": [self.parts_spread[k] for k in keys]}
        buf = io.BytesIO()
        np.savez_compressed(buf, meta=np.array(json.dumps(meta)), mean=self.mean, std=self.std,
                            yaw_shared=self.yaw_shared.astype(np.float32),
                            yaw_category=self.yaw_category.astype(np.float32),
                            continuous=self.continuous.astype(np.float32), continuous_spread=self.continuous_spread,
                            parts=np.array([self.parts[k] for k in keys], np.float32).reshape(len(keys), -1))
        write_bytes(Path(path), buf.getvalue())

    @classmethod
    def load(cls, path):
        """The model stored at ``path``; :class:`ModelError` (saying how to
        retrain) when it is missing, unreadable or of another feature version."""
        path = Path(path)
        retrain = ("retrain it with `sqfit train-regressor DATASET --split train --out MODEL` "
                   "(docs/regressor.md), or fit with regressor=False")
        if not path.exists():
            raise ModelError(f"regressor model not found: {path}; {retrain}")
        try:
            with np.load(path, allow_pickle=False) as d:
                meta = json.loads(str(d["meta"]))
                arrays = {k: d[k].astype(float) for k in ("mean", "std", "yaw_shared", "yaw_category", "continuous",
                                                          "continuous_spread", "parts")}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise ModelError(f"regressor model {path} is unreadable ({type(exc).__name__}: {exc}); {retrain}") from None
        if meta.get("format") != MODEL_FORMAT or meta.get("feature_version") != FEATURE_VERSION:
            raise ModelError(f"regressor model {path} has feature version {meta.get('feature_version')!r}, "
                             f"this sqfit computes version {FEATURE_VERSION}; {retrain}")
        if meta.get("categories") != list(CATEGORIES) or arrays["mean"].shape != (LENGTH,):
            raise ModelError(f"regressor model {path} was trained for other categories or features; {retrain}")
        keys = meta.pop("part_keys")
        spread = dict(zip(keys, meta.pop("parts_spread")))
        parts = {k: arrays["parts"][i] for i, k in enumerate(keys)}
        return cls(arrays["mean"], arrays["std"], arrays["yaw_shared"], arrays["yaw_category"], arrays["continuous"],
                   arrays["continuous_spread"], parts, spread, meta)
