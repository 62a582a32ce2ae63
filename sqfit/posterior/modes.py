"""The posterior's candidate modes: the fit's optimum and the fit turned
about the object's up axis (the front/back flip among them), each brought to
its local optimum by the search's own optimiser, the duplicates merged."""

from __future__ import annotations

import math

import numpy as np

from ..geometry.placement import yaw as yaw_matrix
from ..geometry.rotations import axis_angle_from_matrix, matrix_from_axis_angle, rotation_angle_between


def turned(z, angle):
    """The search vector ``z`` turned by ``angle`` radians about the object's
    own up axis (its root position kept)."""
    z = np.array(z, float)
    R = matrix_from_axis_angle(z[:3]) @ yaw_matrix(angle)
    z[:3] = axis_angle_from_matrix(R)
    return z


def front(z):
    """The object's front (its template +z axis) in the camera frame."""
    return matrix_from_axis_angle(np.asarray(z, float)[:3])[:, 2]


def same_mode(za, zb, settings) -> bool:
    """True when two search vectors are one mode: rotations within
    ``mode_distinct_deg`` and depths within ``mode_distinct_depth`` of each other."""
    Ra, Rb = matrix_from_axis_angle(za[:3]), matrix_from_axis_angle(zb[:3])
    close_rot = math.degrees(rotation_angle_between(Ra, Rb)) < settings.mode_distinct_deg
    return close_rot and abs(za[5] - zb[5]) < settings.mode_distinct_depth * max(abs(za[5]), abs(zb[5]))


def find_modes(target, z_fit, settings, extra=()):
    """Distinct local optima near the fit.

    Each start (the fit turned by each of ``mode_yaws_deg``, then the
    vectors ``extra``) is refined over every sampled object parameter with
    the search's BOBYQA for ``mode_evals`` evaluations.  Returns ``[(log p,
    z), ...]`` best first, without duplicates (:func:`same_mode`) and
    without optima more than ``mode_window`` below the best.
    """
    search = target.search
    free = target.index
    steps = search.space.steps(search.options.search_steps)
    found = []
    starts = [turned(z_fit, math.radians(a)) for a in settings.mode_yaws_deg] + [np.asarray(e, float) for e in extra]
    for z0 in starts:
        z, _ = search.optimise(np.clip(z0, search.space.lo, search.space.hi), free, settings.mode_evals, steps)
        found.append((target(target.join(z)), z))
    found.sort(key=lambda a: -a[0])
    modes = []
    for lp, z in found:
        if not np.isfinite(lp) or lp < found[0][0] - settings.mode_window:
            continue
        if not any(same_mode(z, m, settings) for _, m in modes):
            modes.append((lp, z))
    return modes
