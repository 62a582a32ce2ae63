"""What a :class:`~sqfit.posterior.posterior.Posterior` shows: its summary
table, its InferenceData, a corner plot and the modes drawn on the image."""

from __future__ import annotations

import numpy as np

from .posterior import YAW, weighted_quantiles

_EXTRA = "pip install 'sqfit[posterior]'"


class SummaryTable:
    """Rows of a posterior's summary: parameter, mean, sd, 5%, 50%, 95%
    (weighted over the modes), ess (summed over the modes) and r_hat (the
    largest of the modes')."""

    COLUMNS = ("parameter", "mean", "sd", "5%", "50%", "95%", "ess", "r_hat")

    def __init__(self, rows, flip_probability, weights):
        self.rows, self.flip_probability, self.weights = rows, flip_probability, weights

    @classmethod
    def of(cls, post):
        x, w = post.samples()
        ess, rhat = post.ess, post.rhat
        rows = []
        for k, name in enumerate([*post.names, YAW]):
            mean = float(np.sum(w * x[:, k]) / w.sum())
            sd = float(np.sqrt(np.sum(w * (x[:, k] - mean) ** 2) / w.sum()))
            q = weighted_quantiles(x[:, k], w, (5, 50, 95))
            rows.append((name, mean, sd, *q.tolist(), ess.get(name, float("nan")), rhat.get(name, float("nan"))))
        return cls(rows, post.flip_probability, post.weights.tolist())

    def to_pandas(self):
        """The table as a pandas DataFrame indexed by parameter."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError(f"to_pandas needs pandas: {_EXTRA}") from None
        return pd.DataFrame([r[1:] for r in self.rows], index=[r[0] for r in self.rows], columns=self.COLUMNS[1:])

    def __str__(self):
        head = f"{'parameter':<14}" + "".join(f"{c:>10}" for c in self.COLUMNS[1:])
        lines = [head] + [f"{r[0]:<14}" + "".join(f"{v:>10.4g}" for v in r[1:]) for r in self.rows]
        lines.append(f"modes' weights {np.round(self.weights, 3).tolist()}, flip probability {self.flip_probability:.3f}")
        return "\n".join(lines)

    def _repr_html_(self):
        head = "".join(f"<th>{c}</th>" for c in self.COLUMNS)
        body = "".join("<tr><td>" + r[0] + "</td>" + "".join(f"<td>{v:.4g}</td>" for v in r[1:]) + "</tr>"
                       for r in self.rows)
        return (f"<table><tr>{head}</tr>{body}</table><p>modes' weights {np.round(self.weights, 3).tolist()}, "
                f"flip probability {self.flip_probability:.3f}</p>")


def to_arviz(post, mode=None):
    """One mode's chain as ArviZ InferenceData (walkers as chains)."""
    post._need_chains()
    try:
        import arviz as az
    except ImportError:
        raise ImportError(f"to_arviz needs ArviZ: {_EXTRA}") from None
    k = int(np.argmax(post.weights)) if mode is None else int(mode)
    if not 0 <= k < len(post.mode_chains):
        raise ValueError(f"mode must be in 0..{len(post.mode_chains) - 1}, got {mode}")
    m = post.mode_chains[k]
    chain = np.swapaxes(m.chain, 0, 1)  # (walkers, steps, ndim)
    data = {n.replace(".", "_"): chain[:, :, j] for j, n in enumerate(post.names)}
    return az.from_dict(posterior=data, sample_stats={"lp": np.swapaxes(m.log_prob, 0, 1)},
                        attrs={"mode": k, "weight": float(post.weights[k]), "sampler": "emcee"})


def corner_plot(post, **kwargs):
    """A corner plot of the weighted samples (all modes), the best fit marked."""
    try:
        import corner
    except ImportError:
        raise ImportError(f"corner needs the corner package: {_EXTRA}") from None
    x, w = post.samples()
    keep = np.ptp(x, axis=0) > 0
    labels = [n for n, k in zip([*post.names, YAW], keep) if k]
    truths = np.append(post.reference, _ref_yaw(post))[keep]
    kw = dict(labels=labels, truths=truths, truth_color="tab:red", plot_datapoints=False, bins=30)
    kw.update(kwargs)
    return corner.corner(x[:, keep], weights=w, **kw)


def _ref_yaw(post):
    from .posterior import yaw_of

    return float(yaw_of(post.reference[:3]))


def draw_modes(post, image=None, size=192):
    """One row per mode: its mean pose over the image, from the side and
    from above, labelled with its weight."""
    from ..render.pictures import fit_views, label

    post._need_chains()
    sc = post._scene
    img = sc["image"] if image is None else image
    if img is None or sc["camera"] is None:
        raise ValueError("draw needs the image: pass image=...")
    rows, flipped = [], [m["flipped"] for m in post.modes]
    for k, (m, W) in enumerate(zip(post.mode_chains, post.weights)):
        mean = m.flat.mean(axis=0)
        z, _ = sc["target"].split(mean)
        obj = sc["template"].pose(sc["space"].to_params(z)).records()
        records = {"object": obj, **({"human": sc["human"]} if sc["human"] else {})}
        row = fit_views(img, sc["camera"], records, size)
        band = np.full((18, row.shape[1], 3), 255, np.uint8)
        rows.append(np.vstack([label(band, f"mode {k}: weight {W:.2f}" + (" (flipped)" if flipped[k] else "")), row]))
    width = max(r.shape[1] for r in rows)
    return np.vstack([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows])
