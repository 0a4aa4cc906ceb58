"""The additive fields of issue 11: ``SourceEstimate.coasting`` and the ``mirror`` ambiguity's ``mirror_normal``."""

from dataclasses import asdict

import msgpack
import pytest

from doanet.common.codec import DecodeError, decode, encode
from doanet.common.messages import Detection, DoaFrame, SourceEstimate, SourceEstimates

COV = (0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.0)


def _estimates(coasting: bool) -> SourceEstimates:
    src = SourceEstimate(3, (1.0, 2.0, 1.0), COV, (), 0, 0.0, 0.0, coasting)
    return SourceEstimates("lab", 1, 10, 2, "ml", (src,))


def test_coasting_round_trips_and_is_false_from_writers_older_than_the_field() -> None:
    assert decode(encode(_estimates(True)), SourceEstimates).sources[0].coasting is True
    old = asdict(_estimates(True))
    del old["sources"][0]["coasting"]
    assert decode(msgpack.packb(old), SourceEstimates).sources[0].coasting is False
    old["sources"][0]["coasting"] = 1
    with pytest.raises(DecodeError) as err:
        decode(msgpack.packb(old), SourceEstimates)
    assert err.value.reason == "bad_type"


def test_mirror_frames_carry_a_unit_normal_and_other_frames_none() -> None:
    frame = DoaFrame("nao", 1, 10, (Detection(0.3, 0.2),), 0.05, "mirror", (0.0, 0.0, 1.1))
    assert decode(encode(frame), DoaFrame).mirror_normal == (0.0, 0.0, 1.0)  # normalised
    plain = DoaFrame("kinect", 1, 10, (Detection(0.3),), 0.05, "front_back", (0.0, 0.0, 1.0))
    assert decode(encode(plain), DoaFrame).mirror_normal is None
    for normal, reason in [(None, "bad_type"), ((0.0, 0.0, 0.0), "out_of_range")]:
        raw = asdict(frame)
        raw["mirror_normal"] = normal
        with pytest.raises(DecodeError) as err:
            decode(msgpack.packb(raw), DoaFrame)
        assert err.value.reason in (reason, "missing_field")
