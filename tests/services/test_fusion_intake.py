"""The fusion's intake under hostile input, with plain calls: each case of issue 12 against honest sensors."""

from __future__ import annotations

import logging
import math

import msgpack
import numpy as np
import pytest

from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.services.fusion.core import Emission, Fusion, FusionSettings
from doanet.services.fusion.intake import Intake, IntakeSettings
from doanet.services.runtime import Envelope
from tests.services.test_fusion_core import SENSORS, SOURCE, _doa, _pose

MS = 1_000_000
S = 1_000_000_000
T0 = 1_800_000_000 * S  # a realistic epoch: stamps are compared with arrival times
PERIOD = 100 * MS
LATENCY = 5 * MS


def _intake(**kw: int) -> Intake:
    fusion = Fusion(FusionSettings("lab", "ml", 60 * MS, 150 * MS, 200 * MS, track=False),
                    Counters(logging.getLogger("test")))
    return Intake(fusion, IntakeSettings(**kw))  # type: ignore[arg-type]


def _send(intake: Intake, msg: DoaFrame | SensorPose, arrival_ns: int) -> None:
    tag = "doa" if isinstance(msg, DoaFrame) else "pose"
    intake.handle(Envelope(tag, f"doanet/lab/{tag}/{msg.sensor_id}", encode(msg), arrival_ns))


def _honest(intake: Intake, k: int) -> list[Emission]:
    """Tick ``k`` of the three honest sensors (pose and DOA), then what the fusion emits."""
    t = T0 + k * PERIOD
    for s in SENSORS:
        _send(intake, _pose(s, t), t + LATENCY)
        _send(intake, _doa(s, t), t + LATENCY)
    return intake.fusion.poll()


def _run(intake: Intake, ticks: range, attack: object = None) -> list[Emission]:
    out = []
    for k in ticks:
        if callable(attack):
            attack(k)
        out += _honest(intake, k)
    return out


def _accurate(emissions: list[Emission]) -> bool:
    return all(np.allclose(e.estimates.sources[0].position_m[:2], SOURCE[:2], atol=1e-3) for e in emissions)


def test_honest_sensors_pass_probation_and_are_fused() -> None:
    intake = _intake()
    out = _run(intake, range(40))
    assert intake.counters.get("clock_probation") > 0 and len(out) >= 25 and _accurate(out)
    assert set(intake.status()["clock_offset_ms"]) == set(SENSORS)  # type: ignore[arg-type]


def test_a_huge_frame_is_rejected_unread_and_a_long_one_trimmed() -> None:
    intake = _intake()
    _run(intake, range(20))
    huge = encode(DoaFrame("a", 9, T0, tuple(Detection(0.1) for _ in range(100_000)), 0.1))
    intake.handle(Envelope("doa", "doanet/lab/doa/a", huge, T0 + 20 * PERIOD))
    many = DoaFrame("a", 9, T0, tuple(Detection(0.1) for _ in range(65)), 0.1)
    intake.handle(Envelope("doa", "doanet/lab/doa/a", encode(many), T0 + 20 * PERIOD))
    t = T0 + 20 * PERIOD
    long = DoaFrame("a", 9, t, _doa("a", t).detections + tuple(Detection(1.0, None, -10.0) for _ in range(9)), 0.1)
    _send(intake, long, t + LATENCY)
    assert intake.counters.rejected("too_large") == 1 and intake.counters.rejected("too_many_detections") == 1
    assert intake.counters.get("detections_trimmed") == 10 - 4
    out = _run(intake, range(21, 40))
    assert len(out) >= 15 and _accurate(out)


def test_a_pose_a_year_ahead_is_rejected_and_its_sensor_stays_in_use() -> None:
    intake = _intake()
    ahead = T0 + 365 * 86400 * S
    out = _run(intake, range(40), lambda k: _send(intake, _pose("a", ahead), T0 + k * PERIOD) if k == 20 else None)
    assert intake.counters.rejected("future_time") == 1 and intake.counters.get("stale_pose") == 0
    late = [e for e in out if e.estimates.t_ns > T0 + 20 * PERIOD]
    assert len(late) >= 15 and all("a" in e.estimates.sources[0].sensor_ids for e in late)


