"""Hundreds of sensors per site: the fusion's work per scan and per frame must not grow with the square of them.

Counts of operations, not timings: the per-sensor Python paths (an assignment, an event enumeration) are
taken only by sensors that need them; the clock bookkeeping that replaced a full recompute per epoch
change gives what the full recompute gives; the linear-cost filter update equals the textbook one.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import zenoh

from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.services.fusion import bearing_filter, births, claims, sequential, weights
from doanet.services.fusion.bearing_filter import iterated_update
from doanet.services.fusion.bearing_model import bearing_noise, predict_bearings, residual
from doanet.services.fusion.clocks import Clocks, ClockSettings
from doanet.services.fusion.core import Fusion, FusionSettings
from doanet.services.fusion.grouping import Grouper
from doanet.services.fusion.intake import Intake, IntakeSettings
from doanet.services.fusion.observations import Bearings, observe_all
from doanet.services.fusion.poses import PoseAt, PoseHistory
from doanet.services.fusion.subscriptions import Subscriptions
from doanet.services.runtime import Envelope, Inbox

SOURCE = np.array([9.0, 11.0])
S = 1_000_000_000
T0 = 1_800_000_000 * S


def _group(n_sensors: int, extra: dict[int, float] | None = None, seed: int = 1) -> Bearings:
    """``n_sensors`` on a 20 m site hearing ``SOURCE`` (3 deg noise); ``extra``: sensor -> a second azimuth."""
    rng = np.random.default_rng(seed)
    items = []
    for i in range(n_sensors):
        x, y, yaw = rng.uniform(0, 20), rng.uniform(0, 20), rng.uniform(-math.pi, math.pi)
        az = math.atan2(SOURCE[1] - y, SOURCE[0] - x) - yaw + rng.normal(0, math.radians(3))
        dets = [Detection(math.remainder(az, 2 * math.pi))]
        if extra and i in extra:
            dets.append(Detection(extra[i]))
        items.append((DoaFrame(f"s{i:03d}", 1, 0, tuple(dets), math.radians(3)),
                      PoseAt(Pose.from_xy_yaw(x, y, yaw), 0.0, 0.0)))
    return observe_all(items, 2)


def _counting(monkeypatch: pytest.MonkeyPatch, module: Any, name: str) -> list[int]:
    """Count the calls of ``module.name`` (the real function still runs)."""
    calls = [0]
    real: Callable[..., Any] = getattr(module, name)

    def counted(*args: Any, **kwargs: Any) -> Any:
        calls[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls


def test_one_detection_sensors_take_no_per_sensor_path(monkeypatch: pytest.MonkeyPatch) -> None:
    assign = _counting(monkeypatch, claims, "_claim_sensor")
    enumerate_events = _counting(monkeypatch, weights, "_sensor")
    bearings = _group(300, extra={7: 0.3, 11: -2.0})
    tracks = np.array([SOURCE, SOURCE + 0.4])  # two tracks contest the bearings of every sensor
    covs = np.array([np.eye(2) * 0.5, np.eye(2) * 0.5])
    model = claims.ClaimModel()
    result = claims.claim(bearings, tracks, covs, model, [[0], [1]])
    beta = weights.marginals(bearings, result.cost, result.gated)
    assert assign[0] == 2  # only the two sensors with a second detection run an assignment
    assert enumerate_events[0] <= 2  # and only they can need the joint events enumerated
    assert beta is not None and len(result.rows[0]) > 250  # the source's bearings went to the first track
    assert np.all(beta.sum(axis=0) <= 1 + 1e-12)  # a detection is shared out, never counted twice


def test_single_detection_claims_match_the_assignment() -> None:
    """The vectorised path gives what the per-sensor assignment gives (one column: the cheapest track)."""
    bearings = _group(60, seed=4)
    tracks = SOURCE + np.array([[0.0, 0.0], [0.3, -0.2], [3.0, 0.0]])
    covs = np.array([np.eye(2) * 0.3, np.eye(2) * 0.6, np.eye(2) * 0.3])
    model = claims.ClaimModel()
    result = claims.claim(bearings, tracks, covs, model, [[0, 2], [1]])
    expected: list[list[int]] = [[] for _ in tracks]
    taken = np.zeros(len(bearings), dtype=bool)
    for o in range(len(bearings.observations)):
        rows = np.flatnonzero(bearings.obs == o)
        claims._claim_sensor(rows, bearings.det[rows], result.worth, taken, [[0, 2], [1]], expected)
    assert result.rows == expected
    assert sum(map(len, expected)) > 30  # the test compares claims, not empty lists


def _reference_offset(clocks: Clocks, sensor_id: str) -> int | None:
    """The module docstring's rule, computed from scratch over every sensor (what the old code redid
    at every epoch change of every sensor)."""
    s = clocks._sensors.get(sensor_id)
    if s is None or s.frames < clocks.settings.min_samples:
        return None
    latest = sorted(max(x.done) for x in clocks._sensors.values() if x.done)
    if not latest or not s.done:
        return None
    site_epoch = latest[len(latest) // 2]
    by_epoch: dict[int, list[int]] = {}
    for x in clocks._sensors.values():
        for epoch, low in x.done.items():
            by_epoch.setdefault(epoch, []).append(low)
    quorum = max(2, (len(latest) + 1) // 2)
    mine = [e for e in s.done if e <= site_epoch and len(by_epoch[e]) >= quorum]
    if not mine:
        return 10 * clocks.settings.max_offset_ns if min(s.done) > site_epoch + 1 else None
    lows = sorted(by_epoch[max(mine)])
    return lows[len(lows) // 2] - s.done[max(mine)]


def test_clock_offsets_equal_a_full_recompute_through_joins_jumps_and_forgets() -> None:
    rng = np.random.default_rng(8)
    clocks = Clocks(ClockSettings(min_samples=3))
    offsets = {f"s{i}": int(rng.choice([0, 0, 30, -45, 800])) * 1_000_000 for i in range(9)}
    checked = 0
    for step in range(900):
        sensor = f"s{rng.integers(9)}"
        t = 10**18 + step * 40_000_000 + int(rng.integers(0, 30_000_000)) + (3 * 10**9 if rng.random() < 0.02 else 0)
        clocks.observe(sensor, t, t - offsets[sensor] + int(rng.integers(1, 20)) * 1_000_000)
        if rng.random() < 0.01:
            clocks.forget(f"s{rng.integers(9)}")
        for s in offsets:
            assert clocks.offset_ns(s) == _reference_offset(clocks, s), (step, s)
            checked += clocks.offset_ns(s) is not None
    assert checked > 3000  # most checks compare measured offsets, not two Nones
    assert clocks.verdict("s0") in ("ok", "clock_skew", "clock_probation")


def test_linear_cost_update_equals_the_innovation_form() -> None:
    """The (2d, 2d) gain of ``iterated_update`` against P H' (H P H' + R)^-1 with the (K, K) solve."""
    rng = np.random.default_rng(2)
    k = 40
    sensors = np.c_[rng.uniform(0, 20, (k, 2)), np.zeros(k)]
    z, _, _ = predict_bearings(SOURCE[None], sensors)
    z = z[0] + rng.normal(0, 0.05, (k, 1))
    x, p = np.r_[SOURCE + 0.5, 0.2, -0.1], np.diag([0.4, 0.3, 1.0, 1.0])
    sigma, pos_sigma, weight = rng.uniform(0.02, 0.08, k), rng.uniform(0, 0.1, k), rng.uniform(0.2, 1, k)
    xi = x.copy()
    h = np.zeros((k, 4))
    for _ in range(3):
        z_hat, jac, rng_m = predict_bearings(xi[None, :2], sensors)
        h[:, :2] = jac[0, :, 0]
        r = np.diag(bearing_noise(sigma, pos_sigma, rng_m)[0] / weight)
        gain = np.linalg.solve(h @ p @ h.T + r, h @ p).T
        xi = x + gain @ (residual(z, z_hat[0]).reshape(-1) - h @ (x - xi))
    joseph = np.eye(4) - gain @ h
    p_post = joseph @ p @ joseph.T + gain @ r @ gain.T
    x_new, p_new, _ = iterated_update(x, p, z, sensors, sigma, pos_sigma, 3, weight)
    np.testing.assert_allclose(x_new, xi, rtol=1e-10)
    np.testing.assert_allclose(p_new, 0.5 * (p_post + p_post.T), rtol=1e-9, atol=1e-14)


@pytest.mark.parametrize("dims", [2, 3])
def test_stacked_updates_equal_one_update_each(dims: int) -> None:
    """``iterated_updates`` (one call for every track and hypothesis at a sensor) is ``iterated_update``'s
    arithmetic, member by member: different priors, weights and spreads."""
    rng = np.random.default_rng(4)
    b, m = 6, dims - 1
    sensor = np.array([1.0, 2.0, 0.5])
    x = np.c_[rng.uniform(4, 9, (b, dims)), rng.normal(0, 1, (b, dims))]
    p = np.array([np.diag(rng.uniform(0.05, 1.0, 2 * dims)) for _ in range(b)])
    z = predict_bearings(x[:, :dims] + rng.normal(0, 0.3, (b, dims)), sensor[None])[0][:, 0]
    weight, extra = rng.uniform(0.1, 1.0, b), rng.uniform(0, 1e-3, (b, m))
    xs, ps = bearing_filter.iterated_updates(x, p, z, sensor, 0.05, 0.02, 3, weight, extra)
    for i in range(b):
        x1, p1, _ = iterated_update(x[i], p[i], z[i:i + 1], sensor[None], np.array([0.05]), np.array([0.02]), 3,
                                    weight[i:i + 1], extra[i:i + 1])
        np.testing.assert_allclose(xs[i], x1, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ps[i], p1, rtol=0, atol=1e-12)


def test_the_combined_bearings_of_every_track_at_once_equal_each_tracks() -> None:
    rng = np.random.default_rng(5)
    bearings = _group(1, extra={0: 0.4})
    bearings = Bearings(bearings.observations, np.zeros(4, dtype=np.intp), np.arange(4),
                        rng.uniform(-1, 1, 4), None)
    beta = np.array([[0.5, 0.3, 0.0, 5e-5], [0.1, 0.0, 0.7, 0.2]])
    predicted = rng.uniform(-1, 1, (2, 1))
    z, w, spread = weights.combined_at_sensor(beta, bearings.azimuth_rad[:, None], predicted)
    for t in range(2):
        obs, z1, w1, spread1 = weights.combined(beta[t], bearings, bearings.azimuth_rad[:, None], predicted[t:t + 1])
        np.testing.assert_array_equal(obs, [0])
        np.testing.assert_allclose(z[t], z1[0], rtol=0, atol=1e-15)
        np.testing.assert_allclose([w[t], *spread[t]], [w1[0], *spread1[0]], rtol=1e-14, atol=1e-18)


def test_the_sequential_update_makes_one_stacked_filter_call_per_sensor(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each sensor's updates of every track (its combined bearing and every PDA hypothesis) are one call,
    not one per track and hypothesis."""
    stacked = _counting(monkeypatch, sequential, "iterated_updates")
    single = _counting(monkeypatch, bearing_filter, "iterated_update")
    bearings = _group(6, extra={i: 0.3 * i - 1.0 for i in range(6)})  # two hypotheses at every sensor

    class State:
        def __init__(self, xy: np.ndarray) -> None:
            self.x, self.p = np.r_[xy, 0.0, 0.0], np.diag([1.0, 1.0, 0.2, 0.2])
            self.residual_rms_rad, self.height_m = 0.0, 0.0

    tracks = [State(SOURCE + 0.3), State(SOURCE - 0.4), State(SOURCE + np.array([0.5, -0.5]))]
    sequential.update_sequentially(tracks, [True] * 3, bearings, claims.ClaimModel(), 3, [False, True, False],
                                   mixture_covariance=True)
    assert all(np.linalg.norm(t.x[:2] - SOURCE) < 1.0 for t in tracks), "the updates did run"
    assert stacked[0] == 6 and single[0] == 0


