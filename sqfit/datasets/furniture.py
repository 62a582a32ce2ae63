"""Furniture for synthetic scenes: tables, chairs, stools and counters as
boxes (superquadrics with square exponents), in the y-up world frame with
the floor at y = 0.

Furniture is drawn in the image and hides what is behind it, but it is
neither the person nor the object: no mask, part label or keypoint is
given for it.  Each function returns a list of
:class:`~sqfit.geometry.primitive.Superquadric` (half sizes in metres).
"""

from __future__ import annotations

import numpy as np

from ..geometry.placement import yaw as yaw_matrix
from ..geometry.primitive import Superquadric

#: Shape exponents of a furniture box: nearly square edges.
BOX_EPS = (0.15, 0.15)


def box(half_size, centre, yaw=0.0):
    """One box of half sizes ``half_size`` (x, y, z) at ``centre``, turned
    ``yaw`` radians about the up axis."""
    return Superquadric.from_matrix(np.asarray(half_size, float), BOX_EPS, np.asarray(centre, float), yaw_matrix(yaw))


def _offset(yaw, local):
    return yaw_matrix(yaw) @ np.asarray(local, float)


def table(centre_xz, yaw, top_height, half_width, half_depth):
    """A table: a top ``top_height`` above the floor and four legs."""
    c = np.array([centre_xz[0], 0.0, centre_xz[1]])
    parts = [box((half_width, 0.025, half_depth), c + [0.0, top_height - 0.025, 0.0], yaw)]
    for sx in (-1, 1):
        for sz in (-1, 1):
            leg = _offset(yaw, (sx * (half_width - 0.04), 0.0, sz * (half_depth - 0.04)))
            parts.append(box((0.025, 0.5 * (top_height - 0.04), 0.025), c + leg + [0.0, 0.5 * (top_height - 0.04), 0.0],
                             yaw))
    return parts


def chair(centre_xz, yaw, seat_height=0.45, back=True):
    """A chair facing ``yaw`` (its front the template's +z turned by it): a
    seat ``seat_height`` above the floor, four legs and, with ``back``, a
    backrest behind the sitter."""
    c = np.array([centre_xz[0], 0.0, centre_xz[1]])
    half = 0.21
    parts = [box((half, 0.025, half), c + [0.0, seat_height - 0.025, 0.0], yaw)]
    for sx in (-1, 1):
        for sz in (-1, 1):
            leg = _offset(yaw, (sx * (half - 0.03), 0.0, sz * (half - 0.03)))
            parts.append(box((0.018, 0.5 * (seat_height - 0.05), 0.018),
                             c + leg + [0.0, 0.5 * (seat_height - 0.05), 0.0], yaw))
    if back:
        parts.append(box((half, 0.22, 0.02), c + _offset(yaw, (0.0, 0.0, -half + 0.02)) + [0.0, seat_height + 0.22, 0.0],
                         yaw))
    return parts


def stool(centre_xz, seat_height=0.6):
    """A round-topped stool: a seat and one central post."""
    c = np.array([centre_xz[0], 0.0, centre_xz[1]])
    return [Superquadric((0.17, 0.025, 0.17), (0.15, 1.0), c + [0.0, seat_height - 0.025, 0.0]),
            box((0.03, 0.5 * (seat_height - 0.05), 0.03), c + [0.0, 0.5 * (seat_height - 0.05), 0.0])]


def counter(centre_xz, yaw, height, half_length, half_depth=0.3):
    """A kitchen counter or a low cabinet: one box on the floor."""
    return [box((half_length, 0.5 * height, half_depth), [centre_xz[0], 0.5 * height, centre_xz[1]], yaw)]


def moved(prims, R, t):
    """The primitives moved by ``x -> R x + t`` (world to camera frame)."""
    return [Superquadric.from_matrix(p.size, p.eps, R @ p.translation + t, R @ p.matrix) for p in prims]


def records(prims):
    """Primitive records (gt.json) of furniture primitives."""
    return [p.to_record(f"furniture{i}") for i, p in enumerate(prims)]
