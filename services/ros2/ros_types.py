"""ROS 2 message types through rosbags: the Jazzy type store, CDR bytes both ways, RIHS01 hashes, defaults.

rosbags (pure Python, the ``ros2`` extra) knows every standard Jazzy message, serializes little-endian CDR
with its 4-byte encapsulation header (what rmw_zenoh puts in a sample's payload) and computes the RIHS01
type hashes rmw_zenoh puts in keys and tokens. ``default`` builds a message with every field at its zero
value, so converters name only the fields they mean.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from doanet.common.extras import require_extra

MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
MARKER = "visualization_msgs/msg/Marker"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
POSE_COV_STAMPED = "geometry_msgs/msg/PoseWithCovarianceStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
BRIDGE_TYPES = (MARKER_ARRAY, POSE_ARRAY, POSE_COV_STAMPED, TF_MESSAGE, ODOMETRY)

_NUMPY = {"bool": np.bool_, "int8": np.int8, "uint8": np.uint8, "byte": np.uint8, "char": np.uint8,
          "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
          "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64}


@cache
def typestore() -> Any:
    """The rosbags Jazzy type store; a ``MissingExtra`` naming the ``ros2`` extra when rosbags or xxhash is absent."""
    require_extra("xxhash")  # needed for gids: fail here, at start-up, not at the first message
    typesys = require_extra("rosbags.typesys")
    return typesys.get_typestore(typesys.Stores.ROS2_JAZZY)


def type_hash(ros_type: str) -> str:
    """``RIHS01_<64 hex>`` of a message type, as rmw_zenoh puts it in keys and tokens."""
    return str(typestore().hash_rihs01(ros_type))


def serialize(message: Any) -> bytes:
    """CDR (little-endian, with encapsulation header) of a rosbags message."""
    return bytes(typestore().serialize_cdr(message, message.__msgtype__))


def deserialize(data: bytes, ros_type: str) -> Any:
    """A rosbags message from CDR; ``ValueError`` for bytes that are not one such message."""
    try:
        return typestore().deserialize_cdr(data, ros_type)
    except Exception as exc:  # rosbags raises struct/index/assertion errors on short or garbled input
        raise ValueError(f"not a CDR {ros_type}: {type(exc).__name__}: {exc}") from None


def default(ros_type: str, **fields: Any) -> Any:
    """A ``ros_type`` message with ``fields`` set and every other field at its zero value."""
    store = typestore()
    _, defs = store.fielddefs[ros_type]
    values = {name: _zero(desc) for name, desc in defs if name not in fields}
    return store.types[ros_type](**values, **fields)


def _zero(desc: tuple[Any, Any]) -> Any:
    kind, arg = int(desc[0]), desc[1]
    if kind == 1:  # rosbags Nodetype.BASE
        name = arg[0]
        return "" if name in ("string", "wstring") else False if name == "bool" else \
            0.0 if name.startswith("float") else 0
    if kind == 2:  # Nodetype.NAME: a message
        return default(arg)
    inner, size = arg  # Nodetype.ARRAY (3, fixed size) or SEQUENCE (4)
    if int(inner[0]) == 1 and inner[1][0] in _NUMPY:  # numeric arrays and sequences are numpy arrays
        return np.zeros(size if kind == 3 else 0, dtype=_NUMPY[inner[1][0]])
    return [_zero(inner) for _ in range(size)] if kind == 3 else []
