"""The public multi-source entry point :func:`locate_sources`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .associate import associate
from .detections import table
from .estimate import Estimate
from .exhaustive import algorithm1
from .model import FloatArray


@dataclass(frozen=True)
class Sources:
    """Several sources located from unlabelled detections.

    Attributes
    ----------
    estimates : tuple of Estimate
        One per source found, best supported (greedy) or most likely (exhaustive) first.
    assignment : ndarray of int, shape (S, N)
        ``assignment[s, i]`` is the index into ``azimuth_rad[i]`` of the detection used for source s,
        or -1 if sensor i did not contribute to it.
    """

    estimates: tuple[Estimate, ...]
    assignment: NDArray[np.intp]

    def __post_init__(self) -> None:
        a = np.array(self.assignment, dtype=np.intp, copy=True)
        a.flags.writeable = False
        object.__setattr__(self, "assignment", a)

    def __len__(self) -> int:
        return len(self.estimates)


def locate_sources(
    positions_m: ArrayLike,
    azimuth_rad: Sequence[ArrayLike],
    sigma_rad: ArrayLike,
    *,
    elevation_rad: Sequence[ArrayLike] | None = None,
    elevation_sigma_rad: ArrayLike | None = None,
    position_sigma_m: ArrayLike | None = None,
    method: Literal["greedy", "exhaustive"] = "greedy",
    n_sources: int | None = None,
    min_sensors: int = 3,
    gate_sigma: float = 3.0,
    false_alarm: float | None = 1e-3,
    max_range_m: float = 1000.0,
    priors_m: ArrayLike | None = None,
    exclusive_groups: Sequence[ArrayLike] | None = None,
    max_anchor_sensors: int | None = None,
) -> Sources:
    """Locate several sources from unlabelled world-frame bearings (section 4.4).

    Parameters
    ----------
    positions_m : array_like, shape (N, 2) or (N, 3)
        World-frame sensor positions, metres.
    azimuth_rad : sequence of N array_like, each shape (M_i,)
        Detections of each sensor, world-frame azimuths in radians, in no particular order; M_i may be 0.
    sigma_rad : float or array_like, shape (N,)
        Angular standard deviation per sensor.
    elevation_rad : sequence of N array_like, optional
        Elevations matching ``azimuth_rad`` (3-D only).
    elevation_sigma_rad, position_sigma_m
        As in :func:`common.localization.localize`.
    method : {"greedy", "exhaustive"}
        "greedy" (default): polynomial consensus association, tolerant of missed and spurious detections
        and of an unknown number of sources (see :mod:`.associate`). "exhaustive": Algorithm 1 of the thesis
        over all N_R^N_S combinations; needs the same number of detections from every sensor.
    n_sources : int, optional
        Stop after this many sources (greedy); None finds as many as the data support.
    min_sensors : int
        Sensors that must agree for a source to be reported (greedy; 3 avoids two-ray ghosts, Figure 4.7).
    gate_sigma : float
        Inlier gate on the normalised residual (greedy).
    false_alarm : float or None
        With ``n_sources`` unknown (greedy), stop when the best remaining candidate's support would arise from
        clutter with at least this probability; None reports every candidate with ``min_sensors``.
    max_range_m : float
        As in :func:`common.localization.localize`.
    priors_m : array_like, shape (P, d), optional
        Extra candidate points (greedy), e.g. a tracker's predicted positions: a source near one is found
        even if no pair of rays makes a candidate near it. Rows that are not finite are ignored.
    exclusive_groups : sequence of N array_like, each shape (M_i,), optional
        Integer labels of each sensor's detections (greedy): detections of one sensor with equal labels are
        alternative hypotheses of one detection (a ``front_back`` bearing and its :func:`mirror_azimuth`),
        so at most one of them is used, by one source. None: every detection is independent.
    max_anchor_sensors : int, optional
        Pair the rays of at most this many sensors (greedy, evenly spread) to make candidates, so the cost
        of the search stays bounded for hundreds of sensors; every sensor still gates, votes and is fitted.

    Returns
    -------
    Sources

    Raises
    ------
    ValueError
        On malformed inputs, unknown ``method``, greedy-only options with "exhaustive", or an exhaustive
        search that is too large.
    """
    if method not in ("greedy", "exhaustive"):
        raise ValueError(f"method must be 'greedy' or 'exhaustive', got {method!r}")
    if min_sensors < 2 or gate_sigma <= 0:
        raise ValueError(f"min_sensors must be >= 2 and gate_sigma > 0, got {min_sensors} and {gate_sigma}")
    if max_anchor_sensors is not None and max_anchor_sensors < 1:
        raise ValueError(f"max_anchor_sensors must be >= 1, got {max_anchor_sensors}")
    greedy_only = (priors_m, exclusive_groups, max_anchor_sensors)
    if method == "exhaustive" and any(x is not None for x in greedy_only):
        raise ValueError("priors_m, exclusive_groups and max_anchor_sensors need method='greedy'")
    tab = table(positions_m, azimuth_rad, sigma_rad, elevation_rad=elevation_rad,
                elevation_sigma_rad=elevation_sigma_rad, position_sigma_m=position_sigma_m,
                exclusive_groups=exclusive_groups)
    if method == "exhaustive":
        estimates, assignment = algorithm1(tab, max_range_m=max_range_m)
    else:
        estimates, assignment = associate(tab, n_sources=n_sources, min_sensors=min_sensors, gate_sigma=gate_sigma,
                                          max_range_m=max_range_m, false_alarm=false_alarm,
                                          priors_m=_priors(priors_m, tab.dims), anchors=max_anchor_sensors)
    return Sources(tuple(estimates), assignment)


def _priors(priors_m: ArrayLike | None, dims: int) -> FloatArray | None:
    """Prior points as (P, d), finite rows only; ValueError on another width."""
    if priors_m is None:
        return None
    p = np.asarray(priors_m, dtype=np.float64)
    if p.size == 0:
        return np.zeros((0, dims))
    if p.ndim != 2 or p.shape[1] != dims:
        raise ValueError(f"priors_m must have shape (P, {dims}), got shape {p.shape}")
    return p[np.all(np.isfinite(p), axis=1)]
