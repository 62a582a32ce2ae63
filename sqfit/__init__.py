"""sqfit: people and articulated objects as trees of superquadrics, fitted to
one RGB image by classical optimisation."""

__version__ = "0.1.0"

from .geometry.camera import Camera
from .geometry.primitive import Superquadric
from .templates.articulated import Parameter, Parameters
from .templates.template import Template, categories, load_template
from . import datasets
from .evaluation import metrics
from .fit import FitOptions, FitResult, fit
from .posterior import Posterior, SamplerSettings, sample
from .regressor import regress

__all__ = ["Camera", "Superquadric", "Parameter", "Parameters", "Template", "categories",
           "load_template", "datasets", "metrics", "fit", "FitOptions", "FitResult", "sample", "Posterior",
           "SamplerSettings", "regress", "__version__"]
