"""The named failures of a fit: what becomes ``success=False`` with a
reason instead of an exception."""

from __future__ import annotations


class Diverged(RuntimeError):
    """A stage's solution left the plausible depth range (a failed fit)."""


def check_depth(P, what, options):
    """Raise :class:`Diverged` when ``P``'s root depth is outside ``options.depth_range``."""
    lo, hi = options.depth_range
    z = P["tz"].value
    if not lo <= z <= hi:
        raise Diverged(f"{what} depth diverged to {z:.1f} m (plausible: {lo}-{hi} m)")
