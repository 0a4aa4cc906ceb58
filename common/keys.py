"""Every zenoh key expression doanet uses, and nothing else builds them.

| key                                   | payload          |
|---------------------------------------|------------------|
| doanet/{site}/doa/{sensor_id}         | DoaFrame         |
| doanet/{site}/pose/{sensor_id}        | SensorPose       |
| doanet/{site}/sources                 | SourceEstimates  |
| doanet/{site}/alive/{role}/{id}       | liveliness token |
| doanet/{site}/status/{role}/{id}      | queryable (JSON) |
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


def sources(site: str) -> str:
    return f"{ROOT}/{_check('site', site)}/sources"


def alive(site: str, role: str = "*", service_id: str = "*") -> str:
    return f"{ROOT}/{_check('site', site)}/alive/{_wild(role)}/{_wild(service_id)}"


def status(site: str, role: str = "*", service_id: str = "*") -> str:
    return f"{ROOT}/{_check('site', site)}/status/{_wild(role)}/{_wild(service_id)}"


def last_chunk(key_expr: str) -> str:
    """The final chunk of a key, e.g. the sensor id of ``doanet/lab/doa/kinect1``."""
    return key_expr.rsplit("/", 1)[-1]


def _wild(value: str) -> str:
    return value if value in ("*", "**") else _check("id", value)