def test_a_full_site_swaps_its_subscriptions_once_not_at_every_pass(client: zenoh.Session) -> None:
    """The service asks after every batch; the known ids are compared only when the sensor table changed."""
    fusion = Fusion(FusionSettings("lab", track=False), Counters(logging.getLogger("test")))
    intake = Intake(fusion, IntakeSettings(max_sensors=3, expiry_ns=2 * S))
    inbox = Inbox(fusion.counters)
    subscriptions = Subscriptions(client, "lab", inbox, intake)
    try:
        for i in range(3):
            msg = SensorPose(f"s{i}", 1, T0, (float(i), 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), 0.0, 0.0, "static")
            intake.handle(Envelope("pose", f"doanet/lab/pose/s{i}", encode(msg), T0))
        for _ in range(50):
            subscriptions.update()
        assert subscriptions.closed_to == frozenset({"s0", "s1", "s2"})
        assert fusion.counters.snapshot()["subscriptions_closed"] == 1
        version = intake.sensors.version
        intake.expire(T0 + 3 * S)  # all three fall silent and are forgotten: room again
        assert intake.sensors.version == version + 3
        subscriptions.update()
        assert subscriptions.closed_to is None
    finally:
        inbox.close()


def test_a_group_held_open_by_a_sensor_behind_is_not_rebuilt_at_every_poll(monkeypatch: pytest.MonkeyPatch) -> None:
    grouper = Grouper(60_000_000, 150_000_000)
    members = _counting(monkeypatch, grouper, "_members")
    period = 100_000_000
    sensors = [f"s{i:03d}" for i in range(300)]
    closed = []
    for k in range(8):
        t = T0 + k * period
        for s in sensors[:-1]:
            grouper.add(DoaFrame(s, k + 1, t, (Detection(0.0),), 0.05), t)
            closed += grouper.pop_ready()  # after every input, as the service after a short batch
        calls = members[0]
        for _ in range(100):
            grouper.pop_ready()
        if k >= 5:  # (the first groups wait for the start-up latency, which the shortcut does not decide)
            assert members[0] == calls  # it has sent nothing since the group began: no group built
        grouper.add(DoaFrame(sensors[-1], k + 1, t, (Detection(0.0),), 0.05), t)
        closed += grouper.pop_ready()
    assert [g.closed_by for g in closed[-3:]] == ["complete"] * 3 and len(closed[-1].frames) == 300
    assert members[0] < 5 * 400 + 40  # after the start-up: a few times per group, not once per input


