import logging
import math

import numpy as np
import pytest

from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.common.geometry import Pose, world_point_to_bearing
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.services.fusion.core import Fusion, FusionSettings
from doanet.services.fusion.grouping import Grouper, window_for_site
from doanet.services.fusion.poses import PoseHistory
from doanet.services.fusion.service import handle
from doanet.services.runtime import Envelope

MS = 1_000_000
SOURCE = np.array([3.0, 2.0, 1.0])
SENSORS = {"a": Pose.from_xy_yaw(0.0, 0.0, 0.5, 1.0), "b": Pose.from_xy_yaw(6.0, 0.0, 2.5, 1.0),
           "c": Pose.from_xy_yaw(3.0, 5.0, -1.6, 1.0)}


def _pose(sensor: str, t_ns: int, pose: Pose | None = None, source: str = "static") -> SensorPose:
    p = pose or SENSORS[sensor]
    return SensorPose(sensor, 1, t_ns, p.position_m, p.orientation_xyzw, 0.0, 0.0, source)  # type: ignore[arg-type]


def _doa(sensor: str, t_ns: int, source: np.ndarray = SOURCE) -> DoaFrame:
    az, _, _ = world_point_to_bearing(SENSORS[sensor], source)
    return DoaFrame(sensor, 1, t_ns, (Detection(az),), math.radians(5))


def _fusion(**kw: int) -> Fusion:
    return Fusion(FusionSettings("lab", "ml", 60 * MS, 100 * MS, 200 * MS, track=False, **kw),
                  Counters(logging.getLogger()))


def test_noise_free_group_localizes_exactly() -> None:
    fusion = _fusion()
    emitted = []
    for t in (1000, 1100, 1200, 1300):
        for s in SENSORS:
            fusion.on_pose(_pose(s, t * MS))
            fusion.on_doa(_doa(s, t * MS + 5 * MS))
        emitted += fusion.poll(None)  # past the start-up latency a group is complete at once: no waiting
    assert [e.closed_by for e in emitted] == ["watermark", "complete", "complete", "complete"]
    out = emitted[-1].estimates
    [src] = out.sources
    assert np.allclose(src.position_m[:2], SOURCE[:2], atol=1e-6)
    assert sorted(src.sensor_ids) == ["a", "b", "c"] and out.dims == 2
    assert fusion.counters.get("estimates") == 4 and fusion.counters.get("used") == 12


def test_doa_without_a_pose_near_its_time_is_stale() -> None:
    fusion = _fusion()
    fusion.on_pose(_pose("a", 1000 * MS))
    fusion.on_pose(_pose("b", 1000 * MS))
    fusion.on_pose(_pose("c", 500 * MS))  # 500 ms before the DOA: beyond the 200 ms tolerance
    for s in SENSORS:
        fusion.on_doa(_doa(s, 1000 * MS))
    [emitted] = fusion.poll(2000 * MS)
    out = emitted.estimates
    assert fusion.counters.get("stale_pose") == 1
    assert sorted(out.sources[0].sensor_ids) == ["a", "b"]


def test_late_frames_are_counted_not_used() -> None:
    fusion = _fusion()
    for s in ("a", "b"):
        fusion.on_pose(_pose(s, 1000 * MS))
        fusion.on_doa(_doa(s, 1000 * MS))
    assert len(fusion.poll(2000 * MS)) == 1
    fusion.on_doa(_doa("c", 1010 * MS))
    assert fusion.counters.get("late") == 1
    assert fusion.poll(3000 * MS) == []


def test_grouping_takes_one_frame_per_sensor_in_the_window() -> None:
    g = Grouper(50 * MS, 0)
    for sensor, t in [("a", 0), ("b", 30), ("a", 40), ("c", 120), ("b", 130)]:
        g.add(DoaFrame(sensor, t, t * MS, (), 0.1))
    groups = g.pop_ready(1000 * MS)
    assert [[(f.sensor_id, f.t_ns // MS) for f in grp.frames] for grp in groups] == [
        [("a", 0), ("b", 30)], [("a", 40)], [("b", 130), ("c", 120)]]


def test_window_allows_for_sound_travel() -> None:
    assert window_for_site(10.0, 0.0) == pytest.approx(0.02915, abs=1e-4)


def test_pose_history_interpolates_and_never_extrapolates() -> None:
    h = PoseHistory(tolerance_ns=50 * MS)
    h.add(_pose("a", 0, Pose.from_xy_yaw(0.0, 0.0, 0.0)))
    h.add(_pose("a", 100 * MS, Pose.from_xy_yaw(1.0, 0.0, 0.0)))
    mid = h.at("a", 25 * MS)
    assert mid is not None and mid.pose.position_m == pytest.approx((0.25, 0.0, 0.0))
    after = h.at("a", 140 * MS)  # no later pose: the last one, within tolerance, not a forward guess
    assert after is not None and after.pose.position_m == pytest.approx((1.0, 0.0, 0.0))
    assert h.at("a", 151 * MS) is None and h.at("ghost", 0) is None


def test_malformed_and_mislabelled_input_is_counted_and_dropped() -> None:
    fusion = _fusion()
    handle(fusion, Envelope("doa", "doanet/lab/doa/a", b"\xc1garbage", 0))
    handle(fusion, Envelope("doa", "doanet/lab/doa/b", encode(_doa("a", 0)), 0))
    handle(fusion, Envelope("pose", "doanet/lab/pose/a", encode(_pose("a", 0)), 0))
    assert fusion.counters.rejected("bad_msgpack") == 1
    assert fusion.counters.rejected("key_mismatch") == 1
    assert fusion.counters.get("received") == 3 and fusion.counters.get("poses") == 1
