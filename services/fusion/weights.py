"""Joint association probabilities per sensor (JPDA), for tracks that contest the same bearings.

Where two tracks come close, a hard assignment gives one of them the other's bearing now and then, and its
velocity is spoilt by it: the ids swap after the encounter. Per sensor, every joint event (each track takes
one of its gated detections or none, a detection goes to one track at most) is weighed by the product of its
pairs' likelihood ratios ``exp(-c)`` (``claims``); the marginal ``beta[t, j]`` of each pair is what the
update uses. Events are enumerated exactly; a sensor with too many is left to the hard assignment.

A front/back or mirror detection is one event ("track t took detection j") whose ratio is the sum over its
two hypotheses, and its probability is shared between them by their ratios. Near a linear array's axis both
hypotheses fit; taking the better one alone let a track lean to the mirror side, scan after scan, until it
followed the mirror off the source (issue 11). Shared, they combine near the axis with their spread added
to the noise (``combined``), and the other sensors decide.
"""

from __future__ import annotations

import numpy as np

from doanet.services.fusion.bearing_filter import iterated_update
from doanet.services.fusion.bearing_model import bearing_noise, predict_bearings, residual
from doanet.services.fusion.observations import Bearings, FloatArray, IntArray

MAX_EVENTS = 4096


def marginals(bearings: Bearings, cost: FloatArray, gated: np.ndarray) -> FloatArray | None:
    """``beta`` (T, H): probability that track t's bearing at a sensor is hypothesis row h.

    cost, gated : (T, H) pair costs and whether each pair is inside the gate. A detection's probability
    is split between its hypotheses by their ratios. None where a sensor's events exceed ``MAX_EVENTS``
    (caller falls back).
    """
    beta = np.zeros_like(cost)
    if not cost.size:
        return beta
    ratio = np.where(gated, np.exp(-np.clip(cost, -50.0, 50.0)), 0.0)
    obs, det = bearings.obs, bearings.det
    # first row of each detection, then first detection of each sensor
    heads = np.flatnonzero(np.concatenate(([True], (np.diff(obs) != 0) | (np.diff(det) != 0))))
    lik = np.add.reduceat(ratio, heads, axis=1)  # (T, C) per detection: its hypotheses' ratios summed
    sensor_heads = np.flatnonzero(np.concatenate(([True], np.diff(obs[heads]) != 0)))
    options = np.add.reduceat((lik > 0).astype(float), sensor_heads, axis=1)  # (T, S) detections each could take
    if np.any(np.prod(options + 1, axis=0) > MAX_EVENTS):
        return None
    # One detection, or one track that wants any: the events are "nobody" and one pair each, in closed form.
    n_columns = np.diff(np.append(sensor_heads, len(heads)))
    simple = (n_columns == 1) | ((options > 0).sum(axis=0) <= 1)
    total = 1.0 + np.add.reduceat(lik.sum(axis=0), sensor_heads)  # (S,)
    sensors = obs[heads[sensor_heads]]
    in_simple = np.zeros(len(bearings.observations), dtype=bool)
    in_simple[sensors[simple]] = True
    total_of = np.zeros(len(bearings.observations))
    total_of[sensors] = total
    rows = np.flatnonzero(in_simple[obs])
    beta[:, rows] = ratio[:, rows] / total_of[obs[rows]]
    starts = bearings.starts()
    for o in sensors[~simple]:  # several tracks contest several detections: enumerate the joint events
        rows = np.arange(starts[o], starts[o + 1])
        _sensor(rows, det[rows], ratio, beta)
    return beta


def _sensor(rows: IntArray, dets: IntArray, ratio: FloatArray, beta: FloatArray) -> bool:
    columns = np.unique(dets)
    lik = np.zeros((ratio.shape[0], len(columns)))
    for j, c in enumerate(columns):
        lik[:, j] = ratio[:, rows[dets == c]].sum(axis=1)
    tracks = [t for t in range(lik.shape[0]) if np.any(lik[t] > 0)]
    if not tracks:
        return True
    options = [np.flatnonzero(lik[t] > 0) for t in tracks]
    if np.prod([len(o) + 1 for o in options], dtype=float) > MAX_EVENTS:
        return False
    # Plain floats and lists: the walk visits every event, and numpy's per-element indexing costs most of it.
    acc_rows = [[0.0] * len(columns) for _ in tracks]
    total = _enumerate([lik[t].tolist() for t in tracks], [o.tolist() for o in options], 0, 1.0, set(), [],
                       acc_rows)
    acc = np.array(acc_rows)
    for i, t in enumerate(tracks):
        for j, c in enumerate(columns):
            if acc[i, j] > 0:
                hyp = rows[dets == c]
                beta[t, hyp] = acc[i, j] / total * ratio[t, hyp] / lik[t, j]
    return True


def _enumerate(lik: list[list[float]], options: list[list[int]], i: int, weight: float, used: set[int],
               picks: list[int], acc: list[list[float]]) -> float:
    """Sum of the weights of every joint event from track ``i`` on; adds each event's weight to its pairs.

    lik[i][j]: track i's likelihood ratio for column j; options[i]: the columns it may take."""
    if i == len(lik):
        for k, j in enumerate(picks):
            if j >= 0:
                acc[k][j] += weight
        return weight
    total = _enumerate(lik, options, i + 1, weight, used, [*picks, -1], acc)
    for j in options[i]:
        if j not in used:
            used.add(j)
            total += _enumerate(lik, options, i + 1, weight * lik[i][j], used, [*picks, j], acc)
            used.discard(j)
    return total


