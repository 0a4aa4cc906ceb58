"""The one module that turns messages into bytes and back (msgpack maps).

``decode`` checks everything a peer could get wrong — bad msgpack, missing or
mistyped fields, NaN/inf, angles out of range, a newer schema — and raises a
single ``DecodeError`` whose ``reason`` is a short, countable tag. Unknown
extra fields of the same schema version are ignored, so producers may add
optional fields without breaking older consumers.
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass
from typing import Any, TypeVar

import msgpack

from doanet.common.keys import is_valid_id
from doanet.common.messages import (
    AMBIGUITIES,
    MAX_DETECTIONS,
    MAX_PAYLOAD_BYTES,
    POSE_SOURCES,
    SCHEMA_VERSION,
    Detection,
    DoaFrame,
    Message,
    SensorPose,
    SourceEstimate,
    SourceEstimates,
)

M = TypeVar("M", DoaFrame, SensorPose, SourceEstimates)
_PI = math.pi + 1e-9


class DecodeError(ValueError):
    """A payload that is not a valid message. ``reason`` is a short tag for counters."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


def encode(message: Message) -> bytes:
    """Serialise a message to a msgpack map."""
    packed: bytes = msgpack.packb(_plain(message), use_bin_type=True)
    return packed


_FIELDS: dict[type, tuple[str, ...]] = {}
_ATOMS = (int, float, str, bool, bytes, type(None))


def _plain(value: Any) -> Any:
    """``dataclasses.asdict`` without its deep copies (the same map; a sensor encodes 10 frames a second)."""
    if isinstance(value, _ATOMS):
        return value
    if isinstance(value, tuple | list):
        return type(value)(_plain(v) for v in value)
    names = _FIELDS.get(type(value))
    if names is None and is_dataclass(value) and not isinstance(value, type):
        names = _FIELDS[type(value)] = tuple(f.name for f in fields(value))
    if names is not None:
        return {name: _plain(getattr(value, name)) for name in names}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def decode(payload: bytes, kind: type[M]) -> M:
    """Parse and validate ``payload`` as a message of type ``kind``."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise DecodeError("too_large", f"{len(payload)} bytes, more than {MAX_PAYLOAD_BYTES}")
    try:
        raw = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types
        raise DecodeError("bad_msgpack", str(exc) or type(exc).__name__) from None
    return decode_map(raw, kind)


def decode_map(raw: object, kind: type[M]) -> M:
    """Validate an already parsed map (a JSON object of a recording, say) as a message of type ``kind``."""
    if not isinstance(raw, dict):
        raise DecodeError("not_a_map", f"expected a map, got {type(raw).__name__}")
    version = _int(raw, "v")
    if version > SCHEMA_VERSION:
        raise DecodeError("newer_schema", f"schema v{version} is newer than supported v{SCHEMA_VERSION}")
    if version < 1:
        raise DecodeError("bad_field", f"v must be >= 1, got {version}")
    parser = _PARSERS[kind]
    return parser(raw)


def _parse_doa(raw: dict[str, Any]) -> DoaFrame:
    dets = _field(raw, "detections", list)
    if len(dets) > MAX_DETECTIONS:
        raise DecodeError("too_many_detections", f"{len(dets)} detections, more than {MAX_DETECTIONS}")
    ambiguity = _field(raw, "ambiguity", str)
    if ambiguity not in AMBIGUITIES:
        raise DecodeError("bad_field", f"ambiguity must be one of {AMBIGUITIES}, got {ambiguity!r}")
    sigma = _float(raw, "sigma_rad")
    if not 0.0 < sigma <= math.pi:
        raise DecodeError("out_of_range", f"sigma_rad must be in (0, pi], got {sigma}")
    return DoaFrame(
        sensor_id=_id(raw, "sensor_id"),
        seq=_int(raw, "seq"),
        t_ns=_int(raw, "t_ns"),
        detections=tuple([_parse_detection(d) for d in dets]),
        sigma_rad=sigma,
        ambiguity=ambiguity,
        mirror_normal=_mirror_normal(raw, ambiguity),
    )


def _mirror_normal(raw: dict[str, Any], ambiguity: str) -> tuple[float, float, float] | None:
    """The unit normal of a "mirror" frame's array plane (sensor frame); required there, ignored elsewhere."""
    if ambiguity != "mirror":
        return None
    normal = _floats(raw, "mirror_normal", 3)
    norm = math.sqrt(sum(c * c for c in normal))
    if not 0.5 < norm < 1.5:
        raise DecodeError("out_of_range", f"mirror_normal must be a unit vector, norm {norm:.3g}")
    return (normal[0] / norm, normal[1] / norm, normal[2] / norm)


def _parse_detection(raw: Any) -> Detection:
    if not isinstance(raw, dict):
        raise DecodeError("bad_field", "each detection must be a map")
    az = _float(raw, "azimuth_rad")
    if not -_PI < az <= _PI:
        raise DecodeError("out_of_range", f"azimuth_rad must be in (-pi, pi], got {az}")
    el = _optional_float(raw, "elevation_rad")
    if el is not None and not -math.pi / 2 - 1e-9 <= el <= math.pi / 2 + 1e-9:
        raise DecodeError("out_of_range", f"elevation_rad must be in [-pi/2, pi/2], got {el}")
    return Detection(az, el, _float(raw, "power_db"), _float(raw, "score"))


