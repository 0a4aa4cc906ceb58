"""Several sources in one group: the fusion's bearings handed to ``common.localization.locate_sources``.

The library's greedy consensus does the association (thesis section 4.4): the tracker's predictions are
extra candidate points, the two hypotheses of a ``front_back`` detection are one exclusive group (at most one
is used), and only ``anchors`` sensors' rays are paired into candidates, so hundreds of sensors stay cheap.
Each source is then localized with the configured method on the bearings associated with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np
from numpy.typing import NDArray

from doanet.common.localization import Estimate, Method, localize, locate_sources
from doanet.services.fusion.observations import Bearings, FloatArray


@dataclass(frozen=True)
class AssociationSettings:
    """How sources are found in one group; ``options`` go to ``localize`` (range_m, precision_m, ...).

    ``false_alarm``: see ``locate_sources`` (None: every candidate with ``min_sensors`` is a source).
    """

    dims: int = 2
    method: Method = "ml"
    min_sensors: int = 2
    gate_sigma: float = 3.0
    max_sources: int = 8
    anchors: int = 8
    false_alarm: float | None = None
    options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Located:
    """One source: its estimate and the (observation, hypothesis) pairs it was computed from."""

    estimate: Estimate
    members: tuple[tuple[int, int], ...]


def associate(bearings: Bearings, settings: AssociationSettings,
              priors: list[FloatArray] | None = None) -> list[Located]:
    """Find up to ``max_sources`` sources in one group (deterministic: no randomness, stable orders).

    ``priors`` are predicted track states (position first). ``Located.members`` are (observation index,
    hypothesis index within that observation) pairs, one per observation at most.
    """
    obs, d = bearings.observations, settings.dims
    if len(np.unique(bearings.obs)) < settings.min_sensors:
        return []
    starts = bearings.starts().tolist()

    def per_sensor(values: NDArray[Any]) -> list[NDArray[Any]]:
        return [values[a:b] for a, b in pairwise(starts)]

    twins = np.any((np.diff(bearings.obs) == 0) & (np.diff(bearings.det) == 0))  # a mirror follows its original
    el = bearings.elevation_rad
    result = locate_sources(
        np.array([o.position_m[:d] for o in obs]), per_sensor(bearings.azimuth_rad),
        [o.sigma_rad for o in obs], elevation_rad=None if el is None else per_sensor(el),
        position_sigma_m=[o.position_sigma_m for o in obs], min_sensors=settings.min_sensors,
        gate_sigma=settings.gate_sigma, false_alarm=settings.false_alarm, max_anchor_sensors=settings.anchors,
        priors_m=np.array([p[:d] for p in priors or []], dtype=float).reshape(-1, d),
        exclusive_groups=per_sensor(bearings.det) if twins else None)
    found = []
    for estimate, picks in zip(result.estimates, result.assignment, strict=True):
        members = tuple((o, int(k)) for o, k in enumerate(picks) if k >= 0)
        if settings.method != "ml":
            estimate = _relocalize(bearings, settings, [starts[o] + k for o, k in members])
        if estimate.ok:
            found.append(Located(estimate, members))
    return found[: settings.max_sources]


def _relocalize(bearings: Bearings, settings: AssociationSettings, rows: list[int]) -> Estimate:
    """The configured method's estimate from the hypotheses ``rows`` (indices into ``bearings``)."""
    obs = [bearings.observations[o] for o in bearings.obs[rows]]
    el = bearings.elevation_rad
    return localize(np.array([o.position_m[: settings.dims] for o in obs]), bearings.azimuth_rad[rows],
                    np.array([o.sigma_rad for o in obs]), elevation_rad=None if el is None else el[rows],
                    method=settings.method, position_sigma_m=np.array([o.position_sigma_m for o in obs]),
                    **settings.options)
