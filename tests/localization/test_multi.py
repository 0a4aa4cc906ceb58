"""locate_sources(): Algorithm 1 and the greedy associator; front-back mirror hypotheses."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from doanet.common.geometry import wrap_angle
from doanet.common.localization import localize, locate_sources, mirror_azimuth

SIGMA = np.deg2rad(2.0)


def _scene(rng: np.random.Generator, n: int, sources: np.ndarray, miss: float = 0.0, spurious: int = 0,
           sigma: float = SIGMA) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    sensors = rng.uniform(0.0, 10.0, (n, 2))
    az, labels = [], []
    for s in sensors:
        d = sources - s
        a = np.arctan2(d[:, 1], d[:, 0]) + rng.normal(0.0, sigma, len(sources))
        lab = np.arange(len(sources))
        keep = rng.uniform(size=len(a)) >= miss
        a = np.concatenate([a[keep], rng.uniform(-np.pi, np.pi, spurious)])
        lab = np.concatenate([lab[keep], -np.ones(spurious, dtype=int)])
        order = rng.permutation(len(a))
        az.append(a[order])
        labels.append(lab[order])
    return sensors, az, labels


def _match(found: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cost = np.linalg.norm(found[:, None] - truth[None], axis=-1)
    return linear_sum_assignment(cost)


SOURCES = np.array([[2.0, 3.0], [7.0, 8.0], [6.0, 2.5]])


@pytest.mark.parametrize("method", ["exhaustive", "greedy"])
def test_three_sources_are_found_and_associated(method: str) -> None:
    rng = np.random.default_rng(7)
    sensors, az, labels = _scene(rng, 7, SOURCES)
    out = locate_sources(sensors, az, SIGMA, method=method)  # type: ignore[arg-type]
    assert len(out) == 3
    found = np.stack([e.position_m for e in out.estimates])
    rows, cols = _match(found, SOURCES)
    assert np.max(np.linalg.norm(found[rows] - SOURCES[cols], axis=1)) < 0.3
    for r, c in zip(rows, cols, strict=True):
        used = [labels[i][out.assignment[r, i]] for i in range(7) if out.assignment[r, i] >= 0]
        assert np.mean(np.array(used) == c) >= 6 / 7


def test_greedy_tolerates_missed_and_spurious_detections_and_unknown_count() -> None:
    rng = np.random.default_rng(11)
    sensors, az, _ = _scene(rng, 12, SOURCES, miss=0.2, spurious=1)
    out = locate_sources(sensors, az, SIGMA)
    found = np.stack([e.position_m for e in out.estimates])
    rows, cols = _match(found, SOURCES)
    assert len(set(cols.tolist())) == 3
    assert np.max(np.linalg.norm(found[rows] - SOURCES[cols], axis=1)) < 0.5
    assert len(out) <= 4  # at most one ghost from 12 random bearings


def test_greedy_finds_nothing_in_pure_clutter() -> None:
    rng = np.random.default_rng(3)
    sensors = rng.uniform(0.0, 10.0, (4, 2))
    az = [rng.uniform(-np.pi, np.pi, 1) for _ in range(4)]
    out = locate_sources(sensors, az, np.deg2rad(0.5))
    assert len(out) == 0 and out.assignment.shape == (0, 4)


def test_exhaustive_refuses_unequal_counts_and_huge_searches() -> None:
    sensors = np.zeros((3, 2)) + np.arange(3)[:, None]
    with pytest.raises(ValueError, match="same number"):
        locate_sources(sensors, [[0.1, 0.2], [0.3], [0.4, 0.5]], 0.1, method="exhaustive")
    big = np.arange(40.0).reshape(20, 2)
    with pytest.raises(ValueError, match="combinations"):
        locate_sources(big, [np.zeros(4)] * 20, 0.1, method="exhaustive")


def test_locate_sources_validates_shapes() -> None:
    with pytest.raises(ValueError, match="one sequence of detections per sensor"):
        locate_sources(np.zeros((3, 2)), [[0.1]], 0.1)
    with pytest.raises(ValueError, match="method must be"):
        locate_sources(np.zeros((3, 2)), [[0.1]] * 3, 0.1, method="magic")  # type: ignore[arg-type]


def test_mirror_of_sensor_frame_azimuth() -> None:
    # Sensor yawed by psi: sensor-frame a maps to world psi + a; its mirror pi - a maps to 2 psi + pi - b.
    psi, a = 0.7, 0.3
    got = mirror_azimuth(np.array([psi + a]), np.array([psi]))[0]
    assert abs(np.exp(1j * got) - np.exp(1j * (psi + np.pi - a))) < 1e-12


@pytest.mark.parametrize("n_ambiguous", [4, 12])
def test_front_back_hypotheses_are_resolved(n_ambiguous: int) -> None:
    rng = np.random.default_rng(5)
    n = 14
    sensors = rng.uniform(0.0, 10.0, (n, 2))
    source = np.array([4.0, 6.5])
    d = source - sensors
    world = np.arctan2(d[:, 1], d[:, 0]) + rng.normal(0.0, SIGMA, n)
    # Every other sensor faces away from the source, so its array reports the mirror.
    yaw = world + np.pi * (np.arange(n) % 2) + rng.uniform(-1.0, 1.0, n)
    ambiguous = np.arange(n) < n_ambiguous
    in_front = np.abs(wrap_angle(world - yaw)) <= np.pi / 2
    # A linear array reports the front-half-plane member of the pair.
    reported = np.where(ambiguous & ~in_front, mirror_azimuth(world, yaw), world)
    est = localize(sensors, reported, SIGMA, front_back=ambiguous, sensor_yaw_rad=yaw)
    assert est.ok and est.mirrored is not None
    assert np.sum(ambiguous & ~in_front) >= 2
    np.testing.assert_array_equal(est.mirrored, ambiguous & ~in_front)
    assert np.linalg.norm(est.position_m - source) < 0.3
    blind = localize(sensors, reported, SIGMA)
    assert np.linalg.norm(blind.position_m - source) > np.linalg.norm(est.position_m - source)


def test_front_back_needs_yaw() -> None:
    with pytest.raises(ValueError, match="sensor_yaw_rad is required"):
        localize(np.eye(2), [0.0, 1.0], 0.1, front_back=True)


def test_assign_is_the_optimal_one_to_one_assignment_with_a_miss_cost() -> None:
    from itertools import permutations

    from doanet.common.localization.assign import assign

    rng = np.random.default_rng(2)
    g2 = 9.0
    for k in range(400):
        m = 1 + k % 3  # one detection: the sources clash for it (solved without the Hungarian method)
        z2 = rng.uniform(0.0, 14.0, (3, 1, m)) * rng.choice([1.0, 0.1], (3, 1, m))
        got = assign(z2, g2)[:, 0]
        cost = sum(z2[s, 0, d] if d >= 0 else g2 for s, d in enumerate(got))
        best = min(sum(min(z2[s, 0, d], g2) if d < m else g2 for s, d in enumerate(p)) for p in permutations(range(3)))
        assert abs(cost - best) < 1e-12
        assert len({d for d in got if d >= 0}) == np.sum(got >= 0)  # one-to-one
        assert np.all(z2[got >= 0, 0, got[got >= 0]] < g2)  # nothing beyond the gate
    assert assign(np.zeros((0, 2, 1)), g2).shape == (0, 2)  # no sources yet


def test_greedy_uses_every_consistent_sensor_like_algorithm1() -> None:
    # Few sensors, one source: every bearing belongs to it, so the greedy fit must use all of them and
    # equal Algorithm 1 (a sensor gated out against an early, poorer fit is checked again at the end).
    rng = np.random.default_rng(4)
    same = 0
    for _ in range(40):
        sensors = rng.uniform(0.0, 10.0, (5, 3))
        source = rng.uniform(0.0, 10.0, 3)
        d = source - sensors
        az = np.arctan2(d[:, 1], d[:, 0]) + rng.normal(0.0, np.deg2rad(5.0), 5)
        el = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])) + rng.normal(0.0, np.deg2rad(5.0), 5)
        kw = {"elevation_rad": [[e] for e in el], "n_sources": 1}
        g = locate_sources(sensors, [[a] for a in az], np.deg2rad(5.0), **kw)  # type: ignore[arg-type]
        e = locate_sources(sensors, [[a] for a in az], np.deg2rad(5.0), method="exhaustive", **kw)  # type: ignore[arg-type]
        assert len(g) == 1
        same += int(np.all(g.assignment >= 0) and np.allclose(g.estimates[0].position_m, e.estimates[0].position_m,
                                                                 atol=1e-3))
    assert same >= 38



def _bearings(sensors: np.ndarray, sources: np.ndarray) -> list[np.ndarray]:
    d = sources[None] - sensors[:, None]
    return [np.arctan2(row[:, 1], row[:, 0]) for row in d]


def test_a_prior_point_is_a_candidate_where_no_rays_are_paired() -> None:
    sensors = np.array([[0.0, 0.0], [8.0, 0.0], [8.0, 6.0], [0.0, 6.0]])
    source = np.array([[2.0, 4.0]])
    az = _bearings(sensors, source)
    kw = {"false_alarm": None}  # four bearings: no clutter test, only the candidates decide
    assert len(locate_sources(sensors, az, SIGMA, max_anchor_sensors=1, **kw)) == 0  # no pair, no candidate
    out = locate_sources(sensors, az, SIGMA, max_anchor_sensors=1, priors_m=source + 0.05, **kw)
    [est] = out.estimates
    assert np.linalg.norm(est.position_m - source[0]) < 1e-6 and np.all(out.assignment == 0)
    same = locate_sources(sensors, az, SIGMA, priors_m=[[np.nan, np.nan]], **kw)  # non-finite priors are ignored
    assert np.allclose(same.estimates[0].position_m, est.position_m)


def test_anchors_bound_the_candidates_but_every_sensor_is_used() -> None:
    from doanet.common.localization.detections import candidates, table

    rng = np.random.default_rng(8)
    sensors, az, _ = _scene(rng, 60, SOURCES)
    tab = table(sensors, az, SIGMA)
    assert len(candidates(tab, None, 6)) <= 15 * 9 < len(candidates(tab, 4))
    out = locate_sources(sensors, az, SIGMA, max_anchor_sensors=6)
    found = np.stack([e.position_m for e in out.estimates])
    rows, cols = _match(found, SOURCES)
    assert len(out) == 3 and np.max(np.linalg.norm(found[rows] - SOURCES[cols], axis=1)) < 0.1
    assert np.all(np.sum(out.assignment >= 0, axis=1) >= 55)


def test_exclusive_mirror_hypotheses_are_used_at_most_once() -> None:
    # Every other array's axis bisects its bearings of the two sources, so the mirror of each source's
    # bearing points at the other source: a detection and its mirror would each serve a source if not
    # exclusive. (If every array did, two sources at one place would explain the bearings as well.)
    rng = np.random.default_rng(9)
    n, sources = 10, SOURCES[:2]
    sensors = rng.uniform(0.0, 10.0, (n, 2))
    true = np.stack(_bearings(sensors, sources))  # (N, 2)
    yaw = np.where(np.arange(n) % 2 == 0, 0.5 * (true[:, 0] + true[:, 1] - np.pi), rng.uniform(-np.pi, np.pi, n))
    noisy = true + rng.normal(0.0, SIGMA, true.shape)
    both = [np.concatenate([a, mirror_azimuth(a, np.full(2, y))]) for a, y in zip(noisy, yaw, strict=True)]
    groups = [np.array([0, 1, 0, 1])] * n
    out = locate_sources(sensors, both, SIGMA, exclusive_groups=groups)
    found = np.stack([e.position_m for e in out.estimates])
    rows, cols = _match(found, sources)
    assert len(out) == 2 and np.max(np.linalg.norm(found[rows] - sources[cols], axis=1)) < 0.3
    assert np.all(out.assignment >= 0)
    assert np.all(out.assignment[0] % 2 != out.assignment[1] % 2)  # never a detection and its mirror
    free = locate_sources(sensors, both, SIGMA)
    assert np.any(free.assignment[0] % 2 == free.assignment[1] % 2)  # what the groups prevent


def test_grouped_assignment_is_optimal_with_one_member_per_group() -> None:
    from itertools import product

    from doanet.common.localization.assign import assign

    rng = np.random.default_rng(12)
    g2, group = 9.0, np.array([[0, 0, 1, 2]])
    for _ in range(200):
        z2 = rng.uniform(0.0, 14.0, (2, 1, 4)) * rng.choice([1.0, 0.1], (2, 1, 4))
        got = assign(z2, g2, group)[:, 0]
        cost = sum(z2[s, 0, d] if d >= 0 else g2 for s, d in enumerate(got))
        best = min(sum(z2[s, 0, d] if d >= 0 else g2 for s, d in enumerate(p)) for p in product(range(-1, 4), repeat=2)
                   if p[0] < 0 or p[1] < 0 or group[0, p[0]] != group[0, p[1]])
        assert abs(cost - best) < 1e-12
        taken = [group[0, d] for d in got if d >= 0]
        assert len(taken) == len(set(taken)) and np.all(z2[got >= 0, 0, got[got >= 0]] < g2)


def test_greedy_only_options_are_validated() -> None:
    sensors = np.array([[0.0, 0.0], [8.0, 0.0], [8.0, 6.0]])
    az = [[0.1], [2.0], [-2.0]]
    with pytest.raises(ValueError, match="need method='greedy'"):
        locate_sources(sensors, az, SIGMA, method="exhaustive", priors_m=[[1.0, 1.0]])
    with pytest.raises(ValueError, match="priors_m must have shape"):
        locate_sources(sensors, az, SIGMA, priors_m=[1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="max_anchor_sensors"):
        locate_sources(sensors, az, SIGMA, max_anchor_sensors=0)
    with pytest.raises(ValueError, match=r"exclusive_groups\[1\] must have shape"):
        locate_sources(sensors, az, SIGMA, exclusive_groups=[[0], [0, 1], [0]])