def test_a_clock_offset_is_measured_once_per_change_of_the_site_not_per_frame(monkeypatch: pytest.MonkeyPatch) -> None:
    clocks = Clocks(ClockSettings(min_samples=3))
    measured = _counting(monkeypatch, clocks, "_site")  # once per measurement
    sensors = [f"s{i:03d}" for i in range(200)]
    asked = 0
    for k in range(30):  # 3 epochs of 10 frames per sensor, every frame asks for its offset (as the intake does)
        t = T0 + k * 100_000_000
        for i, s in enumerate(sensors):
            clocks.observe(s, t, t + 2_000_000 + i * 10_000)
            asked += clocks.offset_ns(s) is not None
    assert asked > 1000  # the offsets asked for were measured ones
    for s in ("s000", "s007", "s199"):
        assert clocks.offset_ns(s) == _reference_offset(clocks, s)
    # Measured when the site's figures changed (each sensor's epoch change, in the first two blocks of a
    # second) or for the first time: about 5 times per sensor here, not at each of its 28 frames past probation.
    assert measured[0] <= 5 * len(sensors)
    calls = measured[0]
    for s in sensors:
        clocks.observe(s, T0 + 2_950_000_000, T0 + 2_952_000_000)  # still the third epoch
        clocks.offset_ns(s)
    assert measured[0] == calls  # no epoch changed: every offset read off its last measurement