def combined(beta_t: FloatArray, bearings: Bearings, measured_rad: FloatArray, predicted_rad: FloatArray,
             ) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
    """One track's bearings, one per sensor, combined by their probabilities (the PDA measurement).

    beta_t : (H,) the track's marginals; measured_rad : (H, m); predicted_rad : (N, m) the track's predicted
    bearings from every sensor. Returns the sensors used (K,), the combined bearings (K, m), their total
    probability (K,) and the spread of the combined bearings about their mean (K, m), rad^2.
    """
    m = measured_rad.shape[1]
    rows = np.flatnonzero(beta_t > 1e-4)
    obs, sensor = np.unique(bearings.obs[rows], return_inverse=True)
    b = beta_t[rows]
    nu = residual(measured_rad[rows], predicted_rad[bearings.obs[rows]])
    total = np.bincount(sensor, weights=b, minlength=len(obs))

    def per_sensor(values: FloatArray) -> FloatArray:
        """(K, m): the b-weighted mean over each sensor's rows of ``values`` (rows, m)."""
        sums = [np.bincount(sensor, weights=b * values[:, a], minlength=len(obs)) for a in range(m)]
        return np.stack(sums, axis=-1).reshape(-1, m) / total[:, None]

    mean = per_sensor(nu)
    spread = per_sensor((nu - mean[sensor]) ** 2)
    return (obs.astype(np.intp), (predicted_rad[obs] + mean).reshape(-1, m), np.minimum(1.0, total),
            spread.reshape(-1, m))


def combined_at_sensor(beta: FloatArray, measured_rad: FloatArray, predicted_rad: FloatArray,
                       ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``combined`` for T tracks at once, at one sensor: each track's bearings there combined by their
    probabilities (hypotheses of ``beta`` at most 1e-4 left out, as there).

    beta : (T, H) the tracks' marginals over the sensor's hypotheses; measured_rad : (H, m); predicted_rad
    (T, m): each track's predicted bearing from the sensor. Returns the combined bearings (T, m), their
    total probability (T,) and their spread about the mean (T, m), rad^2. A track needs a hypothesis above
    1e-4.
    """
    b = np.where(beta > 1e-4, beta, 0.0)
    nu = residual(np.broadcast_to(measured_rad, (*beta.shape, measured_rad.shape[1])), predicted_rad[:, None, :])
    total = b.sum(axis=1)
    mean = np.einsum("th,thm->tm", b, nu) / total[:, None]
    spread = np.einsum("th,thm->tm", b, (nu - mean[:, None, :]) ** 2) / total[:, None]
    return predicted_rad + mean, np.minimum(1.0, total), spread


def resplit_twins(beta_t: FloatArray, bearings: Bearings, measured_rad: FloatArray, predicted_rad: FloatArray,
                  x: FloatArray, p: FloatArray, sensors_m: FloatArray, sigma_rad: FloatArray,
                  position_sigma_m: FloatArray) -> FloatArray:
    """One track's marginals with each contested twin pair re-split by what the other sensors say.

    Per sensor the two hypotheses of a detection are weighed against the track's prediction alone, which
    near the array's axis cannot tell them apart. Here the track is first updated from every other sensor's
    bearings (the PDA measurement, ``combined``); the pair's share is then split by each hypothesis'
    likelihood under that posterior's predicted bearing. beta_t : (H,); measured_rad : (H, m); predicted_rad
    (N, m): the track's predicted bearing from each sensor; x (2d,), p : the predicted state; sensors_m (N, 3),
    sigma_rad, position_sigma_m (N,): the group's sensors.
    """
    out = beta_t.copy()
    live = beta_t > 1e-4
    d = x.shape[0] // 2
    rows = np.flatnonzero(live)
    twin = (np.diff(bearings.obs[rows]) == 0) & (np.diff(bearings.det[rows]) == 0)  # a mirror follows its original
    for first in rows[:-1][twin]:
        o, det = int(bearings.obs[first]), int(bearings.det[first])
        hyp = np.flatnonzero((bearings.obs == o) & (bearings.det == det) & live)
        others = np.where(bearings.obs == o, 0.0, beta_t)
        if len(hyp) < 2 or len(np.unique(bearings.obs[others > 1e-4])) < 2:
            continue
        obs, z, w, spread = combined(others, bearings, measured_rad, predicted_rad)
        x_o, p_o, _ = iterated_update(x, p, z, sensors_m[obs], sigma_rad[obs], position_sigma_m[obs], 3, w, spread)
        z_hat, jac, rng = predict_bearings(x_o[None, :d], sensors_m[o:o + 1])
        s = jac[0, 0] @ p_o[:d, :d] @ jac[0, 0].T + bearing_noise(sigma_rad[o:o + 1], position_sigma_m[o:o + 1],
                                                                     rng)[0, 0] * np.eye(jac.shape[2])
        nu = residual(measured_rad[hyp], z_hat[0, 0][None, :])
        lik = np.exp(-0.5 * np.einsum("ha,ha->h", nu, np.linalg.solve(s, nu.T).T))
        if lik.sum() > 0:
            out[hyp] = beta_t[hyp].sum() * lik / lik.sum()
    return out
