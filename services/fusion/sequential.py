"""Sensor-by-sensor JPDA update: each sensor's bearings are weighed against the tracks the sensors before
it already updated.

Weighed against the predicted tracks alone (``weights.marginals`` on the whole group), a bearing a few
degrees from a track's own (another source's, or clutter) takes a good share of its probability wherever
the prediction is wide, and pulls the update towards it. Updated one sensor after the other, the track is
sharper when the next sensor's bearings are weighed, so those are told apart better (Stone Soup's JPDA
anchor works the same way). Within a sensor the marginals are the exact JPDA ones, front/back twins sharing
one detection's probability. Measured (issue 11, 3 sources at 5 deg, 60 s): tuning seeds 0-8 OSPA 0.317 ->
0.310 and fewer ID switches; the evaluation seeds 100-102 went the other way (0.295 -> 0.301). It does NOT
stop two tracks on sources less than about 1 m apart from being pulled together (JPDA coalescence); JPDA*
(the most likely of each set of permuted events only) did, in a static scene, but lost tracks on the
moving sources (OSPA 0.29 -> 0.48 on tuning seeds 0-2), so it is not used; nor is a soft version (events
that reverse two tracks' predicted azimuth order at a sensor weighed 0 / 0.1 / 0.3: OSPA 0.51 / 0.41 / 0.37
against 0.29 on tuning seeds 0-2, 60 s): at sources that close, the order the tracks predict is wrong at
some sensors, and enforcing it pushes both tracks the wrong way.

With ``mixture`` (``TrackerSettings.mixture_update``, off by default) each sensor's update is the mixture
of every hypothesis' posterior (and the prior, for "none of
these is the track's"), reduced to one Gaussian (``_reduce``), as the standard PDA filter has it.
The probability-weighted mean bearing (``weights.combined``), one update with the bearings' spread added to
the noise, sharpened a track across two about equally likely bearings as if the sensor had told where it
is; two tracks on close sources, each sharpened on the midpoint of both sources' bearings, were pulled
together. Measured (3 sources at 5 deg, tuning seeds 0-2, 60 s): OSPA 0.291 -> 0.284, ID switches 2.0 ->
0.7; 30 s checks on the tuning seeds: 2 sources 0.168 -> 0.169, moving robot 0.185 -> 0.176, 3-D 0.187 ->
0.187, but 4 sources 0.228 -> 0.277 (ID switches 1.3 -> 3.3; seed 0 0.19 -> 0.41, seed 1 0.30 -> 0.24); CPU
+10-30 %. So it stays off. Seen on four sources, seed 0: after an encounter at 0.3 m two tracks drifted
0.6 -> 2 m off their sources over 2 s and were not pulled back (a fifth track was born). Likely why, not
verified: a track off its source finds its bearings at the gate's edge, their probabilities are small and
the prior keeps most of the mixture's weight, where the combined update moves a wide track the whole way.
Sensors with front/back twins keep the combined update: a mirror pair's posteriors lie on both sides of the
array and their mixture would be as wide as the room.

The default (``mixture_covariance``) takes the mean of the combined update and the covariance of the
mixture about that mean. Which half did what, measured on tuning seeds 0-2: the mixture's mean with the
combined covariance, 4 sources (30 s) 0.323 with 4.0 ID switches (the drift); the combined mean with the
mixture's covariance (about the mixture's own mean) 0.207 / 3.0, about the combined mean 0.208 / 1.7, and 3
sources (60 s) 0.282 / 1.3 against 0.291 / 2.0 for the combined update (JPDA on these seeds 0.286). Scan by
scan the mixture's mean was no nearer the sources than the combined one (4 sources, seed 0: a few mm worse
per update on average, most where one doubtful bearing was all the track had, as guessed above); what the
mixture adds is the width: between two likely bearings, or one doubtful one, the track stays as uncertain
as the hypotheses are far apart, and the next sensors and scans tell them apart instead of a sharpened
midpoint pulling two tracks together. CPU: every hypothesis' update is run besides the combined one, all of
a sensor's in one stacked call (``iterated_updates``).

Where that sharpened midpoint does its harm, in an encounter, the mixture's mean is used after all
(``TrackerSettings.encounter_m``: a track within 1 m of another confirmed track, ``mixture`` per track):
there the bearings a track shares are another source's, and moving the whole way to their combined mean
pulls both tracks together, where the mixture moves each only by the probability that a bearing is its
own and keeps the rest of its motion. Measured (3 sources at 5 deg, 60 s, tuning seeds 0-8): OSPA 0.291 ->
0.290, ID switches 2.2 -> 2.0 (seeds 0-2: 0.2820 / 1.3 -> 0.2825 / 0; the mid-run swaps of seeds 0 and
1 are gone, a new one on seed 6); three sources the same for 0.8-1.2 m, but at 0.8 m four sources' seed 0
drifted after a three-source encounter (60 s, 0.199 -> 0.273). Everywhere (the mixture's mean on every track,
or on every sensor whose bearings two tracks share) it drifted: a track pulled off its source at an
encounter's end finds its bearings doubtful, the prior keeps their weight, and the track runs on.

The cost grows as sensors x tracks filter updates, so a large group (hundreds of sensors) is left to the
joint update (``Tracker._update``); see ``TrackerSettings.sequential_max_sensors``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import Protocol

import numpy as np

from doanet.services.fusion.bearing_filter import iterated_updates
from doanet.services.fusion.bearing_model import predict_bearings, residual
from doanet.services.fusion.births import subset
from doanet.services.fusion.claims import ClaimModel, measured_angles, pair_costs, sensor_arrays
from doanet.services.fusion.observations import Bearings, FloatArray, IntArray
from doanet.services.fusion.weights import combined_at_sensor, marginals


class State(Protocol):
    """What the update needs of a track: its state ``x`` (2d,) and covariance ``p`` (2d, 2d), read and set."""

    x: FloatArray
    p: FloatArray
    residual_rms_rad: float
    height_m: float


def update_sequentially(tracks: Sequence[State], update: Sequence[bool], bearings: Bearings, model: ClaimModel,
                        iterations: int, mixture: bool | Sequence[bool] = False,
                        mixture_covariance: bool = False) -> None:
    """Update ``tracks`` in place, sensor after sensor, from their JPDA-weighted bearings.

    Every track competes for each sensor's detections; only those with ``update[k]`` are updated (the
    others keep their prediction: too few bearings this scan). Each updated track's ``residual_rms_rad``
    (its combined bearings at its final state) and ``height_m`` (mean height of those sensors) are set.
    ``mixture`` (one flag, or one per track): the PDA mixture's mean and covariance; else
    ``mixture_covariance``: the combined update's mean with the mixture's covariance about it; neither: the
    combined update alone.
    """
    if not any(update) or not len(bearings):
        return
    d = model.dims
    mixed = [mixture] * len(tracks) if isinstance(mixture, bool) else list(mixture)
    sensors, sigma, pos_sigma = sensor_arrays(bearings)
    measured = measured_angles(bearings, d)
    used: list[list[tuple[int, FloatArray]]] = [[] for _ in tracks]
    for o in np.unique(bearings.obs):
        rows = np.flatnonzero(bearings.obs == o)
        one = subset(bearings, rows)
        positions = np.array([tr.x[:d] for tr in tracks]).reshape(-1, d)
        covs = np.array([tr.p[:d, :d] for tr in tracks]).reshape(-1, d, d)
        cost, d2 = pair_costs(one, positions, covs, model)
        beta = marginals(one, cost, d2 <= model.gate)
        if beta is None:  # too many joint events at this sensor: its bearings are not used
            continue
        # Front/back pairs keep the combined update: mirror posteriors would not mix.
        no_twins = len(np.unique(one.det)) == len(rows)
        ks = [k for k in range(len(tracks)) if update[k] and beta[k].sum() > 1e-4]
        if not ks:
            continue
        predicted = predict_bearings(positions[ks], sensors[o:o + 1])[0][:, 0]
        z, w, spread = combined_at_sensor(beta[ks], measured[rows], predicted)
        plans = [_Plan(k, (mixed[k] or mixture_covariance) and no_twins, mixed[k], beta[k]) for k in ks]
        xs, ps = _updates(tracks, plans, z, w, spread, measured[rows], sensors[o], float(sigma[o]),
                          float(pos_sigma[o]), iterations)
        for i, plan in enumerate(plans):
            tracks[plan.k].x, tracks[plan.k].p = _reduce(tracks[plan.k], plan, xs[i], ps[i])
            used[plan.k].append((int(o), z[i]))
    for tr, pairs in zip(tracks, used, strict=True):
        if pairs:
            obs = np.array([o for o, _ in pairs], dtype=np.intp)
            z_final, _, _ = predict_bearings(tr.x[None, :d], sensors[obs])
            res = residual(np.array([z for _, z in pairs]), z_final[0])
            tr.residual_rms_rad = float(np.sqrt(np.mean(res**2)))
            tr.height_m = float(np.mean(sensors[obs, 2]))


@dataclass(frozen=True)
class _Plan:
    """One track's update at a sensor: the combined update alone (not ``mix``), the mixture's covariance
    about its mean (``mix``), or the mixture's mean and covariance (``mix`` and ``mean``)."""

    k: int
    mix: bool
    mean: bool
    beta: FloatArray  # (H,) the track's marginals at the sensor

    @property
    def live(self) -> IntArray:
        """The hypotheses the mixture keeps."""
        return np.flatnonzero(self.beta > 1e-4) if self.mix else np.zeros(0, dtype=np.intp)

    @property
    def combined(self) -> bool:
        """Whether the combined bearing's update is needed (its mean is kept, or it is the update)."""
        return not (self.mix and self.mean)