def test_a_group_s_sensor_arrays_are_made_once_and_read_only() -> None:
    bearings = _group(50)
    sensors, sigma, pos_sigma = claims.sensor_arrays(bearings)
    np.testing.assert_array_equal(pos_sigma, [o.position_sigma_m for o in bearings.observations])
    assert claims.sensor_arrays(bearings)[0] is sensors  # the claims, the update and the births share them
    np.testing.assert_array_equal(sensors, [o.position_m for o in bearings.observations])
    np.testing.assert_array_equal(sigma, [o.sigma_rad for o in bearings.observations])
    with pytest.raises(ValueError):
        sensors[0, 0] = 1.0


def test_a_static_pose_s_position_array_serves_every_scan() -> None:
    """Observations of one sensor at two scans share the position array of the one pose both looked up."""
    poses = PoseHistory(1_500_000_000)
    poses.add(SensorPose("s1", 1, T0, (1.0, 2.0, 0.5), (0.0, 0.0, 0.0, 1.0), 0.0, 0.0, "static"))
    a, b = (observe_all([(DoaFrame("s1", k, T0 + k * 100_000_000, (Detection(0.1),), 0.05),
                          poses.at("s1", T0 + k * 100_000_000))], 2) for k in (1, 2))  # type: ignore[list-item]
    assert a.observations[0].position_m is b.observations[0].position_m
    np.testing.assert_array_equal(a.observations[0].position_m, [1.0, 2.0, 0.5])


