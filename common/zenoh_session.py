"""Build zenoh session configs from doanet settings and the JSON5 files in ``deploy/zenoh/``.

Multicast scouting is always off: peers are found only through explicit
``connect``/``listen`` endpoints, so nothing leaves the hosts it is told about.
"""

from __future__ import annotations

import json
from pathlib import Path

import json5
import zenoh

from doanet.common.config import ConfigError, ServiceConfig
from doanet.common.resources import data_path, user_path

DEPLOY_ZENOH = data_path("zenoh")

# A client started before its router keeps retrying this long before giving up.
CONNECT_TIMEOUT_MS = 30_000
RETRY = {"period_init_ms": 100, "period_max_ms": 2000, "period_increase_factor": 2}
# A router retries its mesh links more often: a site's estimates resume soon after a link comes back.
ROUTER_RETRY = {**RETRY, "period_max_ms": 500}
# Where a client connects when neither a flag/environment nor its JSON5 file says.
DEFAULT_CONNECT = ("tcp/127.0.0.1:7447",)


def load_json5(path: str | Path) -> zenoh.Config:
    """A zenoh config from a JSON5 file, with a ``ConfigError`` naming the file when it is bad."""
    return _load(path)[0]


def _load(path: str | Path) -> tuple[zenoh.Config, dict[str, object]]:
    path = user_path(path)
    try:
        text = path.read_text()
        data = json5.loads(text)  # a readable error before zenoh's
        return zenoh.Config.from_json5(text), data if isinstance(data, dict) else {}
    except FileNotFoundError:
        raise ConfigError(f"zenoh config file {str(path)!r} does not exist") from None
    except ValueError as exc:
        raise ConfigError(f"zenoh config file {str(path)!r} is not valid: {exc}") from None
    except Exception as exc:  # zenoh raises its own error type for unknown keys
        raise ConfigError(f"zenoh config file {str(path)!r} is not valid: {exc}") from None


def connect_endpoints(settings: ServiceConfig, file_data: dict[str, object] | None = None) -> tuple[str, ...]:
    """Where the session connects: ``--connect`` / ``DOANET_CONNECT``, else the JSON5 file's, else the default.

    A router connects only where it is told (other routers of a mesh).
    """
    if settings.connect:
        return tuple(settings.connect)
    if file_data is None and settings.zenoh_config:
        file_data = _load(settings.zenoh_config)[1]
    connect = (file_data or {}).get("connect")
    endpoints = connect.get("endpoints") if isinstance(connect, dict) else None
    if isinstance(endpoints, list) and endpoints:
        return tuple(str(e) for e in endpoints)
    return () if settings.mode == "router" else DEFAULT_CONNECT


def session_config(settings: ServiceConfig) -> zenoh.Config:
    """The zenoh config for a service: its JSON5 file (if any), then mode, endpoints and scouting.

    Endpoints given as settings replace the file's; the file's ``connect`` is kept when none are given.
    """
    conf, data = _load(settings.zenoh_config) if settings.zenoh_config else (zenoh.Config(), {})
    _insert(conf, "mode", settings.mode)
    _insert(conf, "scouting/multicast/enabled", False)
    connect = connect_endpoints(settings, data)
    if connect:
        _insert(conf, "connect/endpoints", list(connect))
    if settings.listen:
        _insert(conf, "listen/endpoints", list(settings.listen))
    if settings.mode != "router":
        _insert(conf, "connect/timeout_ms", CONNECT_TIMEOUT_MS)
    _insert(conf, "connect/retry", ROUTER_RETRY if settings.mode == "router" else RETRY)
    return conf


class ZenohUnavailable(RuntimeError):
    """No session could be opened: the router is not there, or the endpoint is wrong."""


def open_session(settings: ServiceConfig) -> zenoh.Session:
    """Open a session for ``settings``; use it as a context manager so it is always closed."""
    conf = session_config(settings)
    try:
        return zenoh.open(conf)
    except Exception as exc:  # zenoh raises its own ZError for every failure
        where = ", ".join(connect_endpoints(settings) or settings.listen) or "the endpoints of " + settings.zenoh_config
        reason = str(exc).split(" at /")[0].rstrip(".")  # drop zenoh's Rust source location
        raise ZenohUnavailable(
            f"cannot open a zenoh session ({settings.mode}) with {where}: {reason}. Is a router running there "
            "(doanet router --listen ...)? Set --connect / DOANET_CONNECT to its endpoint.") from None


def _insert(conf: zenoh.Config, key: str, value: object) -> None:
    try:
        conf.insert_json5(key, json.dumps(value))
    except Exception as exc:
        raise ConfigError(f"zenoh setting {key!r}={value!r} rejected: {exc}") from None
