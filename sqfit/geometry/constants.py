"""Bounds, tolerances and defaults, stated once for the whole package."""

from __future__ import annotations

import math

#: Shape exponents are kept in this closed interval (below 0.1 the powers
#: overflow, above 1.9 the shape is no longer convex enough for the fast
#: renderer's convex-hull silhouettes).
EPS_MIN = 0.1
EPS_MAX = 1.9

#: The paper's normalisation: the human is 1.75 m tall.
HUMAN_HEIGHT = 1.75

#: Default camera: when the caller has no intrinsics the focal length gives
#: this horizontal-or-vertical field of view (whichever side is longer).
DEFAULT_FOV_DEGREES = 50.0

#: Relative tolerance used when checking unit quaternions and rotation matrices.
ROTATION_ATOL = 1e-6

#: Surface samples per primitive for the fast silhouette renderer.
FAST_RENDER_SAMPLES = (12, 24)  # (eta rings, omega steps)


def default_focal(width: int, height: int) -> float:
    """Focal length in pixels of the default camera for an image of this size."""
    return 0.5 * max(width, height) / math.tan(math.radians(DEFAULT_FOV_DEGREES) / 2.0)
