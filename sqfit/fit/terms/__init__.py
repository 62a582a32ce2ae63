"""The fit's terms: registered by name, one signature for all.

A term is a function ``term(ctx, inputs) -> list of residuals``:

- ``ctx`` (:class:`~sqfit.fit.context.TermContext`) holds the posed models
  of one hypothesis, numbers or CasADi expressions, and the fit's settings;
- ``inputs`` holds the image's observations: CasADi parameters while a
  least-squares problem is built (:class:`~sqfit.fit.problem.Inputs`),
  numbers when the search, the posterior or a test evaluates the term
  (:class:`~sqfit.fit.problem.NumericInputs`).

The optimisers minimise ``sum_k w_k sum_i r_ki^2``, the weights ``w_k``
from :class:`~sqfit.fit.options.Weights` as the stage table
(:mod:`sqfit.fit.recipes`) names them.  The same function serves the NLopt
search, the CasADi stages and the posterior; terms marked ``numeric`` need
the fast renderer and serve the search only.

The pure formulas (posed geometry in, residuals out) are in
:mod:`~sqfit.fit.terms.formulas`; the registered terms read their arguments
from ``ctx`` and ``inputs``: image terms in :mod:`~sqfit.fit.terms.image`,
interaction terms in :mod:`~sqfit.fit.terms.interaction`, priors in
:mod:`~sqfit.fit.terms.priors`.
"""

from .formulas import (COARSE_ETA, COARSE_OMEGA, SAMPLE_ETA, SAMPLE_OMEGA, below_floor_residuals, contact_distance,
                       contact_distances, contact_residuals, coverage_residuals, floor_residuals, hoi_residuals,
                       human_keypoints_3d, interpenetration_residuals, keypoint_residuals, level_residuals,
                       object_part_centres, outside_residual, penetration_depth, pose_prior_residuals,
                       primitive_samples, reach_residuals, sample_projections, scale_prior_residuals,
                       shared_up_residuals, silhouette_residuals, soft_coverage, soft_min_distance,
                       soft_min_distances, surface_weights, up_residuals)
from .registry import TERMS, Term, register, sum_of_squares
from . import image, interaction, priors  # noqa: F401  (they register their terms)

__all__ = ["TERMS", "Term", "register", "sum_of_squares", "COARSE_ETA", "COARSE_OMEGA", "SAMPLE_ETA", "SAMPLE_OMEGA",
           "below_floor_residuals", "contact_distance", "contact_distances", "contact_residuals",
           "coverage_residuals", "floor_residuals", "hoi_residuals", "human_keypoints_3d",
           "interpenetration_residuals", "keypoint_residuals", "level_residuals", "object_part_centres",
           "outside_residual", "penetration_depth", "pose_prior_residuals", "primitive_samples", "reach_residuals",
           "sample_projections", "scale_prior_residuals", "shared_up_residuals", "silhouette_residuals",
           "soft_coverage", "soft_min_distance", "soft_min_distances", "surface_weights", "up_residuals"]