def test_a_sensor_far_behind_is_rejected() -> None:
    intake = _intake()
    _run(intake, range(10))
    _send(intake, _pose("a", T0 - 3600 * S), T0 + 10 * PERIOD)
    assert intake.counters.rejected("past_time") == 1


def _skewed(intake: Intake, sensor: str, skew_ns: int, detections: bool) -> object:
    pose = SensorPose(sensor, 1, 0, (3.0, -4.0, 0.0), (0.0, 0.0, 0.0, 1.0), 0.0, 0.0, "static")

    def attack(k: int) -> None:
        t = T0 + k * PERIOD
        az = math.atan2(SOURCE[1] + 4.0, SOURCE[0] - 3.0)
        frame = DoaFrame(sensor, k, t + skew_ns, (Detection(az),) if detections else (), math.radians(5))
        _send(intake, SensorPose(**{**pose.__dict__, "t_ns": t + skew_ns}), t + LATENCY)
        _send(intake, frame, t + LATENCY)
    return attack


@pytest.mark.parametrize("ahead_s,reason", [(1.9, "future_time"), (0.9, "clock_skew")])
def test_a_sensor_ahead_is_refused_and_holds_no_group(ahead_s: float, reason: str) -> None:
    """1.9 s ahead: beyond ``future`` of every arrival; 0.9 s: within it, but the measured clock is refused."""
    intake = _intake()
    out = _run(intake, range(60), _skewed(intake, "fast", int(ahead_s * S), detections=False))
    assert intake.counters.rejected(reason) > 40 and intake.counters.get("late") == 0
    assert len(out) >= 40 and _accurate(out)
    if reason == "clock_skew":
        assert intake.status()["clock_offset_ms"]["fast"] > 850  # type: ignore[index]


def test_a_small_offset_is_measured_and_compensated() -> None:
    intake = _intake()
    out = _run(intake, range(60), _skewed(intake, "skewed", 200 * MS, detections=True))
    offset = intake.status()["clock_offset_ms"]["skewed"]  # type: ignore[index]
    assert abs(offset - 200) < 5, offset
    fused = [e for e in out if "skewed" in e.estimates.sources[0].sensor_ids]
    assert len(fused) >= 20 and _accurate(fused) and intake.counters.get("late") == 0


def test_a_flood_of_fake_sensor_ids_is_capped_and_expires() -> None:
    intake = _intake(max_sensors=16, expiry_ns=2 * S)

    def flood(k: int) -> None:
        for i in range(1000):
            fake = f"fake-{k}-{i}"
            _send(intake, SensorPose(fake, 1, T0 + k * PERIOD, (9.0, 9.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
                  T0 + k * PERIOD)
            _send(intake, DoaFrame(fake, 1, T0 + k * PERIOD, (Detection(0.3),), 0.1), T0 + k * PERIOD)
    out = _run(intake, range(20), flood)
    assert len(intake.sensors) <= 16 and len(intake.fusion.poses) <= 16
    assert intake.counters.rejected("too_many_sensors") > 19_000
    intake.expire(T0 + 20 * PERIOD + 3 * S)  # every fake silent past expiry: nothing of them is kept
    assert len(intake.sensors) == 0 and len(intake.fusion.poses) == 0 and intake.fusion.grouper.known_sensors() == 0
    assert _accurate(out) and all(set(e.estimates.sources[0].sensor_ids) <= set(SENSORS) for e in out)


def test_garbage_in_every_field_is_one_counted_rejection() -> None:
    intake = _intake()
    for payload in (b"", b"\xc1", msgpack.packb([1, 2]), msgpack.packb({"v": 1, "sensor_id": "a"})):
        intake.handle(Envelope("doa", "doanet/lab/doa/a", payload, T0))
    assert sum(intake.counters.snapshot()["rejected"].values()) == 4  # type: ignore[attr-defined]
