"""The pose posterior of a fit: :func:`sample` draws it with emcee and
returns a :class:`Posterior` (docs/posterior.md)."""

from .posterior import Posterior
from .sampling import sample
from .settings import SamplerSettings

__all__ = ["Posterior", "SamplerSettings", "sample"]
