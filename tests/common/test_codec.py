import math

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from doanet.common.codec import DecodeError, decode, encode
from doanet.common.messages import SCHEMA_VERSION, Detection, DoaFrame, SensorPose, SourceEstimate, SourceEstimates

DOA = DoaFrame("kinect-1", 7, 1_700_000_000_000_000_000,
               (Detection(0.5, None, 61.0, 0.9), Detection(-3.0, 0.2, 50.0, 0.4)), math.radians(5), "front_back")
POSE = SensorPose("kinect-1", 3, 1_700_000_000_000_000_000, (1.0, 2.0, 0.5), (0.0, 0.0, 0.0, 1.0), 0.01, 0.02,
                  "checkerboard")
EST = SourceEstimates("lab", 1, 1_700_000_000_000_000_000, 2, "ml", (
    SourceEstimate(4, (1.0, 2.0, 1.0), tuple(float(i) for i in range(9)), ("a", "b"), 2, 0.01, 0.8),))


@pytest.mark.parametrize("msg", [DOA, POSE, EST], ids=["doa", "pose", "estimates"])
def test_round_trip(msg: object) -> None:
    assert decode(encode(msg), type(msg)) == msg  # type: ignore[arg-type]


def test_every_message_carries_the_schema_version() -> None:
    for msg in (DOA, POSE, EST):
        assert msgpack.unpackb(encode(msg))["v"] == SCHEMA_VERSION


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@given(az=st.floats(-math.pi + 1e-6, math.pi), el=st.one_of(st.none(), st.floats(-1.5, 1.5)), p=finite, s=finite,
       seq=st.integers(0, 2**63 - 1), t=st.integers(0, 2**63 - 1))
def test_doa_round_trip_property(az: float, el: float | None, p: float, s: float, seq: int, t: int) -> None:
    msg = DoaFrame("s1", seq, t, (Detection(az, el, p, s),), 0.1, "none")
    assert decode(encode(msg), DoaFrame) == msg


@given(pos=st.tuples(finite, finite, finite), quat=st.tuples(*[st.floats(-1, 1)] * 4))
def test_pose_round_trip_normalises_quaternion(pos: tuple[float, float, float],
                                               quat: tuple[float, float, float, float]) -> None:
    norm = math.sqrt(sum(q * q for q in quat))
    msg = SensorPose("s1", 1, 2, pos, quat)
    if not 0.5 < norm < 1.5:
        with pytest.raises(DecodeError):
            decode(encode(msg), SensorPose)
        return
    out = decode(encode(msg), SensorPose)
    assert out.position_m == pos
    assert math.isclose(sum(q * q for q in out.orientation_xyzw), 1.0, rel_tol=1e-9)


def _doa_map(**changes: object) -> dict[str, object]:
    raw: dict[str, object] = msgpack.unpackb(encode(DOA))
    raw.update(changes)
    return raw


def _without(name: str) -> dict[str, object]:
    raw = _doa_map()
    del raw[name]
    return raw


MALFORMED = {
    "not msgpack": (b"\xc1\xff\x00", "bad_msgpack"),
    "truncated": (encode(DOA)[:-3], "bad_msgpack"),
    "a list": (msgpack.packb([1, 2, 3]), "not_a_map"),
    "no version": (msgpack.packb(_without("v")), "missing_field"),
    "newer schema": (msgpack.packb(_doa_map(v=SCHEMA_VERSION + 1)), "newer_schema"),
    "missing sensor_id": (msgpack.packb(_without("sensor_id")), "missing_field"),
    "seq is a string": (msgpack.packb(_doa_map(seq="7")), "bad_type"),
    "t_ns is a bool": (msgpack.packb(_doa_map(t_ns=True)), "bad_type"),
    "sensor id with a slash": (msgpack.packb(_doa_map(sensor_id="a/b")), "bad_field"),
    "sensor id wildcard": (msgpack.packb(_doa_map(sensor_id="*")), "bad_field"),
    "NaN azimuth": (msgpack.packb(_doa_map(detections=[{"azimuth_rad": math.nan, "elevation_rad": None,
                                                        "power_db": 1.0, "score": 1.0}])), "not_finite"),
    "inf power": (msgpack.packb(_doa_map(detections=[{"azimuth_rad": 0.1, "elevation_rad": None,
                                                      "power_db": math.inf, "score": 1.0}])), "not_finite"),
    "azimuth out of range": (msgpack.packb(_doa_map(detections=[{"azimuth_rad": 4.0, "elevation_rad": None,
                                                                 "power_db": 1.0, "score": 1.0}])), "out_of_range"),
    "elevation out of range": (msgpack.packb(_doa_map(detections=[{"azimuth_rad": 0.0, "elevation_rad": 2.0,
                                                                   "power_db": 1.0, "score": 1.0}])), "out_of_range"),
    "detection not a map": (msgpack.packb(_doa_map(detections=[1.0])), "bad_field"),
    "detections not a list": (msgpack.packb(_doa_map(detections="x")), "bad_type"),
    "zero sigma": (msgpack.packb(_doa_map(sigma_rad=0.0)), "out_of_range"),
    "unknown ambiguity": (msgpack.packb(_doa_map(ambiguity="left_right")), "bad_field"),
    "binary map keys": (msgpack.packb({b"v": 1}), "missing_field"),
}


@pytest.mark.parametrize("payload,reason", MALFORMED.values(), ids=MALFORMED.keys())
def test_malformed_doa_is_one_error_type(payload: bytes, reason: str) -> None:
    with pytest.raises(DecodeError) as info:
        decode(payload, DoaFrame)
    assert info.value.reason == reason


def test_malformed_pose_and_estimates() -> None:
    raw = msgpack.unpackb(encode(POSE))
    for change, reason in [({"position_m": [1.0, 2.0]}, "bad_field"), ({"position_m": [1.0, 2.0, math.inf]},
                           "not_finite"), ({"orientation_xyzw": [0, 0, 0, 0]}, "out_of_range"),
                           ({"position_sigma_m": -1.0}, "out_of_range"), ({"source": "gps"}, "bad_field")]:
        with pytest.raises(DecodeError) as info:
            decode(msgpack.packb({**raw, **change}), SensorPose)
        assert info.value.reason == reason, change
    raw = msgpack.unpackb(encode(EST))
    for change, reason in [({"dims": 4}, "out_of_range"), ({"sources": [{"track_id": 1}]}, "missing_field")]:
        with pytest.raises(DecodeError) as info:
            decode(msgpack.packb({**raw, **change}), SourceEstimates)
        assert info.value.reason == reason, change


def test_unknown_extra_fields_are_ignored() -> None:
    assert decode(msgpack.packb({**msgpack.unpackb(encode(DOA)), "future": 1}), DoaFrame) == DOA
