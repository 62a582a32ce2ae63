"""The hand-crafted feature regressor: sqfit's learned-free stand-in for an
image encoder.  Features of the object's mask, its image and the person's
keypoints (:mod:`~sqfit.regressor.features`) feed linear models
(:mod:`~sqfit.regressor.model`) of the object's view yaw (a distribution
that keeps the front/back flip apart), elevation, size, depth relative to
the person and part states.  It starts the fit's rotation search, it is the
feed-forward baseline (variant ``regressor_only``) and it gives the
posterior candidate modes."""

from .model import ModelError, Regressor
from .prediction import SHIPPED_MODEL, Regression, load_model, predict, regress

__all__ = ["ModelError", "Regressor", "Regression", "SHIPPED_MODEL", "load_model", "predict", "regress"]
