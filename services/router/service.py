"""``doanet router``: a zenoh router run as a Python session in ``mode: "router"``."""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

import zenoh

from doanet.common.config import ServiceConfig, setting
from doanet.common.counters import Counters
from doanet.common.zenoh_session import DEPLOY_ZENOH
from doanet.services.command import Command
from doanet.services.runtime import Inbox, Presence, serve

log = logging.getLogger("doanet.router")


@dataclass(frozen=True)
class RouterConfig(ServiceConfig):
    mode: str = setting("router", "zenoh mode (a router is a router)")
    connect: tuple[str, ...] = setting((), "other routers to mesh with (repeatable)")
    listen: tuple[str, ...] = setting((), "endpoints to listen on (default: the JSON5 file's)")
    zenoh_config: str = setting(str(DEPLOY_ZENOH / "router.json5"), "JSON5 router config file")


def run(session: zenoh.Session, cfg: RouterConfig, stop: threading.Event) -> None:
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "router", inbox)
    log.info("router up on %s", list(cfg.listen) or "the endpoints of " + cfg.zenoh_config)
    try:
        while not stop.is_set():
            envelope = inbox.get(0.2)
            if envelope is not None and envelope.query is not None:
                presence.reply(envelope, lambda: {"zid": str(session.info.zid())})
    finally:
        presence.close()
        inbox.close()


def main(cfg: RouterConfig) -> int:
    serve(cfg, run)
    return 0


COMMAND = Command("router", "run a zenoh router", RouterConfig, main)
