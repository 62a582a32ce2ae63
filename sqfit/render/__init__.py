"""Renderers: an exact ray caster (for data and pictures) and a fast
convex-hull silhouette renderer (for search inside optimisation)."""

from .scene import INSTANCE_IDS, SceneArrays, scene_arrays
from .exact import Render, render
from .fast import render_labels, render_masks

__all__ = ["INSTANCE_IDS", "SceneArrays", "scene_arrays", "Render", "render", "render_labels",
           "render_masks"]
