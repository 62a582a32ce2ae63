"""Training the regressor on a dataset split (``sqfit train-regressor``)."""

from __future__ import annotations

import logging
import time

import numpy as np

from ..templates.template import CATEGORIES, load_template
from .features import LENGTH, features
from .model import (SOFTMAX_PENALTIES, YAW_BINS, Regressor, with_bias, fit_ridge, fit_softmax, soft_labels,
                    softmax_probs)
from .targets import CONTINUOUS, sample_targets

log = logging.getLogger(__name__)


def training_table(dataset, progress=None):
    """Features and targets of every sample of ``dataset`` (a
    :class:`~sqfit.datasets.Dataset` split): ``(X, categories, theta,
    continuous, parts)``; samples without an object mask are skipped."""
    X, cats, theta, cont, parts = [], [], [], [], []
    for k in range(len(dataset)):
        s = dataset[k]
        if s.masks.get("object") is None or not s.masks["object"].any():
            log.debug("%s: no object mask, skipped", s.id)
            continue
        X.append(features(s.image, s.masks, s.category, s.keypoints, s.camera))
        th, c, p = sample_targets(s)
        cats.append(CATEGORIES.index(s.category))
        theta.append(th)
        cont.append(c)
        parts.append(p)
        if progress is not None:
            progress()
    if not X:
        raise ValueError("the training split holds no sample with an object mask")
    return np.array(X), np.array(cats), np.array(theta), np.array(cont), parts


def yaw_error_deg(P, theta):
    """Median angle (degrees) between the most probable bin and the true yaw."""
    best = 2 * np.pi * np.argmax(P, axis=1) / P.shape[1]
    d = np.abs((best - theta + np.pi) % (2 * np.pi) - np.pi)
    return float(np.degrees(np.median(d)))


def choose_softmax_penalties(Z, cats, theta, seed):
    """The penalties of :data:`SOFTMAX_PENALTIES` with the least held-out
    cross-entropy on a seeded fifth of the samples."""
    rng = np.random.default_rng(seed)
    held = rng.random(len(Z)) < 0.2
    Y = soft_labels(theta)
    scores = []
    for pen in SOFTMAX_PENALTIES:
        W0, Wc = fit_softmax(Z[~held], cats[~held], Y[~held], pen, len(CATEGORIES))
        P = softmax_probs(Z[held], cats[held], W0, Wc)
        ce = float(-np.mean(np.sum(Y[held] * np.log(P + 1e-300), axis=1)))
        scores.append(ce)
        log.info("softmax penalties %s: held-out cross-entropy %.3f, median bin error %.1f deg", pen, ce,
                 yaw_error_deg(P, theta[held]))
    return SOFTMAX_PENALTIES[int(np.argmin(scores))], scores


def _continuous_heads(Zb, cats, cont):
    W = np.zeros((len(CATEGORIES), LENGTH + 1, len(CONTINUOUS)))
    spread = np.zeros((len(CATEGORIES), len(CONTINUOUS)))
    for c in range(len(CATEGORIES)):
        rows = cats == c
        for j in range(len(CONTINUOUS)):
            ok = rows & np.isfinite(cont[:, j])
            if ok.any():
                W[c, :, j], spread[c, j] = fit_ridge(Zb[ok, :-1], cont[ok, j])
    return W, spread


def _part_heads(Zb, cats, parts):
    heads, spread = {}, {}
    for c, name in enumerate(CATEGORIES):
        rows = np.flatnonzero(cats == c)
        for leaf in load_template(name).leaves:
            if len(rows) == 0:
                continue
            y = np.array([parts[i][leaf.name] for i in rows])
            heads[f"{name}/{leaf.name}"], spread[f"{name}/{leaf.name}"] = fit_ridge(Zb[rows, :-1], y)
    return heads, spread


def train(dataset, seed=0, command=""):
    """A :class:`~sqfit.regressor.model.Regressor` trained on ``dataset`` (a
    dataset split) at ``seed`` (the held-out fifth that picks the softmax
    penalties); ``command`` is recorded in the model."""
    t0 = time.perf_counter()
    X, cats, theta, cont, parts = training_table(dataset)
    mean, std = X.mean(axis=0), X.std(axis=0)
    std = np.where(std > 1e-8, std, 1.0)
    Z = with_bias((X - mean) / std)
    pen, scores = choose_softmax_penalties(Z, cats, theta, seed)
    W0, Wc = fit_softmax(Z, cats, soft_labels(theta), pen, len(CATEGORIES))
    Wcont, spread = _continuous_heads(Z, cats, cont)
    heads, pspread = _part_heads(Z, cats, parts)
    generator = getattr(dataset, "meta", {}).get("generator", {})
    meta = {"command": command, "seed": int(seed), "samples": int(len(X)), "yaw_bins": YAW_BINS,
            "dataset": {k: generator.get(k) for k in ("name", "sqfit_version", "seed", "per_category", "size")},
            "softmax_penalties": list(pen), "held_out_cross_entropy": scores,
            "seconds": round(time.perf_counter() - t0, 1)}
    return Regressor(mean, std, W0, Wc, Wcont, spread, heads, pspread, meta)
