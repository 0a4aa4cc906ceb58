"""Bearing-only source localization: every estimator of the thesis and the ML solution that reaches the bound.

Pure numpy/scipy, no I/O. Start with :func:`localize` (one source), :func:`locate_sources` (several, from
unlabelled bearings) and :func:`localize_batch` (many independent problems at once).
"""

from .ambiguity import mirror_azimuth
from .api import METHODS, Method, localize
from .batch import BatchEstimates, localize_batch
from .estimate import Estimate
from .multi import Sources, locate_sources

__all__ = [
    "METHODS",
    "BatchEstimates",
    "Estimate",
    "Method",
    "Sources",
    "localize",
    "localize_batch",
    "locate_sources",
    "mirror_azimuth",
]