def test_unclaimed_detections_match_the_definition() -> None:
    """Rows of every detection none of whose hypotheses was claimed (mirror pairs: both rows or neither)."""
    rng = np.random.default_rng(5)
    obs = np.repeat(np.arange(40), 3)
    det = np.tile([0, 0, 1], 40)  # per sensor a mirror pair (detection 0) and a single detection (1)
    bearings = Bearings(_group(40).observations, obs, det, rng.uniform(-3, 3, len(obs)), None)
    claimed = sorted(rng.choice(len(obs), 30, replace=False).tolist())
    taken = {(int(obs[r]), int(det[r])) for r in claimed}
    expected = [r for r in range(len(obs)) if (int(obs[r]), int(det[r])) not in taken]
    assert births.unclaimed(bearings, claimed).tolist() == expected
    assert births.unclaimed(bearings, []).tolist() == list(range(len(obs)))
    assert 0 < len(expected) < len(obs) - 30


def test_a_scan_lists_no_sensor_beyond_its_group(monkeypatch: pytest.MonkeyPatch) -> None:
    """Whether a group is complete, and how many sensors are live, are read off the sorted last frame
    times: no scan sorts every live sensor's id (500 of them, ten times a second)."""
    fusion = Fusion(FusionSettings("lab", pose_tolerance_ns=5 * S), Counters(logging.getLogger("test")))
    listed = _counting(monkeypatch, fusion.grouper, "live_sensors")
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 20, (30, 2))
    for i in range(30):
        fusion.on_pose(SensorPose(f"s{i:02d}", 1, T0, (*xy[i], 0.0), (0.0, 0.0, 0.0, 1.0), 0.0, 0.0, "static"))
    out = []
    for k in range(20):
        t = T0 + k * 100_000_000
        for i in range(30):
            az = math.atan2(SOURCE[1] - xy[i, 1], SOURCE[0] - xy[i, 0]) + rng.normal(0, 0.03)
            fusion.on_doa(DoaFrame(f"s{i:02d}", k + 1, t, (Detection(az),), 0.05), t)
        out += fusion.poll(None)
    assert len(out) >= 10 and out[-1].closed_by == "complete" and out[-1].estimates.sources
    assert listed[0] == 0


def test_the_claims_gate_is_looked_up_once_not_computed_per_scan(monkeypatch: pytest.MonkeyPatch) -> None:
    ppf = _counting(monkeypatch, claims.chi2, "ppf")
    claims.chi2_gate.cache_clear()
    bearings = _group(20)
    model = claims.ClaimModel()
    for _ in range(30):
        claims.claim(bearings, SOURCE[None], np.eye(2)[None] * 0.3, model, [[0]])
    assert ppf[0] == 1
    assert model.gate == pytest.approx(10.827566, abs=1e-6)  # chi2.ppf(0.999, 1)


def test_one_angle_costs_equal_the_general_solve() -> None:
    """2-D pairs (1 x 1 innovation covariances) take a division and a log: the same numbers as the solve."""
    bearings = _group(80, extra={3: 0.5}, seed=6)
    tracks = SOURCE + np.array([[0.0, 0.0], [1.0, -0.5]])
    covs = np.array([[[0.3, 0.1], [0.1, 0.2]], np.eye(2) * 0.6])
    cost, d2 = claims.pair_costs(bearings, tracks, covs, claims.ClaimModel())
    sensors, sigma, pos_sigma = claims.sensor_arrays(bearings)
    z_hat, jac, rng = predict_bearings(tracks, sensors)
    s = np.einsum("tnad,tde,tnbe->tnab", jac, covs, jac) + bearing_noise(sigma, pos_sigma, rng)[..., None, None]
    nu = residual(bearings.azimuth_rad[None, :, None], z_hat[:, bearings.obs])
    s_rows = s[:, bearings.obs]
    expected = np.einsum("tha,tha->th", nu, np.linalg.solve(s_rows, nu[..., None])[..., 0])
    np.testing.assert_array_equal(d2, expected)
    model = claims.ClaimModel()
    logdet = np.linalg.slogdet(2 * math.pi * s_rows)[1]
    np.testing.assert_array_equal(cost, 0.5 * expected + 0.5 * logdet
                                  + math.log(model.clutter_density * (1 - model.pd) / model.pd))


