"""Placing templates in a y-up world and expressing them in the camera frame."""

from __future__ import annotations

import numpy as np

from .rotations import axis_angle_from_matrix


def set_root_pose(params, R_cam, t_cam, template=None):
    """Set ``rot_*`` and ``t*`` of ``params`` so the template's root frame
    (objects: the root part's centre; humans: the pelvis joint) sits at
    ``(R_cam, t_cam)`` in the camera frame.  Returns ``params``."""
    v = axis_angle_from_matrix(np.asarray(R_cam, float))
    for ax, a in zip("xyz", v):
        params.set(f"rot_{ax}", float(a))
    for ax, a in zip("xyz", np.asarray(t_cam, float)):
        params.set(f"t{ax}", float(a))
    return params


def world_to_camera_pose(R_world, t_world, R_wc, t_wc):
    """Compose a pose in the world with the world-to-camera transform."""
    R_world, R_wc = np.asarray(R_world, float), np.asarray(R_wc, float)
    return R_wc @ R_world, R_wc @ np.asarray(t_world, float) + np.asarray(t_wc, float)


def yaw(angle):
    """Rotation about the world's +y (up) axis by ``angle`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