def _updates(tracks: Sequence[State], plans: list[_Plan], z: FloatArray, w: FloatArray, spread: FloatArray,
             measured_rad: FloatArray, sensor_m: FloatArray, sigma_rad: float, position_sigma_m: float,
             iterations: int) -> tuple[list[FloatArray], list[FloatArray]]:
    """Every update the plans need at one sensor in one stacked ``iterated_updates`` call; per plan, its
    posteriors (n, 2d) and (n, 2d, 2d): the combined bearing's first (if needed), then each live hypothesis'.

    z, spread : (T, m), w : (T,): each planned track's combined bearing (``combined_at_sensor``)."""
    m = measured_rad.shape[1]
    owner, zs, weight, extra = [], [], [], []
    for i, plan in enumerate(plans):
        live = plan.live
        n = int(plan.combined) + len(live)
        owner.append(np.full(n, i))
        if plan.combined:
            zs.append(z[i:i + 1])
            weight.append(w[i:i + 1])
            extra.append(spread[i:i + 1])
        zs.append(measured_rad[live])
        weight.append(np.ones(len(live)))
        extra.append(np.zeros((len(live), m)))
    who = np.concatenate(owner)
    x0 = np.array([tracks[plan.k].x for plan in plans])[who]
    p0 = np.array([tracks[plan.k].p for plan in plans])[who]
    xs, ps = iterated_updates(x0, p0, np.concatenate(zs), sensor_m, sigma_rad, position_sigma_m, iterations,
                              np.concatenate(weight), np.concatenate(extra))
    ends = list(pairwise(np.cumsum([0] + [len(o) for o in owner]).tolist()))
    return [xs[a:b] for a, b in ends], [ps[a:b] for a, b in ends]


