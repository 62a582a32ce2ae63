"""Fitting: the templates to image evidence, stage by stage as the table in
:mod:`sqfit.fit.recipes` says."""

from .api import Observations, check_inputs, fit
from .options import FitOptions, Weights
from .recipes import STAGES, VARIANTS
from .result import FitResult

__all__ = ["fit", "FitOptions", "Weights", "FitResult", "STAGES", "VARIANTS", "Observations", "check_inputs"]
