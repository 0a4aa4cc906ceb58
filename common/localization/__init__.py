"""Bearing-only source localization: every estimator of the thesis and the ML solution that reaches the bound.

Pure numpy/scipy, no I/O. Start with :func:`localize` (one source) and :func:`locate_sources` (several).
"""

from .api import METHODS, Method, localize
from .estimate import Estimate

__all__ = ["METHODS", "Estimate", "Method", "localize"]