def _reduce(track: State, plan: _Plan, xs: FloatArray, ps: FloatArray) -> tuple[FloatArray, FloatArray]:
    """A track's posterior at a sensor from its planned updates ``xs`` (n, 2d), ``ps`` (``_updates``).

    With ``plan.mix``, the PDA update: each hypothesis' posterior, and the prior for "none is the track's",
    mixed by their probabilities (the prior takes ``1 - sum``) and reduced to one Gaussian, the mixture's
    mean and covariance (the members' covariances plus the spread of their means); the combined update's
    mean instead of the mixture's unless ``plan.mean`` (the spread is then taken about it).
    """
    if not plan.mix:
        return xs[0], ps[0]
    b = plan.beta[plan.live]
    w = np.concatenate(([max(0.0, 1.0 - b.sum())], b))
    mean = None
    if plan.combined:
        mean, xs, ps = xs[0], xs[1:], ps[1:]
    xa, pa = np.concatenate((track.x[None], xs)), np.concatenate((track.p[None], ps))
    w = w / w.sum()
    if mean is None:
        mean = w @ xa
    dev = xa - mean
    cov = np.einsum("k,kij->ij", w, pa) + np.einsum("k,ki,kj->ij", w, dev, dev)
    return mean, 0.5 * (cov + cov.T)
