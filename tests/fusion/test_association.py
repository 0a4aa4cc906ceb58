"""Several sources from unlabelled bearings: missed, spurious and mirrored detections; every method; 3-D."""


import numpy as np
import pytest

from doanet.common.geometry import Pose, world_point_to_bearing
from doanet.common.localization import METHODS
from doanet.common.messages import Detection, DoaFrame
from doanet.services.doa_agent.bearings import fold_front
from doanet.services.fusion.association import AssociationSettings, Located, associate
from doanet.services.fusion.observations import observe_all
from doanet.services.fusion.poses import PoseAt

SENSORS = {"a": Pose.from_xy_yaw(0.0, 0.0, 0.6, 1.0), "b": Pose.from_xy_yaw(8.0, 0.0, 2.4, 1.0),
           "c": Pose.from_xy_yaw(8.0, 6.0, -2.4, 1.0), "d": Pose.from_xy_yaw(0.0, 6.0, -0.6, 1.0)}
SOURCES = [np.array([2.0, 4.0, 1.5]), np.array([6.0, 4.0, 0.8])]  # >= 26 degrees apart from every sensor


Posed = tuple[DoaFrame, PoseAt]


def _obs(sensor: str, points: list[np.ndarray], rng: np.random.Generator | None = None, sigma: float = 0.03,
         linear: bool = False, dims: int = 2, extra: tuple[float, ...] = ()) -> Posed:
    pose = SENSORS[sensor]
    dets = []
    for p in points:
        az, el, _ = world_point_to_bearing(pose, p)
        if rng is not None:
            az, el = az + rng.normal(0, sigma), el + rng.normal(0, sigma)
        dets.append(Detection(fold_front(az) if linear else az, el if dims == 3 else None))
    dets += [Detection(a, 0.0 if dims == 3 else None) for a in extra]
    order = rng.permutation(len(dets)) if rng is not None else range(len(dets))  # unlabelled: any order
    frame = DoaFrame(sensor, 1, 0, tuple(dets[i] for i in order), sigma, "front_back" if linear else "none")
    return frame, PoseAt(pose, 0.0, 0.0)


def _run(items: list[Posed], settings: AssociationSettings, priors: list[np.ndarray] | None = None) -> list[Located]:
    return associate(observe_all(items, settings.dims), settings, priors)


def _found(located: list, dims: int = 2) -> list[np.ndarray]:
    return sorted((np.asarray(loc.estimate.position_m) for loc in located), key=lambda p: p[0])


def test_two_sources_from_unlabelled_bearings_of_four_sensors() -> None:
    rng = np.random.default_rng(3)
    located = _run([_obs(s, SOURCES, rng) for s in SENSORS], AssociationSettings())
    a, b = _found(located)
    assert np.linalg.norm(a - SOURCES[0][:2]) < 0.3 and np.linalg.norm(b - SOURCES[1][:2]) < 0.3
    assert all(len(loc.members) >= 3 for loc in located)  # a 3-sigma outlier may miss the gate


def test_a_sensor_that_hears_only_one_of_two_sources() -> None:
    rng = np.random.default_rng(4)
    obs = [_obs("a", SOURCES, rng), _obs("b", SOURCES, rng), _obs("c", SOURCES, rng), _obs("d", [SOURCES[1]], rng)]
    located = _run(obs, AssociationSettings())
    assert len(located) == 2
    near_first = min(located, key=lambda loc: np.linalg.norm(loc.estimate.position_m - SOURCES[0][:2]))
    assert sorted(obs[i][0].sensor_id for i, _ in near_first.members) == ["a", "b", "c"]
    assert np.linalg.norm(near_first.estimate.position_m - SOURCES[0][:2]) < 0.3


def test_spurious_bearings_find_no_partner() -> None:
    rng = np.random.default_rng(5)
    obs = [_obs(s, [SOURCES[0]], rng, extra=(x,)) for s, x in zip(SENSORS, (-1.2, 2.9, 0.4, 1.7), strict=True)]
    located = _run(obs, AssociationSettings(min_sensors=3))
    [only] = located
    assert np.linalg.norm(only.estimate.position_m - SOURCES[0][:2]) < 0.3 and len(only.members) == 4


def test_front_back_mirrors_are_resolved_and_each_detection_used_once() -> None:
    rng = np.random.default_rng(6)
    behind_a = np.array([-1.5, -2.0, 1.0])  # behind sensor a's array: a reports it folded to the front
    obs = [_obs(s, [behind_a], rng, sigma=0.01, linear=True) for s in SENSORS]
    [loc] = _run(obs, AssociationSettings())
    assert np.linalg.norm(loc.estimate.position_m - behind_a[:2]) < 0.3
    assert len({o for o, _ in loc.members}) == len(loc.members) == 4
    assert dict(loc.members)[0] == 1  # a's kept hypothesis is the mirror of its only detection


@pytest.mark.parametrize("method", METHODS)
def test_every_method_is_selectable_and_finds_a_noise_free_source(method: str) -> None:
    obs = [_obs(s, [SOURCES[0]]) for s in ("a", "b", "c")]
    options = {"precision_m": 0.01, "range_m": 2.0} if method in ("gp", "grid", "gp-fast") else {}
    [loc] = _run(obs, AssociationSettings(method=method, options=options))  # type: ignore[arg-type]
    tolerance = 0.6 if method == "centroid" else 0.05  # the centroid of intersections is biased by design
    assert np.linalg.norm(loc.estimate.position_m - SOURCES[0][:2]) < tolerance


def test_three_dimensional_sources_use_elevations() -> None:
    rng = np.random.default_rng(7)
    located = _run([_obs(s, SOURCES, rng, dims=3) for s in SENSORS], AssociationSettings(dims=3))
    a, b = _found(located)
    assert np.linalg.norm(a - SOURCES[0]) < 0.3 and np.linalg.norm(b - SOURCES[1]) < 0.3
    assert a.shape == (3,)


def test_a_prior_point_finds_a_source_the_anchors_do_not_pair() -> None:
    obs = [_obs(s, [SOURCES[0]]) for s in SENSORS]
    located = _run(obs, AssociationSettings(anchors=1), priors=[SOURCES[0][:2] + 0.05])
    [loc] = located  # one anchor makes no pairs: only the prior point can be the candidate
    assert np.linalg.norm(loc.estimate.position_m - SOURCES[0][:2]) < 1e-6


def test_fewer_sensors_than_needed_give_nothing() -> None:
    assert _run([_obs("a", SOURCES)], AssociationSettings()) == []
    assert _run([], AssociationSettings()) == []
    assert _run([_obs("a", [SOURCES[0]]), _obs("b", [])], AssociationSettings()) == []