def test_an_idle_poll_does_not_rebuild_a_group_that_cannot_close_yet(monkeypatch: pytest.MonkeyPatch) -> None:
    """The service polls with the wall clock whenever its inbox ran dry, after every sample or two while a
    block's frames trickle in: as long as the idle timeout cannot have passed, such a poll is the same lookup
    as one without a clock, not a pass over the group's frames (hundreds, at every sample)."""
    timeout = 300_000_000
    grouper = Grouper(60_000_000, 150_000_000, timeout)
    members = _counting(monkeypatch, grouper, "_members")
    period = 100_000_000
    sensors = [f"s{i:03d}" for i in range(300)]
    closed = []
    for k in range(8):
        t = T0 + k * period
        calls = members[0]
        for s in sensors:
            grouper.add(DoaFrame(s, k + 1, t, (Detection(0.0),), 0.05), t + 1_000_000)
            closed += grouper.pop_ready(t + 2_000_000)  # idle after every input: the wall clock is given
        if k >= 5:  # (the start-up groups wait for the start-up latency, which the shortcut does not decide)
            assert members[0] - calls <= 3  # the group built when its last frame came, not at every input
    assert [g.closed_by for g in closed[-3:]] == ["complete"] * 3 and len(closed[-1].frames) == 300
    late = T0 + 8 * period
    grouper.add(DoaFrame(sensors[0], 9, late, (Detection(0.0),), 0.05), late)  # the last block: one sensor
    assert grouper.pop_ready(late + 60_000_000 + 150_000_000 + timeout - 1) == []
    [last] = grouper.pop_ready(late + 60_000_000 + 150_000_000 + timeout)
    assert last.closed_by == "timeout" and len(last.frames) == 1


def _reference_settled(poses: PoseHistory, sensor_id: str, t_ns: int) -> bool:
    """``PoseHistory.settled``'s rule from the stored poses (what it computed at every call)."""
    times, stored = poses._times.get(sensor_id), poses._poses.get(sensor_id)
    if not times or not stored:
        return False
    if times[-1] >= t_ns:
        return True
    still = stored[-1].source == "static" or (len(stored) > 1 and stored[-2].position_m == stored[-1].position_m
                                              and stored[-2].orientation_xyzw == stored[-1].orientation_xyzw)
    return still and t_ns - times[-1] <= poses.tolerance_ns


def test_settled_is_kept_as_a_time_per_sensor_and_matches_its_rule() -> None:
    rng = np.random.default_rng(9)
    poses = PoseHistory(200_000_000, horizon_ns=2 * S)
    checked = 0
    for step in range(600):
        sensor = f"s{rng.integers(4)}"
        t = T0 + int(rng.integers(0, 40)) * 100_000_000  # out of order, re-sent twins, cuts by the horizon
        place = (float(rng.integers(2)), 0.0, 0.0)
        source = str(rng.choice(["static", "slam", "checkerboard"]))
        poses.add(SensorPose(sensor, step, t, place, (0.0, 0.0, 0.0, 1.0), 0.0, 0.0, source))  # type: ignore[arg-type]
        if rng.random() < 0.02:
            poses.forget(f"s{rng.integers(4)}")
        for s in ("s0", "s1", "s2", "s3", "s9"):
            for dt in (-50_000_000, 0, 150_000_000, 250_000_000):
                probe = (poses._times[s][-1] if s in poses._times else T0) + dt
                assert poses.settled(s, probe) == _reference_settled(poses, s, probe), (step, s, dt)
                checked += poses.settled(s, probe)
    assert checked > 2000
