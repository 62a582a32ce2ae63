"""Posed models flattened into stacked primitive arrays for the renderers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Instance labels in rendered instance maps (0 is background).
INSTANCE_IDS = {"human": 1, "object": 2}


@dataclass
class SceneArrays:
    """Stacked parameters of ``m`` primitives.

    ``instance`` is 1 (human) or 2 (object); ``part`` is the index of the part
    in its template (0 = root), so ``(instance, part)`` identifies a primitive.
    """

    size: np.ndarray  # (m, 3)
    eps: np.ndarray  # (m, 2)
    translation: np.ndarray  # (m, 3)
    R: np.ndarray  # (m, 3, 3)
    instance: np.ndarray  # (m,) int
    part: np.ndarray  # (m,) int
    names: list

    def __len__(self):
        return len(self.names)


def scene_arrays(models) -> SceneArrays:
    """Flatten ``{"human": PosedModel, "object": PosedModel}`` (either may be
    missing or None) or a list of ``(instance_id, [Superquadric, ...])``."""
    items = []
    if isinstance(models, dict):
        for key in ("human", "object"):
            m = models.get(key)
            if m is None:
                continue
            prims = list(m.primitives.values()) if hasattr(m, "primitives") else list(m)
            names = list(m.primitives) if hasattr(m, "primitives") else [f"{key}{i}" for i in range(len(prims))]
            items.append((INSTANCE_IDS[key], prims, names))
    else:
        for inst, prims in models:
            items.append((int(inst), list(prims), [f"{inst}:{i}" for i in range(len(prims))]))
    size, eps, t, R, inst, part, names = [], [], [], [], [], [], []
    for iid, prims, nm in items:
        for k, (p, n) in enumerate(zip(prims, nm)):
            size.append(p.size)
            eps.append(p.eps)
            t.append(p.translation)
            R.append(p.matrix)
            inst.append(iid)
            part.append(k)
            names.append(n)
    if not size:
        raise ValueError("models must hold at least one primitive")
    return SceneArrays(np.array(size, float), np.array(eps, float), np.array(t, float),
                       np.array(R, float), np.array(inst, int), np.array(part, int), names)
