"""Fitting: the templates to image evidence by nonlinear least squares."""

from .api import Observations, check_inputs, fit
from .options import VARIANTS, FitOptions, Weights
from .result import FitResult

__all__ = ["fit", "FitOptions", "Weights", "FitResult", "VARIANTS", "Observations", "check_inputs"]
