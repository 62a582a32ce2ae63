"""The human's postures: authored means of the pose prior (template data).

Each posture sets the few joint angles that define it (a seated person's
hips and knees at a right angle, a kneeling one's knees); every other joint
is at the template's rest.  The angles come from normal adult ranges of
motion, not from any dataset, and not from ``sqfit synth``'s own poses
(``sqfit/templates/data/postures.json`` says so in its ``source``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources


@dataclass(frozen=True)
class Posture:
    """One posture: its ``name``, a ``description`` and the joint angles
    (radians) it sets, ``joints`` ``{parameter name: angle}``."""

    name: str
    description: str
    joints: dict

    def mean(self, names):
        """The prior's mean over the joint parameters ``names`` (radians; 0
        for a joint the posture does not set)."""
        return [self.joints.get(n, 0.0) for n in names]


@lru_cache(maxsize=1)
def load_postures() -> dict:
    """Every posture of the template data by name, in the data's order."""
    data = json.loads(resources.files("sqfit.templates").joinpath("data", "postures.json").read_text())
    return {p["name"]: Posture(p["name"], p["description"],
                               {k: math.radians(v) for k, v in p["joints_deg"].items()})
            for p in data["postures"]}


def posture(name) -> Posture:
    """The posture ``name`` (ValueError naming the known ones otherwise)."""
    known = load_postures()
    if name not in known:
        raise ValueError(f"unknown posture {name!r}; postures: {', '.join(known)}")
    return known[name]
