"""Settings of ``doanet router`` (light to import, for ``--help``)."""

from __future__ import annotations

from dataclasses import dataclass

from doanet.common.config import ServiceConfig, setting
from doanet.common.resources import data_path


@dataclass(frozen=True)
class RouterConfig(ServiceConfig):
    mode: str = setting("router", "zenoh mode (a router is a router)")
    connect: tuple[str, ...] = setting((), "other routers to mesh with (repeatable)")
    listen: tuple[str, ...] = setting((), "endpoints to listen on (default: the JSON5 file's)")
    zenoh_config: str = setting(str(data_path("zenoh/router.json5")), "JSON5 router config file")
