"""Scoring fits: the paper's metrics (:mod:`~sqfit.evaluation.metrics`) and
the tables and plots of ``sqfit eval`` (:mod:`~sqfit.evaluation.report`)."""