def _parse_pose(raw: dict[str, Any]) -> SensorPose:
    quat = _floats(raw, "orientation_xyzw", 4)
    norm = math.sqrt(sum(q * q for q in quat))
    if not 0.5 < norm < 1.5:
        raise DecodeError("out_of_range", f"orientation_xyzw must be a unit quaternion, norm {norm:.3g}")
    source = raw.get("source")
    if source is not None and source not in POSE_SOURCES:
        raise DecodeError("bad_field", f"source must be one of {POSE_SOURCES} or nil, got {source!r}")
    return SensorPose(
        sensor_id=_id(raw, "sensor_id"),
        seq=_int(raw, "seq"),
        t_ns=_int(raw, "t_ns"),
        position_m=_floats(raw, "position_m", 3),  # type: ignore[arg-type]
        orientation_xyzw=tuple(q / norm for q in quat),  # type: ignore[arg-type]
        position_sigma_m=_optional_nonneg(raw, "position_sigma_m"),
        yaw_sigma_rad=_optional_nonneg(raw, "yaw_sigma_rad"),
        source=source,
    )


def _parse_estimates(raw: dict[str, Any]) -> SourceEstimates:
    dims = _int(raw, "dims")
    if dims not in (2, 3):
        raise DecodeError("out_of_range", f"dims must be 2 or 3, got {dims}")
    return SourceEstimates(
        site=_id(raw, "site"),
        seq=_int(raw, "seq"),
        t_ns=_int(raw, "t_ns"),
        dims=dims,
        algorithm=_field(raw, "algorithm", str),
        sources=tuple(_parse_source(s) for s in _field(raw, "sources", list)),
    )


def _parse_source(raw: Any) -> SourceEstimate:
    if not isinstance(raw, dict):
        raise DecodeError("bad_field", "each source must be a map")
    ids = _field(raw, "sensor_ids", list)
    if not all(isinstance(i, str) for i in ids):
        raise DecodeError("bad_field", "sensor_ids must be strings")
    return SourceEstimate(
        track_id=_int(raw, "track_id"),
        position_m=_floats(raw, "position_m", 3),  # type: ignore[arg-type]
        covariance_m2=_floats(raw, "covariance_m2", 9),
        sensor_ids=tuple(ids),
        n_sensors=_int(raw, "n_sensors"),
        residual_rms_rad=_float(raw, "residual_rms_rad"),
        score=_float(raw, "score"),
        coasting=_optional_bool(raw, "coasting"),
    )


def _optional_bool(raw: dict[str, Any], name: str) -> bool:
    """An optional flag, False when absent (writers older than the field)."""
    value = raw.get(name, False)
    if not isinstance(value, bool):
        raise DecodeError("bad_type", f"{name} must be a bool, got {type(value).__name__}")
    return value


_PARSERS: dict[type, Any] = {DoaFrame: _parse_doa, SensorPose: _parse_pose, SourceEstimates: _parse_estimates}


def _field(raw: dict[str, Any], name: str, kind: type) -> Any:
    try:
        value = raw[name]
    except KeyError:
        raise DecodeError("missing_field", f"{name} is required") from None
    if type(value) is not kind and (not isinstance(value, kind) or (kind is int and isinstance(value, bool))):
        raise DecodeError("bad_type", f"{name} must be {kind.__name__}, got {type(value).__name__}")
    return value


def _int(raw: dict[str, Any], name: str) -> int:
    value: int = _field(raw, name, int)
    return value


def _id(raw: dict[str, Any], name: str) -> str:
    value: str = _field(raw, name, str)
    if not is_valid_id(value):
        raise DecodeError("bad_field", f"{name} {value!r} is not a valid identifier")
    return value


def _float(raw: dict[str, Any], name: str) -> float:
    try:
        value = raw[name]
    except KeyError:
        raise DecodeError("missing_field", f"{name} is required") from None
    return _finite(value, name)


def _finite(value: Any, name: str) -> float:
    if type(value) is float:  # the usual case first: every frame has several (x - x is nan for nan and inf)
        if value - value == 0.0:
            return value
    elif isinstance(value, bool) or not isinstance(value, int | float):
        raise DecodeError("bad_type", f"{name} must be a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise DecodeError("not_finite", f"{name} is {value}")
    return float(value)


def _optional_float(raw: dict[str, Any], name: str) -> float | None:
    value = raw.get(name)
    return None if value is None else _finite(value, name)


def _optional_nonneg(raw: dict[str, Any], name: str) -> float | None:
    value = _optional_float(raw, name)
    if value is not None and value < 0:
        raise DecodeError("out_of_range", f"{name} must be >= 0, got {value}")
    return value


def _floats(raw: dict[str, Any], name: str, n: int) -> tuple[float, ...]:
    values = _field(raw, name, list)
    if len(values) != n:
        raise DecodeError("bad_field", f"{name} must have {n} numbers, got {len(values)}")
    return tuple(_finite(v, name) for v in values)
