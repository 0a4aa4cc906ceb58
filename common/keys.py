"""Every zenoh key expression doanet uses, and nothing else builds them.

| key                                   | payload          |
|---------------------------------------|------------------|
| doanet/{site}/doa/{sensor_id}         | DoaFrame         |
| doanet/{site}/pose/{sensor_id}        | SensorPose       |
| doanet/{site}/sources                 | SourceEstimates  |
| doanet/{site}/alive/{role}/{id}       | liveliness token |
| doanet/{site}/status/{role}/{id}      | queryable (JSON) |
| doanet/{site}/slam/{robot_id}         | SensorPose       |

``slam/{robot_id}`` is the input of a pose-agent with ``source = "slam"``: an external
SLAM system (e.g. a ROS 2 bridge) publishes ``T_world_ref`` of the robot's tracked
frame as a ``SensorPose`` whose ``sensor_id`` is the robot id, stamped with the
capture time of the data it was computed from.
"""

from __future__ import annotations

import re

ROOT = "doanet"
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$")


def is_valid_id(value: str) -> bool:
    """A site, sensor, role or service id: one key chunk, no wildcards or separators."""
    return bool(_ID.match(value))


def _check(kind: str, value: str) -> str:
    if not is_valid_id(value):
        raise ValueError(
            f"{kind} {value!r} is not a valid id: use letters, digits, '_', '.', '-' (no '/', '*', '$')"
        )
    return value


def doa(site: str, sensor_id: str = "*") -> str:
    return f"{ROOT}/{_check('site', site)}/doa/{sensor_id if sensor_id == '*' else _check('sensor', sensor_id)}"


def pose(site: str, sensor_id: str = "*") -> str:
    return f"{ROOT}/{_check('site', site)}/pose/{sensor_id if sensor_id == '*' else _check('sensor', sensor_id)}"


def slam(site: str, robot_id: str = "*") -> str:
    return f"{ROOT}/{_check('site', site)}/slam/{robot_id if robot_id == '*' else _check('robot', robot_id)}"


def sources(site: str) -> str:
    return f"{ROOT}/{_check('site', site)}/sources"


def alive(site: str, role: str = "*", service_id: str = "*") -> str:
    """Liveliness key of one service; ``role="**"`` matches every service of the site."""
    return _service_key("alive", site, role, service_id)


def status(site: str, role: str = "*", service_id: str = "*") -> str:
    """Status queryable key of one service; ``role="**"`` matches every service of the site."""
    return _service_key("status", site, role, service_id)


def _service_key(kind: str, site: str, role: str, service_id: str) -> str:
    prefix = f"{ROOT}/{_check('site', site)}/{kind}"
    if role == "**":
        return f"{prefix}/**"
    return f"{prefix}/{_wild(role)}/{_wild(service_id)}"


def last_chunk(key_expr: str) -> str:
    """The final chunk of a key, e.g. the sensor id of ``doanet/lab/doa/kinect1``."""
    return key_expr.rsplit("/", 1)[-1]


def _wild(value: str) -> str:
    return value if value in ("*", "**") else _check("id", value)
