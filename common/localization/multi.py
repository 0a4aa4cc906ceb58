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

    Returns
    -------
    Sources

    Raises
    ------
    ValueError
        On malformed inputs, unknown ``method``, or an exhaustive search that is too large.
    """
    if method not in ("greedy", "exhaustive"):
        raise ValueError(f"method must be 'greedy' or 'exhaustive', got {method!r}")
    if min_sensors < 2 or gate_sigma <= 0:
        raise ValueError(f"min_sensors must be >= 2 and gate_sigma > 0, got {min_sensors} and {gate_sigma}")
    tab = table(positions_m, azimuth_rad, sigma_rad, elevation_rad=elevation_rad,
                elevation_sigma_rad=elevation_sigma_rad, position_sigma_m=position_sigma_m)
    if method == "exhaustive":
        estimates, assignment = algorithm1(tab, max_range_m=max_range_m)
    else:
        estimates, assignment = associate(tab, n_sources=n_sources, min_sensors=min_sensors,
                                          gate_sigma=gate_sigma, max_range_m=max_range_m, false_alarm=false_alarm)
    return Sources(tuple(estimates), assignment)
