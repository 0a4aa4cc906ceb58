"""JSON Schemas (draft 2020-12) of the three doanet messages, and the messages as JSON objects.

Foxglove decodes ``json`` channels and uses the channel's JSON Schema to list a message's fields in its
Raw Messages, Plot and State panels; ``doanet record`` stores the same schemas in its MCAP files. The
field names and meanings are ``common/messages.py``'s (DESIGN.md); the JSON object of a message is its
dataclass as a map, so ``doanet.common.codec.decode_map`` reads it back. Pure: no SDK, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

from doanet.common.messages import (
    AMBIGUITIES,
    POSE_SOURCES,
    SCHEMA_VERSION,
    DoaFrame,
    Message,
    SensorPose,
    SourceEstimates,
)

JsonSchema = dict[str, Any]
DIALECT = "https://json-schema.org/draft/2020-12/schema"

_ID = {"type": "string", "pattern": "^[A-Za-z0-9_-]+$", "description": "sensor id (one key chunk)"}
_T_NS = {"type": "integer", "minimum": 0, "description": "producer's capture time, UNIX epoch ns"}
_SEQ = {"type": "integer", "minimum": 0, "description": "per-producer sequence number"}
_V = {"type": "integer", "minimum": 1, "maximum": SCHEMA_VERSION, "description": "schema version"}
_NUM = {"type": "number"}


def _vector(n: int, description: str) -> JsonSchema:
    return {"type": "array", "items": _NUM, "minItems": n, "maxItems": n, "description": description}


def _obj(title: str, description: str, props: dict[str, JsonSchema], required: list[str]) -> JsonSchema:
    return {"type": "object", "title": title, "description": description, "properties": props,
            "required": required, "additionalProperties": True}


DETECTION = _obj("doanet.Detection", "one direction of arrival in the sensor frame (REP 103)", {
    "azimuth_rad": {"type": "number", "minimum": -math.pi, "maximum": math.pi,
                    "description": "from +x, counter-clockwise about +z, (-pi, pi]"},
    "elevation_rad": {"type": ["number", "null"], "minimum": -math.pi / 2, "maximum": math.pi / 2,
                      "description": "from the x-y plane, positive up; null when the array gives none"},
    "power_db": {"type": "number"}, "score": {"type": "number"},
}, ["azimuth_rad", "elevation_rad", "power_db", "score"])

DOA_FRAME = {"$schema": DIALECT, **_obj("doanet.DoaFrame", "what one microphone array heard in one block", {
    "sensor_id": _ID, "seq": _SEQ, "t_ns": _T_NS,
    "detections": {"type": "array", "items": DETECTION},
    "sigma_rad": {"type": "number", "exclusiveMinimum": 0, "maximum": math.pi,
                  "description": "bearing standard deviation of the sensor model (eq. 4.1)"},
    "ambiguity": {"type": "string", "enum": list(AMBIGUITIES)}, "v": _V,
}, ["sensor_id", "seq", "t_ns", "detections", "sigma_rad", "ambiguity", "v"])}

SENSOR_POSE = {"$schema": DIALECT, **_obj("doanet.SensorPose", "T_world_sensor of a DOA sensor frame at t_ns", {
    "sensor_id": _ID, "seq": _SEQ, "t_ns": _T_NS,
    "position_m": _vector(3, "sensor origin in the world frame, m"),
    "orientation_xyzw": _vector(4, "unit quaternion x, y, z, w: sensor axes in the world frame"),
    "position_sigma_m": {"type": ["number", "null"], "minimum": 0},
    "yaw_sigma_rad": {"type": ["number", "null"], "minimum": 0},
    "source": {"enum": [*POSE_SOURCES, None]}, "v": _V,
}, ["sensor_id", "seq", "t_ns", "position_m", "orientation_xyzw", "v"])}

SOURCE_ESTIMATE = _obj("doanet.SourceEstimate", "one localized source (a track)", {
    "track_id": {"type": "integer", "minimum": 0},
    "position_m": _vector(3, "world frame, m"),
    "covariance_m2": _vector(9, "row-major 3x3 position covariance, m^2 (Cramér-Rao bound)"),
    "sensor_ids": {"type": "array", "items": _ID}, "n_sensors": {"type": "integer", "minimum": 0},
    "residual_rms_rad": {"type": "number", "minimum": 0}, "score": {"type": "number"},
}, ["track_id", "position_m", "covariance_m2", "sensor_ids", "n_sensors", "residual_rms_rad", "score"])

SOURCE_ESTIMATES = {"$schema": DIALECT, **_obj("doanet.SourceEstimates", "what a site's fusion concluded at t_ns", {
    "site": {"type": "string"}, "seq": _SEQ, "t_ns": _T_NS, "dims": {"enum": [2, 3]},
    "algorithm": {"type": "string"}, "sources": {"type": "array", "items": SOURCE_ESTIMATE}, "v": _V,
}, ["site", "seq", "t_ns", "dims", "algorithm", "sources", "v"])}

#: JSON Schema per stream (the third chunk of a doanet key); a SLAM robot pose is a ``SensorPose`` too.
SCHEMAS: dict[str, JsonSchema] = {"doa": DOA_FRAME, "pose": SENSOR_POSE, "slam": SENSOR_POSE,
                                  "sources": SOURCE_ESTIMATES}


def stream_of_message(message: Message) -> str:
    """``doa``, ``pose`` or ``sources``: the stream a message travels on."""
    if isinstance(message, DoaFrame):
        return "doa"
    return "pose" if isinstance(message, SensorPose) else "sources"


def as_json(message: Message) -> dict[str, Any]:
    """The message as a JSON object (tuples become lists); valid against ``SCHEMAS[stream]``."""
    plain: dict[str, Any] = _lists(asdict(message))
    return plain


def _lists(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_lists(v) for v in value]
    return value


#: The message type of each stream, for ``codec.decode``.
KINDS: dict[str, Any] = {  # Any: codec.decode's type variable takes one message class at a time
    "doa": DoaFrame, "pose": SensorPose, "slam": SensorPose, "sources": SourceEstimates}

